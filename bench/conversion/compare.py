#!/usr/bin/python3
"""The paper's case for co-learning, end to end (issue 10): the DNN-to-SNN
converted actor (sddpgc convert of ddpg_poisson.pt) against the directly
trained SDDPG SAN, for T in 5, 10, 25, 50, in closed loop on the emulated chip
over the same generated training-world episodes, with the deep DDPG actors as
the upper reference. Writes OUT/conversion.md, OUT/conversion.json and
OUT/conversion.svg. Standard library only.

Only T = 5 SDDPG weights exist; the other T run those weights with a longer
window (labelled so). Energy per inference is nav-eval's over the whole
evaluation: modelled chip (event counters x nav-eval's default profile, named
in the table) plus the calibrated host, the same total loihi-emu reports;
inferences/s is the modelled chip + calibrated host rate of loihi-emu run on
the calibration states.
"""
import argparse
import json
import os
import subprocess

HERE = os.path.dirname(os.path.abspath(__file__))
TIMESTEPS = [5, 10, 25, 50]


def run(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"failed ({r.returncode}): {' '.join(cmd)}\n{r.stdout}\n{r.stderr}")
    return r.stdout


def svg(rows, ddpg_rows, path):
    width, height, pad = 760, 320, 50
    panel = (width - 3 * pad) / 2

    def x_of(t, x0):
        import math
        lo, hi = math.log(5), math.log(50)
        return x0 + (math.log(t) - lo) / (hi - lo) * panel

    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
           'font-family="sans-serif" font-size="11">',
           f'<rect width="{width}" height="{height}" fill="white"/>']
    energies = [r["energy_uj"] for r in rows if r["energy_uj"] is not None]
    e_max = max(energies) * 1.1
    panels = [("closed-loop success rate", lambda r: r["success_rate"], 1.0, "{:.0%}"),
              ("energy per inference (uJ, modelled)", lambda r: r["energy_uj"], e_max, "{:.0f}")]
    colours = {"converted": "#d62728", "sddpg": "#1f77b4"}
    for p, (title, value, y_max, fmt) in enumerate(panels):
        x0 = pad + p * (panel + pad)
        y0, y1 = height - pad, pad
        out.append(f'<text x="{x0 + panel / 2}" y="{pad - 20}" text-anchor="middle" '
                   f'font-size="13">{title}</text>')
        out.append(f'<line x1="{x0}" y1="{y0}" x2="{x0 + panel}" y2="{y0}" stroke="black"/>')
        out.append(f'<line x1="{x0}" y1="{y0}" x2="{x0}" y2="{y1}" stroke="black"/>')
        for t in TIMESTEPS:
            out.append(f'<text x="{x_of(t, x0)}" y="{y0 + 15}" text-anchor="middle">T={t}</text>')
        for i in range(5):
            v = y_max * i / 4
            y = y0 - (y0 - y1) * i / 4
            out.append(f'<text x="{x0 - 5}" y="{y + 4}" text-anchor="end">{fmt.format(v)}</text>')
            out.append(f'<line x1="{x0}" y1="{y}" x2="{x0 + panel}" y2="{y}" stroke="#eee"/>')
        for kind, colour in colours.items():
            pts = [(x_of(r["T"], x0), y0 - (y0 - y1) * value(r) / y_max)
                   for r in rows if r["kind"] == kind]
            out.append('<polyline fill="none" stroke="{}" stroke-width="2" points="{}"/>'.format(
                colour, " ".join(f"{x:.1f},{y:.1f}" for x, y in pts)))
            for x, y in pts:
                out.append(f'<circle cx="{x:.1f}" cy="{y:.1f}" r="3" fill="{colour}"/>')
        if p == 0:
            for i, d in enumerate(ddpg_rows):
                y = y0 - (y0 - y1) * d["success_rate"]
                out.append(f'<line x1="{x0}" y1="{y:.1f}" x2="{x0 + panel}" y2="{y:.1f}" '
                           f'stroke="#2ca02c" stroke-dasharray="{4 + 2 * i},3"/>')
    legend = [("converted ANN (sddpgc convert ddpg_poisson.pt)", colours["converted"]),
              ("SDDPG SAN (T = 5 weights)", colours["sddpg"]),
              ("DDPG ANN (dashed, success only)", "#2ca02c")]
    for i, (text, colour) in enumerate(legend):
        x = pad + i * 240
        out.append(f'<rect x="{x}" y="{height - 18}" width="12" height="4" fill="{colour}"/>')
        out.append(f'<text x="{x + 16}" y="{height - 12}">{text}</text>')
    out.append("</svg>")
    with open(path, "w") as f:
        f.write("\n".join(out) + "\n")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--build", default="build")
    p.add_argument("--reference", default=os.path.join(HERE, "../../../shared/reference/sddpg"))
    p.add_argument("--out", default=None, help="default BUILD/conversion")
    p.add_argument("--count", type=int, default=50, help="episodes per environment")
    p.add_argument("--seed", type=int, default=2020, help="of the evaluation episodes")
    p.add_argument("--calibration", type=int, default=500, help="calibration states used")
    a = p.parse_args()
    build, ref = os.path.abspath(a.build), os.path.abspath(a.reference)
    out = os.path.abspath(a.out or os.path.join(build, "conversion"))
    os.makedirs(out, exist_ok=True)
    sddpgc = os.path.join(build, "compiler/sddpgc")
    emu = os.path.join(build, "runtime/loihi-emu")
    nav = os.path.join(build, "examples/nav/nav-eval")
    world = os.path.join(ref, "training_worlds.world")
    pickles = [os.path.join(ref, "sddpg_bw_5_weights.p"), os.path.join(ref, "sddpg_bw_5_bias.p")]
    poisson = os.path.join(ref, "ddpg_poisson.pt")

    episodes = os.path.join(out, "episodes.csv")
    run([nav, "--world", world, "--generate", "all", "--count", str(a.count), "--seed",
         str(a.seed), "--episodes", episodes, "-q"])
    # Calibration states from other episodes than the evaluation ones.
    calib_episodes = os.path.join(out, "calibration_episodes.csv")
    run([nav, "--world", world, "--generate", "all", "--count", "5", "--seed", "7",
         "--episodes", calib_episodes, "-q"])
    calib = os.path.join(out, "calibration_states.csv")
    run([nav, "--world", world, "--episodes", calib_episodes, "--backend", "ddpg",
         "--checkpoint", poisson, "--out", os.path.join(out, "calibration_run"),
         "--record-states", calib, "-q"])

    rows = []
    for t in TIMESTEPS:
        programs = {"converted": os.path.join(out, f"converted_t{t}.lnet"),
                    "sddpg": os.path.join(out, f"sddpg_t{t}.lnet")}
        run([sddpgc, "convert", poisson, "--states", calib, "--timesteps", str(t),
             "--calibration-limit", str(a.calibration), "-o", programs["converted"],
             "--report", os.path.join(out, f"converted_t{t}.json"), "-q"])
        run([sddpgc, "compile", *pickles, "--timesteps", str(t), "-o", programs["sddpg"], "-q"])
        for kind, lnet in programs.items():
            nav_out = os.path.join(out, f"nav_{kind}_t{t}")
            run([nav, "--world", world, "--episodes", episodes, "--model", lnet, "--out", nav_out,
                 "--seed", "1", "-q"])
            summary = json.load(open(os.path.join(nav_out, "summary.json")))
            report = os.path.join(out, f"emu_{kind}_t{t}.json")
            run([emu, "run", lnet, "--states", calib, "--report", report, "-q"])
            emu_report = json.load(open(report))
            conversion = None
            if kind == "converted":
                conversion = json.load(open(os.path.join(out, f"converted_t{t}.json")))["conversion"]
            rows.append({"kind": kind, "T": t,
                         "label": ("converted ANN" if kind == "converted" else
                                   "SDDPG SAN" + ("" if t == 5 else " (T = 5 weights, longer window)")),
                         "success": summary["success"], "collision": summary["collision"],
                         "timeout": summary["timeout"], "success_rate": summary["success_rate"],
                         "energy_uj": summary["energy_uj_per_inference"],
                         "energy_profile": summary.get("energy_profile", ""),
                         "inferences_per_second": emu_report["inferences_per_second"],
                         "conversion_action_error": None if conversion is None
                         else conversion["mean_action_error"],
                         "conversion_steering_error": None if conversion is None
                         else conversion["steering_error"],
                         "thresholds": None if conversion is None
                         else [conversion["chosen_threshold"],
                               conversion["chosen_output_threshold"]]})
    ddpg_rows = []
    for name in ["ddpg_poisson.pt", "ddpg.pt"]:
        nav_out = os.path.join(out, f"nav_{name}")
        run([nav, "--world", world, "--episodes", episodes, "--backend", "ddpg", "--checkpoint",
             os.path.join(ref, name), "--out", nav_out, "--seed", "1", "-q"])
        s = json.load(open(os.path.join(nav_out, "summary.json")))
        ddpg_rows.append({"label": f"DDPG ANN ({name}, float32 on the CPU)", "success": s["success"],
                          "collision": s["collision"], "timeout": s["timeout"],
                          "success_rate": s["success_rate"]})

    episodes_total = 4 * a.count
    profile = rows[0]["energy_profile"] if rows else ""
    lines = [f"{episodes_total} generated training-world episodes ({a.count} per environment, "
             f"seed {a.seed}), action noise 0.01, emulator backend; energy modelled chip "
             f"(`{profile}` profile) + calibrated host, inferences/s modelled chip (cycle "
             "timing) + calibrated host on "
             f"{a.calibration}+ calibration states; `bench/conversion/run`.", "",
             "| actor | T | success | collision | timeout | energy / inference | inferences/s "
             "| calibration: action / steering error, thresholds hidden / output |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        conv = "" if r["conversion_action_error"] is None else (
            f"{r['conversion_action_error']:.3f} / {r['conversion_steering_error']:.3f}, "
            f"{r['thresholds'][0]:.1f} / {r['thresholds'][1]:.1f}")
        lines.append(f"| {r['label']} | {r['T']} | {r['success']} ({100 * r['success_rate']:.1f} %) "
                     f"| {r['collision']} | {r['timeout']} | {r['energy_uj']:.2f} uJ "
                     f"| {r['inferences_per_second']:.0f} | {conv} |")
    for d in ddpg_rows:
        lines.append(f"| {d['label']} | - | {d['success']} ({100 * d['success_rate']:.1f} %) | "
                     f"{d['collision']} | {d['timeout']} | not modelled | | |")
    table = "\n".join(lines) + "\n"
    with open(os.path.join(out, "conversion.md"), "w") as f:
        f.write(table)
    with open(os.path.join(out, "conversion.json"), "w") as f:
        json.dump({"rows": rows, "ddpg": ddpg_rows}, f, indent=2)
    svg(rows, ddpg_rows, os.path.join(out, "conversion.svg"))
    print(table)


if __name__ == "__main__":
    main()
