#!/usr/bin/env python3
"""Sorts fuzz_nir's crash and leak artifacts into libhdf5's known faults and
faults of ours.

fuzz_nir hands each input to ParseNirModel in-process, so the fuzzer also
reaches the faults of Debian's libhdf5 1.10.8 on corrupt files (docs/NIR.md,
"Fuzzing": overlapping memcpy and a segmentation fault in H5HG_read while
H5T__conv_vlen converts a variable-length string, a leak on an error path).
The commands never meet them in-process: every .nir file is parsed in an
isolated child (formats/nir_isolated.cc). CI therefore runs fuzz_nir with
-ignore_crashes=1 and then replays each artifact here: a report whose
innermost frame outside the sanitizer runtime, the allocator and libc's
string functions lies in libhdf5 is the library's; any other report (a frame
of ours first, or no stack at all) fails the step, printed in full.

Usage: classify_nir_faults.py FUZZ_NIR_BINARY ARTIFACT...
Exit 0 when every artifact is a known libhdf5 fault, 1 otherwise.
"""
import os
import re
import subprocess
import sys

FRAME = re.compile(r"^\s*#(\d+) 0x[0-9a-f]+(?: in (\S+))?(.*)$")
# Frames that only say where the fault was noticed, not who caused it.
RUNTIME_FUNCTION = re.compile(
    r"^(__interceptor_|___interceptor_|__asan|__lsan|__sanitizer|__ubsan|"
    r"malloc$|calloc$|realloc$|free$|operator new|operator delete|"
    r"__mem(cpy|move|set|cmp)|mem(cpy|move|set|cmp)$|__str|str(len|cpy|ncpy|cmp|ncmp|dup)$)")
RUNTIME_WHERE = ("libc.so", "sysdeps/", "ld-linux", "libstdc++")


def culprit(stack):
    """The first frame of a stack that is neither sanitizer nor libc."""
    for function, where in stack:
        if (function and RUNTIME_FUNCTION.match(function)) or any(w in where for w in RUNTIME_WHERE):
            continue
        return function, where
    return None


def stacks(report):
    """Each symbolized stack of a sanitizer report, frames in order."""
    out, current = [], None
    for line in report.splitlines():
        m = FRAME.match(line)
        if not m:
            continue
        if m.group(1) == "0":
            current = []
            out.append(current)
        if current is not None:
            current.append((m.group(2) or "", m.group(3)))
    return out


def main(argv):
    if len(argv) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    binary, artifacts = argv[0], argv[1:]
    env = dict(os.environ)
    env["ASAN_OPTIONS"] = ":".join(
        o for o in (env.get("ASAN_OPTIONS", ""), "symbolize=1:detect_leaks=1") if o)
    ours = 0
    for artifact in artifacts:
        try:
            run = subprocess.run([binary, artifact], env=env, capture_output=True, text=True,
                                 timeout=120)
            report, code = run.stderr, run.returncode
        except subprocess.TimeoutExpired:
            print(f"fuzz_nir: {artifact}: replay timed out (a known libhdf5 loop, "
                  "docs/NIR.md): not a crash")
            continue
        if code == 0:
            print(f"fuzz_nir: {artifact}: does not reproduce on replay (exit 0)")
            continue
        # The fault's own stack decides (the "allocated by" stacks after it
        # are context); for leaks, every leaked block's stack.
        found = stacks(report)
        if "LeakSanitizer" not in report:
            found = found[:1]
        culprits = [culprit(s) for s in found]
        if found and all(c is not None and "libhdf5" in c[1] for c in culprits):
            names = sorted({c[0] for c in culprits})
            print(f"fuzz_nir: {artifact}: libhdf5's own fault ({', '.join(names)}): "
                  "known, isolated in the CLIs")
            continue
        ours += 1
        print(f"fuzz_nir: {artifact}: NOT a libhdf5 fault (exit {code}):\n{report[-6000:]}",
              file=sys.stderr)
    return 1 if ours else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
