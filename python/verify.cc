// sddpg_loihi.verify: `sddpgc verify` (fidelity::Verify) on numpy states.
#include <string>

#include <pybind11/stl.h>

#include "arrays.h"
#include "bindings.h"
#include "errors.h"
#include "sddpg/fidelity/verify.h"
#include "sddpg/formats/nir.h"

namespace py = pybind11;

namespace sddpg::python {
namespace {

py::object Verify(const ProgramHandle& program, py::handle checkpoint, py::handle states,
                  std::uint64_t seed, bool full_precision_rates, const std::string& reset,
                  int limit, int worst, double max_action_error, double min_identical,
                  double min_emulator_agreement, const std::optional<std::string>& format,
                  std::optional<double> nir_dt, int batch) {
  if (batch < 1 || batch > 4096) {
    ThrowValueError("batch = " + std::to_string(batch) + ": expected 1..4096 (1: one at a time)");
  }
  if (limit < 0) ThrowValueError("limit: must be >= 0 (0: every state)");
  if (worst < 0) ThrowValueError("worst: must be >= 0");
  if (!(min_identical >= 0 && min_identical <= 1)) ThrowValueError("min_identical: not in [0, 1]");
  if (!(min_emulator_agreement >= 0 && min_emulator_agreement <= 1)) {
    ThrowValueError("min_emulator_agreement: not in [0, 1]");
  }
  if (!(max_action_error >= 0)) ThrowValueError("max_action_error: must be >= 0");
  const ir::Program& p = *program.program;
  const int timesteps = p.schedule ? static_cast<int>(p.schedule->timesteps) : 5;
  std::string name;
  py::handle no_bias = py::none();
  const ir::SanModel model =
      LoadModelArgument(checkpoint, no_bias, timesteps, format.value_or(""), nir_dt, &name);
  const ir::StatesTrace trace = StatesFromArray(states, static_cast<int>(p.num_inputs));
  fidelity::VerifyOptions options;
  options.seed = seed;
  options.rates = full_precision_rates ? x86_host::RateQuantization::kFullPrecision
                                       : x86_host::RateQuantization::kHundredths;
  options.reset = ValueOrThrow(x86_host::ParseResetPolicy(reset));
  options.max_inferences = limit;
  options.worst = worst;
  options.batch = batch;
  options.max_mean_action_error = max_action_error;
  options.min_identical_outputs = min_identical;
  options.min_emulator_agreement = min_emulator_agreement;
  auto report = [&] {
    py::gil_scoped_release release;
    return fidelity::Verify(p, model, trace, options);
  }();
  if (!report.ok()) ThrowStatus(report.status().WithContext(program.name + " against " + name));
  return JsonToPython(fidelity::VerifyReportJson(*report));
}

}  // namespace

void RegisterVerify(py::module_& m) {
  m.def("verify", &Verify, py::arg("program"), py::kw_only(), py::arg("checkpoint"),
        py::arg("states"), py::arg("seed") = 1, py::arg("full_precision_rates") = false,
        py::arg("reset") = "staggered", py::arg("limit") = 0, py::arg("worst") = 5,
        py::arg("max_action_error") = 0.03, py::arg("min_identical") = 0.75,
        py::arg("min_emulator_agreement") = 0.995, py::arg("format") = py::none(),
        py::arg("nir_dt") = py::none(), py::arg("batch") = 64, R"doc(
The fidelity report of `sddpgc verify`: the program on the emulator, its own
integers dequantized, and the float checkpoint, on identical Poisson input spikes
drawn from `states`; returned as the dict `sddpgc verify --json` prints (per-layer
agreement, identical-output fraction, action error, the worst inferences,
"passed" and "failures").

program: the compiled Program.
checkpoint: the float checkpoint it came from, as compile() takes it: a path, a
  ("w.p", "b.p") pair, or numpy (W, b) arrays.
states: numpy float (inferences, inputs) input probabilities in [0, 1], one
  inference per row (e.g. recorded robot states).
seed: Poisson encoder seed (--seed).
full_precision_rates: spike with probability p itself, not the host's 1/100 rates.
reset: the emulator's host reset policy ("staggered", "epoch", "none").
limit: use at most this many states (0: all).
worst: how many of the worst inferences to list.
max_action_error: fail when the mean |action difference| (emulator vs float,
  [0, 1] action scale) exceeds this (--max-action-error).
min_identical: fail when fewer inferences than this fraction have output counts
  identical to the float checkpoint's (--min-identical).
min_emulator_agreement: fail when the emulator equals its dequantized integers on
  fewer inferences than this fraction (--min-emulator-agreement).
format: override checkpoint content detection ("sddpg", "torch" or "nir").
nir_dt: seconds per step for a NIR checkpoint (--nir-dt); None: its metadata dt, else 1e-4.
batch: the emulator runs this many inferences together in the lanes of the
  batched engine (1..4096, default 64 as `sddpgc verify --batch`; 1: one at a
  time); the report is identical. reset="none" and programs with synaptic delays
  run one at a time.
The GIL is released while it runs (one call; not interruptible midway).
)doc");
}

}  // namespace sddpg::python
