// sddpg_loihi.Controller: runtime::Controller, the robot embedding API, one
// state at a time. act() reads the state in place from its buffer (or
// converts float64 into a buffer made at construction), releases the GIL
// for the inference, and allocates nothing on the C++ side; the result
// tuple is its only Python allocation.
//
// sddpg_loihi.run_states: many states at once, as `loihi-emu run --states`
// runs them (runtime::RunTraceBatched in the lanes of the batched engine,
// else RunTraceSequential on one Controller).
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include "arrays.h"
#include "bindings.h"
#include "errors.h"
#include "sddpg/runtime/batch_engine.h"
#include "sddpg/runtime/controller.h"
#include "sddpg/runtime/report.h"
#include "sddpg/runtime/trace_run.h"

namespace py = pybind11;

namespace sddpg::python {
namespace {

// The configuration `loihi-emu run --states` builds from the same options.
runtime::ControllerConfig MakeConfig(std::uint64_t seed, const std::string& timing,
                                     const std::string& energy_profile, const std::string& reset,
                                     double action_noise, bool full_precision_rates) {
  if (!(action_noise >= 0.0 && action_noise <= 1.0)) {
    ThrowValueError("action_noise: " + std::to_string(action_noise) + " is not in [0, 1]");
  }
  runtime::ControllerConfig config;
  config.seed = seed;
  config.noise_seed = seed ^ 0x5eed5eed5eedull;
  config.rates = full_precision_rates ? x86_host::RateQuantization::kFullPrecision
                                      : x86_host::RateQuantization::kHundredths;
  config.reset = ValueOrThrow(x86_host::ParseResetPolicy(reset));
  config.energy_profile = std::string(EnergyProfileOption(energy_profile)->name);
  config.decoder.action_noise = action_noise;
  config.timing = ValueOrThrow(runtime::ParseTimingMode(timing));
  return config;
}

class Controller {
 public:
  Controller(const ProgramHandle& program, std::uint64_t seed, const std::string& timing,
             const std::string& energy_profile, const std::string& reset, double action_noise,
             bool full_precision_rates)
      : program_(program) {
    const runtime::ControllerConfig config =
        MakeConfig(seed, timing, energy_profile, reset, action_noise, full_precision_rates);
    controller_.emplace(ValueOrThrow(runtime::Controller::Create(*program_.program, config)));
    recorder_.emplace(*program_.program, *controller_, config.timing);
    chip_time_modelled_ = config.timing == runtime::TimingMode::kCycle;
    converted_.resize(controller_->num_inputs());
    spikes_.resize(static_cast<std::size_t>(controller_->timesteps()) * controller_->num_inputs());
  }

  py::tuple Act(py::handle state) {
    const int inputs = controller_->num_inputs();
    const BufferView view(state, "state");
    view.RequireKind(false, true, "float32 or float64 input probabilities");
    if (view.ndim() != 1 || view.shape(0) != inputs) {
      ThrowValueError("state: expected shape (" + std::to_string(inputs) + ",), got " +
                      view.ShapeString());
    }
    std::span<const float> probabilities;
    if (view.itemsize() == 4 && view.is_c_contiguous()) {
      probabilities = std::span(reinterpret_cast<const float*>(view.data()), inputs);
    } else {
      for (int i = 0; i < inputs; ++i) {
        converted_[i] = static_cast<float>(view.ReadDouble(view.At(i)));
      }
      probabilities = converted_;
    }
    return Run([&] { return controller_->Act(probabilities, &last_); });
  }

  py::tuple ActOnSpikes(py::handle spikes) {
    const int inputs = controller_->num_inputs();
    const int timesteps = controller_->timesteps();
    const std::string expected =
        "(T = " + std::to_string(timesteps) + ", inputs = " + std::to_string(inputs) + ")";
    const BufferView view(spikes, "spikes");
    view.RequireKind(true, false, "integer (or bool) spikes, 0 or 1");
    view.RequireShape(2, expected);
    if (view.shape(0) != timesteps || view.shape(1) != inputs) {
      ThrowValueError("spikes: expected shape " + expected + ", got " + view.ShapeString());
    }
    std::size_t k = 0;
    for (int t = 0; t < timesteps; ++t) {
      for (int i = 0; i < inputs; ++i, ++k) {
        const std::int64_t v = view.ReadInteger(view.At(t, i));
        if (v != 0 && v != 1) {
          ThrowValueError("spikes[" + std::to_string(t) + ", " + std::to_string(i) +
                          "] = " + std::to_string(v) + ": explicit spikes are 0 or 1");
        }
        spikes_[k] = static_cast<std::uint8_t>(v);
      }
    }
    return Run([&] { return controller_->ActOnSpikes(spikes_, &last_); });
  }

  py::dict Last() const {
    py::dict d;
    d["left_mps"] = last_.command.left_mps;
    d["right_mps"] = last_.command.right_mps;
    d["counts"] = py::make_tuple(last_.counts[0], last_.counts[1]);
    d["inputs_clamped"] = last_.inputs_clamped;
    d["chip_energy_uj"] = last_.chip_energy_uj;
    d["host_energy_uj"] = last_.host_energy_uj;
    // Not modelled in functional timing: None, as run_states' report and
    // `loihi-emu run --timing functional` have it (not a modelled 0).
    d["chip_time_us"] =
        chip_time_modelled_ ? py::object(py::float_(last_.chip_time_us)) : py::none();
    d["host_time_us"] = last_.host_time_us;
    d["synaptic_ops"] = last_.synaptic_ops;
    d["spikes"] = last_.spikes;
    return d;
  }

  py::object Report() const {
    return JsonToPython(runtime::RunSummaryJson(recorder_->Summarize(program_.name)));
  }

  const runtime::Controller& controller() const { return *controller_; }
  const ProgramHandle& program() const { return program_; }

  // The recorder refers to the controller inside this object.
  Controller(const Controller&) = delete;
  Controller& operator=(const Controller&) = delete;

 private:
  // One inference with the GIL released. The busy flag (read and set under
  // the GIL) refuses a second thread entering this Controller meanwhile.
  template <typename Inference>
  py::tuple Run(Inference inference) {
    if (busy_) ThrowRuntimeError("Controller is already running an inference in another thread");
    busy_ = true;
    runtime::ControllerStatus status;
    {
      py::gil_scoped_release release;
      status = inference();
    }
    busy_ = false;
    return Finish(status);
  }

  py::tuple Finish(runtime::ControllerStatus status) {
    if (status == runtime::ControllerStatus::kInvalidInput) {
      ThrowValueError("the controller refused the input (wrong size)");
    }
    if (status != runtime::ControllerStatus::kOk) {
      ThrowStatus(InternalError("the emulator refused an action it prepared itself"));
    }
    recorder_->EndInference(last_);
    return py::make_tuple(last_.command.left_mps, last_.command.right_mps);
  }

  ProgramHandle program_;
  std::optional<runtime::Controller> controller_;
  std::optional<runtime::RunRecorder> recorder_;
  runtime::ActResult last_;
  std::vector<float> converted_;
  std::vector<std::uint8_t> spikes_;
  bool busy_ = false;
  bool chip_time_modelled_ = true;  // cycle timing: the timing model's chip time per act
};

// What run_states returns.
struct StatesResult {
  py::array_t<std::int32_t> counts;
  py::array_t<double> actions;
  py::object layer_spikes = py::none();
  py::object report;
  int lanes = 0;
};

StatesResult RunStates(const ProgramHandle& program, py::handle states, std::uint64_t seed,
                       const std::string& timing, const std::string& energy_profile,
                       const std::string& reset, double action_noise, bool full_precision_rates,
                       int batch, bool trace_layers) {
  if (batch < 1 || batch > static_cast<int>(runtime::BatchEngine::kMaxLanes)) {
    ThrowValueError("batch = " + std::to_string(batch) + ": expected 1.." +
                    std::to_string(runtime::BatchEngine::kMaxLanes) + " (1: one at a time)");
  }
  const ir::Program& p = *program.program;
  const runtime::ControllerConfig config =
      MakeConfig(seed, timing, energy_profile, reset, action_noise, full_precision_rates);
  if (p.provenance != nullptr) {
    for (const std::string& option : p.provenance->compiler_options) {
      if (option == "inference_reset=host") {
        ThrowValueError(program.name +
                        ": compiled with inference reset host (its recurrent layers need the "
                        "chip state reset between inferences), which run_states runs back to "
                        "back; run it with Emulator.run");
      }
    }
  }
  // Made before the GIL is released: the Controller's own checks (two
  // outputs, a schedule) are a ValueError here, as for Controller().
  runtime::Controller controller = ValueOrThrow(runtime::Controller::Create(p, config));
  const ir::StatesTrace trace = StatesFromArray(states, static_cast<int>(p.num_inputs));
  const runtime::TraceInput input{trace.probabilities, {}, trace.num_rows()};
  runtime::TraceRunOptions options;
  options.batch = static_cast<std::uint32_t>(batch);
  options.trace_layers = trace_layers;
  options.program_path = program.name;
  StatusOr<runtime::TraceRun> ran = InternalError("not run");
  {
    py::gil_scoped_release release;
    auto batched = runtime::RunTraceBatched(p, config, input, options);
    if (!batched.ok()) {
      ran = batched.status();
    } else if (batched->has_value()) {
      ran = std::move(**batched);
    } else {
      runtime::RunRecorder recorder(p, controller, config.timing);
      ran = runtime::RunTraceSequential(p, controller, recorder, input, options);
    }
  }
  if (!ran.ok()) ThrowStatus(ran.status());
  const auto n = static_cast<Py_ssize_t>(ran->actions.rows.size());
  StatesResult result;
  result.counts = py::array_t<std::int32_t>({n, Py_ssize_t{2}});
  result.actions = py::array_t<double>({n, Py_ssize_t{2}});
  const auto layers = static_cast<Py_ssize_t>(ran->actions.num_layers);
  py::array_t<std::int64_t> layer_spikes;
  if (trace_layers) layer_spikes = py::array_t<std::int64_t>({n, layers});
  for (Py_ssize_t i = 0; i < n; ++i) {
    const ir::ActionRow& row = ran->actions.rows[static_cast<std::size_t>(i)];
    result.counts.mutable_at(i, 0) = static_cast<std::int32_t>(row.counts[0]);
    result.counts.mutable_at(i, 1) = static_cast<std::int32_t>(row.counts[1]);
    result.actions.mutable_at(i, 0) = row.left_mps;
    result.actions.mutable_at(i, 1) = row.right_mps;
    for (Py_ssize_t l = 0; trace_layers && l < layers; ++l) {
      layer_spikes.mutable_at(i, l) =
          static_cast<std::int64_t>(row.layer_spikes[static_cast<std::size_t>(l)]);
    }
  }
  if (trace_layers) result.layer_spikes = std::move(layer_spikes);
  result.report = JsonToPython(runtime::RunSummaryJson(ran->summary));
  result.lanes = static_cast<int>(ran->lanes);
  return result;
}

// act() is a plain METH_O method rather than a pybind11 function: the
// pybind11 dispatcher allocates its argument vectors on every call, and a
// robot loop calls act() at every control step.
PyObject* ActMethod(PyObject* self, PyObject* state) noexcept {
  try {
    return py::cast<Controller&>(py::handle(self)).Act(state).release().ptr();
  } catch (py::error_already_set& e) {
    e.restore();
  } catch (py::builtin_exception& e) {
    e.set_error();
  } catch (const std::exception& e) {
    PyErr_SetString(PyExc_RuntimeError, e.what());
  }
  return nullptr;
}

PyMethodDef act_method = {"act", ActMethod, METH_O, R"doc(act($self, state, /)
--

One inference: state is a numpy float32 or float64 array (num_inputs,), the
input probabilities in [0, 1] (24 for the SDDPG actor). Values that are NaN,
infinite or outside [0, 1] are clamped and counted in last()["inputs_clamped"].
Returns (left_mps, right_mps). float32 C-contiguous states are read in place;
no allocation but the result tuple.
)doc"};

}  // namespace

void RegisterController(py::module_& m) {
  auto cls =
      py::class_<Controller>(m, "Controller", R"doc(
Controller(program, seed=1, timing="cycle", energy_profile="davies2018", reset="staggered",
           action_noise=0.0, full_precision_rates=False)

The robot embedding API (C++ runtime::Controller): one inference per control step.
act(state) Poisson-encodes the input probabilities on the emulated x86, runs the
compiled epoch on the emulated chip and decodes the two output counts into wheel
speeds (SDDPG.md 3). Everything is prepared here; act() allocates nothing on the
C++ side.

program: a Program with two outputs (left, right), e.g. compile("w.p", "b.p").
seed: Poisson encoder seed; the same seed gives the same spikes (loihi-emu --seed).
timing: "cycle" (chip time modelled per call) or "functional" (counters only:
  chip time not modelled, None in last() and report()).
energy_profile: "davies2018" (default, as loihi-emu) or "sanafe", the per-event chip energies.
reset: "staggered", "epoch" or "none" (see Emulator).
action_noise: e in a = (1 - e) a + e N(0, 1) on the decoded actions (0: none).
full_precision_rates: spike with probability p itself instead of the host's 1/100 rates.
)doc")
          .def(py::init<const ProgramHandle&, std::uint64_t, const std::string&, const std::string&,
                        const std::string&, double, bool>(),
               py::arg("program"), py::arg("seed") = 1, py::arg("timing") = "cycle",
               py::arg("energy_profile") = "davies2018", py::arg("reset") = "staggered",
               py::arg("action_noise") = 0.0, py::arg("full_precision_rates") = false)
          .def("act_on_spikes", &Controller::ActOnSpikes, py::arg("spikes"), R"doc(
One inference on explicit input spikes: integer numpy array (T, num_inputs) of
0 or 1. Returns (left_mps, right_mps).
)doc")
          .def("last", &Controller::Last, R"doc(
The last inference as a dict: left_mps, right_mps, counts (left, right),
inputs_clamped, chip_energy_uj (modelled), chip_time_us (modelled by the
cycle-level timing model; None with timing="functional": not modelled),
host_energy_uj and host_time_us (calibrated), synaptic_ops, spikes.
)doc")
          .def("report", &Controller::Report, R"doc(
The run report over every act since construction, as a dict with the figures of
`loihi-emu run --report` (see RunResult.report).
)doc")
          .def_property_readonly(
              "num_inputs", [](const Controller& c) { return c.controller().num_inputs(); },
              "Inputs per state.")
          .def_property_readonly(
              "timesteps", [](const Controller& c) { return c.controller().timesteps(); },
              "T, input timesteps per inference.")
          .def_property_readonly(
              "program", [](const Controller& c) { return c.program(); }, "The Program it runs.");

  py::class_<StatesResult>(m, "StatesResult", R"doc(
What run_states returns.

counts: numpy int32 (inferences, 2), the left and right output spike counts
  (ACTIONS.csv's count0, count1).
actions: numpy float64 (inferences, 2), the decoded wheel speeds left_mps,
  right_mps in m/s.
layer_spikes: with trace_layers=True, numpy int64 (inferences, layers), each
  layer's spikes in each inference (`loihi-emu run --trace-layers`); else None.
report: dict, the figures of `loihi-emu run --report REPORT.json` (see
  RunResult.report); chip energy and time modelled, host figures calibrated.
lanes: the lanes of the batched engine the run used; 0 when it ran one
  inference at a time.
)doc")
      .def_readonly("counts", &StatesResult::counts)
      .def_readonly("actions", &StatesResult::actions)
      .def_readonly("layer_spikes", &StatesResult::layer_spikes)
      .def_readonly("report", &StatesResult::report)
      .def_readonly("lanes", &StatesResult::lanes)
      .def("__repr__", [](const StatesResult& r) {
        return "<sddpg_loihi.StatesResult counts " +
               std::string(py::str(py::tuple(r.counts.attr("shape")))) + ", lanes " +
               std::to_string(r.lanes) + ">";
      });
  m.def("run_states", &RunStates, py::arg("program"), py::arg("states"), py::kw_only(),
        py::arg("seed") = 1, py::arg("timing") = "cycle", py::arg("energy_profile") = "davies2018",
        py::arg("reset") = "staggered", py::arg("action_noise") = 0.0,
        py::arg("full_precision_rates") = false, py::arg("batch") = 64,
        py::arg("trace_layers") = false, R"doc(
Many recorded states through the controller at once, as `loihi-emu run --states`
runs a STATES.csv: one Poisson encoder (seed) draws the inferences in order, the
emulated chip runs them, one decoder decodes them in order. Returns a
StatesResult (counts, actions, layer_spikes, report) with the values and figures
loihi-emu writes to ACTIONS.csv and REPORT.json for the same options; the same as
a new Controller(program, seed, ...) calling act() on each row in turn.

program: a Program with two outputs (the SDDPG actor).
states: numpy float32 or float64 (inferences, num_inputs) input probabilities in
  [0, 1], one inference per row (e.g. nav-eval --record-states).
seed: Poisson encoder seed (--seed); the action-noise seed derives from it.
timing: "cycle" (chip time modelled per inference) or "functional" (counters only:
  chip time not modelled, None in the report).
energy_profile: "davies2018" (default) or "sanafe", the per-event chip energies.
reset: "staggered", "epoch" or "none" (see Emulator).
action_noise: e in a = (1 - e) a + e N(0, 1) on the decoded actions (0: none).
full_precision_rates: spike with probability p itself instead of the host's 1/100 rates.
batch: with timing="functional", inferences stepped together in the lanes of the
  batched engine (1..4096, default 64 as `loihi-emu run --batch`; 1: one at a
  time); results identical. timing="cycle", reset="none" and programs with
  synaptic delays run one at a time (lanes = 0), as when an inference does not
  end at rest.
trace_layers: also return each layer's spike count per inference.

The GIL is released while it runs (one call; not interruptible midway).
Raises ValueError for a wrong shape, a value outside [0, 1] or an unknown option.
)doc");
  PyObject* act = PyDescr_NewMethod(reinterpret_cast<PyTypeObject*>(cls.ptr()), &act_method);
  if (act == nullptr) throw py::error_already_set();
  cls.attr("act") = py::reinterpret_steal<py::object>(act);
}

}  // namespace sddpg::python
