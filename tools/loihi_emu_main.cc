// loihi-emu: runs a compiled program on the emulated chip, one inference per
// input row, and reports spikes, actions, energy and time.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <variant>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "sddpg/base/file_util.h"
#include "sddpg/fidelity/float_reference.h"
#include "sddpg/formats/checkpoint.h"
#include "sddpg/formats/events.h"
#include "sddpg/formats/lnet.h"
#include "sddpg/formats/nir.h"
#include "sddpg/formats/traces.h"
#include "sddpg/ir/program.h"
#include "sddpg/runtime/controller.h"
#include "sddpg/runtime/emu_scale_cli.h"
#include "sddpg/runtime/energy_report.h"
#include "sddpg/runtime/event_runner.h"
#include "sddpg/runtime/html_report.h"
#include "sddpg/runtime/report.h"
#include "sddpg/runtime/run_trace.h"
#include "sddpg/runtime/synthetic_cli.h"
#include "sddpg/runtime/trace_run.h"

namespace {

using sddpg::Status;
using sddpg::StatusOr;
namespace formats = sddpg::formats;
namespace runtime = sddpg::runtime;
namespace x86 = sddpg::x86_host;
namespace ir = sddpg::ir;
namespace fidelity = sddpg::fidelity;

struct RunArgs {
  std::string program;
  std::string states;
  std::string spikes;
  std::string events;     // --events EVENTS.csv|.npy: the generic per-step input
  std::string out_trace;  // --out-trace TRACE.csv|.npy (with --events)
  std::uint64_t seed = 1;
  std::string timing = "cycle";
  std::string energy_profile = "davies2018";
  std::string reset = "staggered";
  std::string out;
  std::string report;
  std::string report_svg;
  std::string html;
  int html_inferences = 100;
  bool trace_layers = false;
  bool full_precision_rates = false;
  double action_noise = 0.0;
  bool quiet = false;
  int batch = 64;                 // --batch: lanes of the batched engine (1: one at a time)
  runtime::EngineOptions engine;  // threads and ranks (emu_scale_cli.h)
};

// The simulator's own speed on this machine, which the peer comparison
// (bench/peers) reads; not the modelled chip time.
void PrintWallTime(const std::string& what, int inferences, double wall_s) {
  std::printf(
      "%s wall time: %.3f s for %d inferences (%.0f inferences/s on this machine, "
      "measured)\n",
      what.c_str(), wall_s, inferences, wall_s > 0 ? inferences / wall_s : 0.0);
}

// --html RUN.html: a RunTrace observes the run (the first --html-inferences
// step by step), and the page is rendered from the same summary as --report.
struct HtmlOutput {
  std::unique_ptr<runtime::RunTrace> trace;  // stable address: the controller points at it

  static StatusOr<HtmlOutput> Start(const RunArgs& args, const ir::Program& program,
                                    runtime::Controller& controller) {
    HtmlOutput html;
    if (args.html.empty()) return html;
    runtime::RunTraceOptions options;
    options.max_inferences = args.html_inferences;
    ASSIGN_OR_RETURN(runtime::RunTrace trace,
                     runtime::RunTrace::Create(program, controller.engine(), options));
    html.trace = std::make_unique<runtime::RunTrace>(std::move(trace));
    controller.set_observer(html.trace.get());
    return html;
  }

  StatusOr<std::string> Render(const RunArgs& args, const ir::Program& program,
                               const runtime::RunSummary& summary,
                               const runtime::Controller& controller) const {
    if (trace == nullptr) return std::string();
    runtime::HtmlReportInput input;
    input.title = "loihi-emu run " + args.program;
    input.program = &program;
    input.summary = &summary;
    input.profile = &controller.energy_profile();
    input.board = &controller.board();
    input.trace = trace.get();
    return runtime::RenderHtmlReport(input);
  }
};

// `run --events`: any program, any number of inputs and outputs, one sample
// per epoch with the chip state reset between samples; OUT.csv holds the
// output spike counts, TRACE.csv the per-step output spikes.
Status RunEmuEvents(const RunArgs& args, const ir::Program& program) {
  if (!args.html.empty() || !args.report_svg.empty()) {
    return sddpg::InvalidArgumentError(
        std::string(args.html.empty() ? "--report-svg" : "--html") +
        " reports a --states or --spikes run (the SDDPG controller); with --events the "
        "outputs are --out, --out-trace and --report");
  }
  ASSIGN_OR_RETURN(const ir::EventStreams events,
                   formats::ReadEvents(args.events, static_cast<int>(program.num_inputs)));
  runtime::EventRunOptions options;
  options.energy_profile = args.energy_profile;
  options.cycle_timing = args.timing == "cycle";
  options.keep_trace = !args.out_trace.empty();
  // Functional timing: the samples in lanes of the batched engine.
  options.batch = static_cast<std::uint32_t>(args.batch);
  const auto started = std::chrono::steady_clock::now();
  ASSIGN_OR_RETURN(const runtime::EventRunResult result,
                   runtime::RunEvents(program, events, options));
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  std::string report_text;
  if (!args.report.empty()) {
    ASSIGN_OR_RETURN(report_text, runtime::EventRunJson(result, program, args.program));
  }
  std::string layer_energy;
  if (!args.quiet) {
    ASSIGN_OR_RETURN(layer_energy, runtime::FormatEventLayerEnergy(result, program));
  }
  if (!args.out.empty()) RETURN_IF_ERROR(formats::WriteOutputCounts(args.out, result.counts));
  if (!args.out_trace.empty()) {
    RETURN_IF_ERROR(formats::WriteOutputTrace(args.out_trace, result.trace));
  }
  if (!args.report.empty()) RETURN_IF_ERROR(sddpg::WriteFileAtomically(args.report, report_text));
  if (!args.quiet) {
    std::cout << runtime::FormatEventRunSummary(result, program) << layer_energy;
    PrintWallTime("emulator (" + args.timing + " timing" +
                      (result.lanes > 1 ? ", batched in " + std::to_string(result.lanes) + " lanes"
                                        : std::string()) +
                      ")",
                  events.num_samples, wall_s);
  }
  return sddpg::OkStatus();
}

// Builds every output first and writes them only when all can be made.
Status WriteRunOutputs(const RunArgs& args, const ir::ActionsTrace& actions,
                       const runtime::RunSummary& summary, const std::string& html_text,
                       int inferences, double wall_s, const std::string& how = "") {
  std::string actions_text, report_text, svg_text;
  if (!args.out.empty()) {
    ASSIGN_OR_RETURN(actions_text, formats::FormatActionsCsv(actions));
  }
  if (!args.report.empty()) report_text = runtime::RunSummaryJson(summary);
  if (!args.report_svg.empty()) svg_text = runtime::RunSummarySvg(summary);
  if (!args.out.empty()) RETURN_IF_ERROR(sddpg::WriteFileAtomically(args.out, actions_text));
  if (!args.report.empty()) RETURN_IF_ERROR(sddpg::WriteFileAtomically(args.report, report_text));
  if (!args.report_svg.empty()) {
    RETURN_IF_ERROR(sddpg::WriteFileAtomically(args.report_svg, svg_text));
  }
  if (!args.html.empty()) RETURN_IF_ERROR(sddpg::WriteFileAtomically(args.html, html_text));
  if (!args.quiet) {
    std::cout << runtime::FormatRunSummary(summary);
    PrintWallTime("emulator (" + args.timing + " timing" + how + ")", inferences, wall_s);
    if (!args.html.empty()) std::cout << "html report: " << args.html << "\n";
  }
  return sddpg::OkStatus();
}

Status RunEmu(const RunArgs& args) {
  ASSIGN_OR_RETURN(const ir::Program program, formats::ReadProgramFile(args.program));
  if (!args.events.empty()) return RunEmuEvents(args, program);
  if (!args.out_trace.empty()) {
    return sddpg::InvalidArgumentError("--out-trace needs --events (the generic input)");
  }
  if (program.provenance != nullptr) {
    for (const std::string& option : program.provenance->compiler_options) {
      if (option == "inference_reset=host") {
        return sddpg::InvalidArgumentError(
            args.program +
            ": compiled with --inference-reset host (its recurrent layers need the chip state "
            "reset between inferences), which --states and --spikes run back to back; run it "
            "with --events");
      }
    }
  }
  runtime::ControllerConfig config;
  config.seed = args.seed;
  config.noise_seed = args.seed ^ 0x5eed5eed5eedull;
  config.rates = args.full_precision_rates ? x86::RateQuantization::kFullPrecision
                                           : x86::RateQuantization::kHundredths;
  ASSIGN_OR_RETURN(config.reset, x86::ParseResetPolicy(args.reset));
  config.energy_profile = args.energy_profile;
  config.decoder.action_noise = args.action_noise;
  ASSIGN_OR_RETURN(config.timing, runtime::ParseTimingMode(args.timing));
  config.engine = args.engine;

  std::optional<ir::StatesTrace> states;
  std::optional<ir::SpikesTrace> spikes;
  const int inputs = static_cast<int>(program.num_inputs);
  const int timesteps = static_cast<int>(program.schedule->timesteps);
  if (!args.states.empty()) {
    ASSIGN_OR_RETURN(states, formats::ReadStatesCsv(args.states, inputs));
  } else {
    ASSIGN_OR_RETURN(spikes, formats::ReadSpikesCsv(args.spikes, inputs, timesteps));
  }
  const runtime::TraceInput input = runtime::TraceInput::Of(states, spikes);
  runtime::TraceRunOptions options;
  // The HTML page traces one engine, so it runs one inference at a time.
  options.batch = args.html.empty() && args.batch > 1 ? static_cast<std::uint32_t>(args.batch) : 1;
  options.trace_layers = args.trace_layers;
  options.program_path = args.program;
  ASSIGN_OR_RETURN(const std::optional<runtime::TraceRun> batched,
                   runtime::RunTraceBatched(program, config, input, options));
  if (batched) {
    return WriteRunOutputs(args, batched->actions, batched->summary, "", input.inferences,
                           batched->wall_s,
                           ", batched in " + std::to_string(batched->lanes) + " lanes");
  }
  ASSIGN_OR_RETURN(runtime::Controller controller, runtime::Controller::Create(program, config));
  runtime::RunRecorder recorder(program, controller, config.timing);
  ASSIGN_OR_RETURN(const HtmlOutput html, HtmlOutput::Start(args, program, controller));
  ASSIGN_OR_RETURN(const runtime::TraceRun run,
                   runtime::RunTraceSequential(program, controller, recorder, input, options));
  ASSIGN_OR_RETURN(const std::string html_text,
                   html.Render(args, program, run.summary, controller));
  return WriteRunOutputs(args, run.actions, run.summary, html_text, input.inferences, run.wall_s);
}

struct ReferenceArgs {
  std::vector<std::string> checkpoint;
  std::string states;
  std::string spikes;
  std::string events;
  std::string out_trace;
  double nir_dt_s = formats::kDefaultNirDtSeconds;
  CLI::Option* nir_dt_option = nullptr;
  CLI::Option* nir_reset_option = nullptr;
  std::string nir_reset = "zero";
  int timesteps = 5;
  std::uint64_t seed = 1;
  bool full_precision_rates = false;
  std::string out;
  bool trace_layers = false;
  bool quiet = false;
};

// `reference --events`: the float model on event streams, T from the
// streams; OUT.csv / TRACE.csv as `run --events` writes them.
Status RunReferenceEvents(const ReferenceArgs& args, const ir::SanModel& model,
                          fidelity::FloatReferenceExecutor& executor) {
  ASSIGN_OR_RETURN(const ir::EventStreams events,
                   formats::ReadEvents(args.events, model.num_inputs));
  const int m = model.num_outputs();
  ir::OutputCounts counts{m, events.num_samples, {}};
  ir::OutputTrace trace;
  trace.num_outputs = m;
  trace.CopyStepsFrom(events);
  // A read-out last layer (LI / CubaLI): its voltages, in float units.
  counts.readout = trace.readout = model.layers.back().neuron.readout;
  fidelity::FloatInference out;
  const auto started = std::chrono::steady_clock::now();
  for (int s = 0; s < events.num_samples; ++s) {
    const int steps = events.Timesteps(s);
    RETURN_IF_ERROR(executor.Run(events.Sample(s), steps, &out));
    counts.counts.insert(counts.counts.end(), out.output_counts().begin(),
                         out.output_counts().end());
    trace.values.insert(trace.values.end(), out.output_trace.begin(), out.output_trace.end());
    if (counts.readout && steps > 0) {
      const std::size_t last = static_cast<std::size_t>(steps - 1) * m;
      counts.readout_values.insert(counts.readout_values.end(), out.output_voltage.begin() + last,
                                   out.output_voltage.begin() + last + m);
      trace.readout_values.insert(trace.readout_values.end(), out.output_voltage.begin(),
                                  out.output_voltage.end());
    }
  }
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  if (!args.out.empty()) RETURN_IF_ERROR(formats::WriteOutputCounts(args.out, counts));
  if (!args.out_trace.empty()) RETURN_IF_ERROR(formats::WriteOutputTrace(args.out_trace, trace));
  if (!args.quiet) {
    std::cout << "float reference: " << model.ShapeString()
              << ", T = " << (events.ragged() ? "up to " : "") << events.timesteps
              << (events.ragged() ? " (per sample, from the events), " : " (from the events), ")
              << events.num_samples << " samples\n";
    PrintWallTime("float reference", events.num_samples, wall_s);
  }
  return sddpg::OkStatus();
}

// The float SAN (fidelity::FloatReferenceExecutor, SDDPG.md 1) on the same
// inputs as `run`: the yardstick, and the peer simulators' reference.
Status RunReference(const ReferenceArgs& args) {
  formats::CheckpointOptions load;
  load.timesteps = args.timesteps;
  load.torch_is_spiking = true;
  load.nir.dt_s = args.nir_dt_s;
  load.nir.dt_explicit = args.nir_dt_option != nullptr && args.nir_dt_option->count() > 0;
  ASSIGN_OR_RETURN(load.nir.reset, formats::ParseNirReset(args.nir_reset));
  load.nir.reset_explicit = args.nir_reset_option != nullptr && args.nir_reset_option->count() > 0;
  ASSIGN_OR_RETURN(const formats::ActorModel actor,
                   formats::LoadActorCheckpoint(args.checkpoint, load));
  const auto* model = std::get_if<ir::SanModel>(&actor);
  if (model == nullptr) return sddpg::InvalidArgumentError("checkpoint is not a spiking actor");
  for (const std::string& c : model->provenance.conversions) {
    if (c.rfind("warning: ", 0) == 0) std::cerr << c << "\n";
  }
  ASSIGN_OR_RETURN(fidelity::FloatReferenceExecutor executor,
                   fidelity::FloatReferenceExecutor::Create(*model));
  if (!args.events.empty()) return RunReferenceEvents(args, *model, executor);
  if (!args.out_trace.empty()) {
    return sddpg::InvalidArgumentError("--out-trace needs --events (the generic input)");
  }
  const int inputs = model->num_inputs;
  const int timesteps = args.timesteps;
  std::optional<ir::StatesTrace> states;
  std::optional<ir::SpikesTrace> spikes;
  if (!args.states.empty()) {
    ASSIGN_OR_RETURN(states, formats::ReadStatesCsv(args.states, inputs));
  } else {
    ASSIGN_OR_RETURN(spikes, formats::ReadSpikesCsv(args.spikes, inputs, timesteps));
  }
  const int inferences = states ? states->num_rows() : spikes->num_inferences;
  x86::PoissonEncoder encoder(args.seed, args.full_precision_rates
                                             ? x86::RateQuantization::kFullPrecision
                                             : x86::RateQuantization::kHundredths);
  x86::RateDecoder decoder({}, 0);
  const std::size_t per_inference = static_cast<std::size_t>(timesteps) * inputs;
  std::vector<std::uint8_t> encoded(per_inference);
  ir::ActionsTrace actions;
  actions.num_outputs = model->num_outputs();
  actions.num_layers = args.trace_layers ? static_cast<int>(model->layers.size()) : 0;
  actions.rows.reserve(inferences);
  fidelity::FloatInference out;
  double wall_s = 0;
  for (int n = 0; n < inferences; ++n) {
    std::span<const std::uint8_t> in;
    if (states) {
      encoder.EncodeWindow(states->Row(n), timesteps, encoded);
      in = encoded;
    } else {
      in = std::span(spikes->spikes).subspan(n * per_inference, per_inference);
    }
    const auto started = std::chrono::steady_clock::now();
    RETURN_IF_ERROR(executor.Run(in, timesteps, &out));
    wall_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    ir::ActionRow row;
    row.inference = n;
    row.counts.assign(out.output_counts().begin(), out.output_counts().end());
    if (row.counts.size() >= 2) {
      const x86::WheelCommand c = decoder.Decode(row.counts, timesteps);
      row.left_mps = c.left_mps;
      row.right_mps = c.right_mps;
    }
    if (args.trace_layers) {
      for (const auto& layer : out.neuron_spike_counts) {
        long total = 0;
        for (int c : layer) total += c;
        row.layer_spikes.push_back(static_cast<std::uint64_t>(total));
      }
    }
    actions.rows.push_back(std::move(row));
  }
  if (!args.out.empty()) {
    ASSIGN_OR_RETURN(const std::string text, formats::FormatActionsCsv(actions));
    RETURN_IF_ERROR(sddpg::WriteFileAtomically(args.out, text));
  }
  if (!args.quiet) {
    std::cout << "float reference: " << model->ShapeString() << ", T = " << timesteps << ", "
              << inferences << " inferences\n";
    PrintWallTime("float reference", inferences, wall_s);
  }
  return sddpg::OkStatus();
}

}  // namespace

int main(int argc, char** argv) {
  auto session = runtime::ScaleSession::Start(&argc, &argv);
  if (!session.ok()) {
    std::cerr << "loihi-emu: error: " << session.status().message() << "\n";
    return 1;
  }
  CLI::App app{
      "loihi-emu: runs a compiled SAN program (.lnet) on an emulated Loihi chip, bit-exactly,\n"
      "one inference per input row, and reports actions, spike counts, energy and time.\n"
      "Chip energy is modelled from event counters and an energy profile; chip time from the\n"
      "cycle-level timing model; host (embedded x86 + channel) costs are calibrated to the\n"
      "SDDPG paper's measured Table II."};
  app.require_subcommand(1);
  // The lnet schema versions it reads.
  app.set_version_flag("--version", "loihi-emu 0.1.0 (lnet schemas 1.." +
                                        std::to_string(sddpg::ir::kLnetSchemaVersion) + ")");
  RunArgs args;
  CLI::App* run = app.add_subcommand(
      "run", "Run NET.lnet on --states or --spikes (SDDPG actors) or --events (any program)");
  run->add_option("program", args.program, "Compiled program (.lnet)")
      ->required()
      ->check(CLI::ExistingFile);
  auto* states = run->add_option("--states", args.states,
                                 "STATES.csv: header p0..p{N-1}, input probabilities in [0,1]; "
                                 "Poisson-encoded by the emulated x86")
                     ->check(CLI::ExistingFile);
  auto* spikes = run->add_option("--spikes", args.spikes,
                                 "SPIKES.csv: header inference,t,i0..i{N-1}, explicit 0/1 spikes, "
                                 "t = 1..T")
                     ->check(CLI::ExistingFile);
  auto* events = run->add_option("--events", args.events,
                                 "EVENTS.csv (header sample,t,i0..i{N-1}, 0/1 spikes, rows t = "
                                 "1..T_s per sample; T_s may differ between samples and is at "
                                 "most the program's --timesteps) or EVENTS.npy ((samples, T, "
                                 "inputs)): the generic input for any program; each sample runs "
                                 "its own T_s steps, the chip state reset between samples; --out "
                                 "writes OUT.csv (sample,o0..: output spike counts, or final "
                                 "read-out values)")
                     ->check(CLI::ExistingFile);
  run->add_option("--out-trace", args.out_trace,
                  "With --events: TRACE.csv (sample,t,o0..: output spikes per step t = 1..T_s, "
                  "aligned to the input steps) or TRACE.npy (samples of one T only)");
  states->excludes(spikes);
  spikes->excludes(states);
  events->excludes(states);
  events->excludes(spikes);
  run->add_option("--seed", args.seed, "Poisson encoder seed (same seed, same output)")
      ->capture_default_str();
  run->add_option("--timing", args.timing,
                  "cycle: cycle-level chip timing (chip time modelled); functional: counters "
                  "only (identical spikes, no chip time, so no inferences/s)")
      ->check(CLI::IsMember({"functional", "cycle"}))
      ->capture_default_str();
  run->add_option("--energy-profile", args.energy_profile,
                  "Chip energy and latency profile: davies2018 (Davies et al. 2018, Table 2; "
                  "the default, closest to the paper's measured energy) or sanafe (SANA-FE's "
                  "calibrated Loihi set)")
      ->check(CLI::IsMember({"davies2018", "sanafe"}))
      ->capture_default_str();
  run->add_option("--reset", args.reset,
                  "staggered: compiled per-layer resets (matches the float model); epoch: clear "
                  "all at epoch end; none: as the reference chip ran")
      ->check(CLI::IsMember({"staggered", "epoch", "none"}))
      ->capture_default_str();
  run->add_flag("--full-precision-rates", args.full_precision_rates,
                "Do not quantize input probabilities to 1/100 (the reference encoder does)");
  run->add_option("--action-noise", args.action_noise,
                  "e in a = (1-e) a + e N(0,1) on the decoded actions (0: deterministic)")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  run->add_option("--out", args.out,
                  "ACTIONS.csv: inference,count0,count1,left_mps,right_mps[,layer0..]");
  run->add_option("--report", args.report,
                  "REPORT.json with energy, time and counters (with --events: per sample, per "
                  "core and per layer)");
  run->add_option("--report-svg", args.report_svg, "Bar chart of the energy per category and core");
  run->add_option("--html", args.html,
                  "RUN.html: one self-contained page (no external URL): the chip mesh coloured by "
                  "energy or use per core, energy per category and layer, spike rasters and the "
                  "per-step critical path of the first --html-inferences");
  run->add_option("--html-inferences", args.html_inferences,
                  "Inferences recorded step by step for --html (rasters, critical path)")
      ->check(CLI::Range(0, 10000))
      ->capture_default_str();
  run->add_flag("--trace-layers", args.trace_layers,
                "Add per-layer spike counts per inference to ACTIONS.csv");
  run->add_option("--batch", args.batch,
                  "With --timing functional: inferences (or --events samples) stepped together "
                  "by the batched engine (identical outputs; 1: one at a time). Cycle timing, "
                  "--html, --reset none, --threads/ranks, programs with synaptic delays and, with "
                  "--events, programs with shared convolutions (population axons, slower in "
                  "lanes) run one at a time")
      ->check(CLI::Range(1, 4096))
      ->capture_default_str();
  run->add_flag("-q,--quiet", args.quiet, "Print nothing on success");
  runtime::ScaleArgs scale;
  runtime::AddScaleOptions(run, &scale);

  ReferenceArgs ref;
  CLI::App* reference = app.add_subcommand(
      "reference",
      "Run the float SAN (float32, no delays, SDDPG.md 1) of a checkpoint on --states or "
      "--spikes: the yardstick the emulator is verified against, with the same ACTIONS.csv "
      "output (--trace-layers: whole-layer spike counts).");
  reference->add_option("checkpoint", ref.checkpoint, "WEIGHTS.p BIAS.p, MODEL.pt or MODEL.nir")
      ->required()
      ->check(CLI::ExistingFile);
  auto* ref_states = reference->add_option("--states", ref.states, "STATES.csv (Poisson-encoded)")
                         ->check(CLI::ExistingFile);
  auto* ref_spikes = reference->add_option("--spikes", ref.spikes, "SPIKES.csv (explicit spikes)")
                         ->check(CLI::ExistingFile);
  auto* ref_events =
      reference
          ->add_option("--events", ref.events,
                       "EVENTS.csv or .npy as for run --events (each sample's T from the "
                       "file); --out writes "
                       "OUT.csv (output spike counts per sample)")
          ->check(CLI::ExistingFile);
  reference->add_option("--out-trace", ref.out_trace,
                        "With --events: TRACE.csv or .npy, output spikes per step");
  ref.nir_dt_option =
      reference
          ->add_option("--nir-dt", ref.nir_dt_s,
                       "For a .nir checkpoint: the time step in seconds (a graph's "
                       "/node/metadata/dt is used when present and this is not given)")
          ->check(CLI::PositiveNumber)
          ->capture_default_str();
  ref.nir_reset_option =
      reference
          ->add_option(
              "--nir-reset", ref.nir_reset,
              "For a .nir checkpoint: how its neurons reset, zero (v = 0) or subtract (snnTorch's "
              "v -= v_threshold, the float model a subtract-trained graph needs). Without it a "
              "neuron whose file records reset_mechanism = 'subtract' is read as subtract")
          ->check(CLI::IsMember({"zero", "subtract"}))
          ->capture_default_str();
  ref_states->excludes(ref_spikes);
  ref_spikes->excludes(ref_states);
  ref_events->excludes(ref_states);
  ref_events->excludes(ref_spikes);
  reference->add_option("--timesteps", ref.timesteps, "T, timesteps per inference")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  reference->add_option("--seed", ref.seed, "Poisson encoder seed for --states")
      ->capture_default_str();
  reference->add_flag("--full-precision-rates", ref.full_precision_rates,
                      "Do not quantize input probabilities to 1/100");
  reference->add_option("--out", ref.out,
                        "ACTIONS.csv: inference,count0,count1,left_mps,right_mps");
  reference->add_flag("--trace-layers", ref.trace_layers, "Add per-layer spike counts");
  reference->add_flag("-q,--quiet", ref.quiet, "Print nothing on success");
  runtime::SyntheticArgs synthetic_args;
  CLI::App* synthetic = runtime::AddSyntheticCommand(app, &synthetic_args);
  try {
    app.parse(argc, argv);
    if (run->parsed() && args.states.empty() && args.spikes.empty() && args.events.empty()) {
      throw CLI::RequiredError("one of --states, --spikes or --events");
    }
    if (reference->parsed() && ref.states.empty() && ref.spikes.empty() && ref.events.empty()) {
      throw CLI::RequiredError("one of --states, --spikes or --events");
    }
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  const bool is_run = run->parsed();
  const runtime::ScaleSession& where = **session;
  if (synthetic->parsed()) {
    if (where.rank() != 0) return 0;
    const Status made = runtime::RunSynthetic(synthetic_args);
    if (made.ok()) return 0;
    std::cerr << "loihi-emu synthetic: error: " << made.message() << "\n";
    where.AbortAll(1);
  }
  if (where.rank() != 0) {  // under mpirun: rank 0 alone reads inputs and writes outputs
    const Status followed = is_run ? where.Follow(args.program, scale) : sddpg::OkStatus();
    if (followed.ok()) return 0;
    std::cerr << "loihi-emu run: error (rank " << where.rank() << "): " << followed.message()
              << "\n";
    where.AbortAll(1);
  }
  args.engine = where.Engine(scale);
  const Status status = is_run ? RunEmu(args) : RunReference(ref);
  if (!status.ok()) {
    std::cerr << "loihi-emu " << (is_run ? "run" : "reference") << ": error: " << status.message()
              << "\n";
    where.AbortAll(1);
  }
  return 0;
}
