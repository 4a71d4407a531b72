// sddpg_loihi.Emulator: a Program on the emulated chip, driven as
// `loihi-emu run --spikes` drives it (the host's EpochPlan on the Engine,
// the cycle-level TimingModel observing every step, the calibrated host
// model), for any program: explicit input spikes per step in, output spike
// counts and the spikes of every step of the output window out, and the run
// report loihi-emu writes as REPORT.json (runtime::SummarizeRun,
// RunSummaryJson). With html=PATH it also writes the page `loihi-emu run
// --html` writes (runtime::RenderHtmlReport over a RunTrace of the run).
// With timing="functional" many samples run in the lanes of the batched
// engine (runtime::BatchEngine, batch= lanes), results identical.
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <pybind11/numpy.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include "arrays.h"
#include "bindings.h"
#include "errors.h"
#include "sddpg/base/file_util.h"
#include "sddpg/loihi_model/energy_profile.h"
#include "sddpg/runtime/batch_engine.h"
#include "sddpg/runtime/controller.h"
#include "sddpg/runtime/energy_report.h"
#include "sddpg/runtime/engine.h"
#include "sddpg/runtime/event_lanes.h"
#include "sddpg/runtime/html_report.h"
#include "sddpg/runtime/report.h"
#include "sddpg/runtime/run_trace.h"
#include "sddpg/runtime/timing_model.h"
#include "sddpg/x86_host/decoder.h"
#include "sddpg/x86_host/epoch.h"
#include "sddpg/x86_host/host_model.h"

namespace py = pybind11;

namespace sddpg::python {
namespace {

using runtime::ReadoutProbe;

// The chip as the host's epoch loop (x86_host::EpochPlan::Run) sees it: the
// engine, the timing model observing every step, and the output spikes of
// each step of the output window copied into the trace (Run reads them
// exactly once per output-window step, in order). With html= a RunTrace
// observes every step, as it observes the Controller's in loihi-emu run.
struct TracedChip {
  runtime::Engine& engine;
  runtime::TimingModel* timing;
  std::uint8_t* trace;             // rows x outputs for this sample
  runtime::RunObserver* observer;  // null without html=
  Status timing_status;
  // Read-out programs: the probed (core, compartment) and scale of each
  // output, and where each output-window step's v / scale (float units, as
  // loihi-emu run --out-trace writes them) goes; empty / null otherwise.
  std::span<const ReadoutProbe> probes = {};
  double* readout = nullptr;
  Status probe_status = {};
  // The sample's T: the output-window rows that fit its rows of the trace
  // (a hand-made schedule's output window may be longer).
  int rows = 0;

  Status SendInput(std::uint32_t input) { return engine.SendInput(input); }
  Status SendToAxon(std::uint32_t chip, std::uint32_t core, std::uint32_t axon) {
    return engine.SendToAxon(chip, core, axon);
  }
  void Step() {
    engine.Step();
    if (timing != nullptr && timing_status.ok()) timing_status = timing->Observe(engine);
    if (observer != nullptr) {
      observer->AfterStep(engine, timing != nullptr ? &timing->last_step() : nullptr);
    }
  }
  std::span<const std::uint8_t> last_step_output_spikes() {
    const auto spikes = engine.last_step_output_spikes();
    if (rows <= 0) return spikes;
    --rows;
    std::memcpy(trace, spikes.data(), spikes.size());
    trace += spikes.size();
    for (const ReadoutProbe& probe : probes) {
      const auto state = engine.compartment_state(probe.core, probe.compartment);
      if (!state.ok() && probe_status.ok()) probe_status = state.status();
      *readout++ = state.ok() ? state->v / probe.scale : 0.0;
    }
    return spikes;
  }
  Status ResetCompartments(std::uint32_t core, std::uint32_t first, std::uint32_t count) {
    return engine.ResetCompartments(core, first, count);
  }
};

struct RunResult {
  py::array_t<std::int32_t> counts;
  py::array_t<std::uint8_t> trace;
  py::object report;
  py::object readout = py::none();        // float64 (samples, outputs), read-out programs
  py::object readout_trace = py::none();  // float64 (samples, T, outputs)
};

class Emulator {
 public:
  Emulator(const ProgramHandle& program, const std::string& timing,
           const std::string& energy_profile, int threads, const std::string& reset,
           const std::string& board)
      : program_(program) {
    if (threads != 1) {
      ThrowValueError("threads = " + std::to_string(threads) +
                      ": this engine runs one thread per Emulator; pass threads=1");
    }
    const ir::Program& p = *program_.program;
    if (!p.schedule || !p.schedule->output_window) {
      ThrowValueError(program_.name + ": the program has no epoch schedule to run");
    }
    timing_mode_ = ValueOrThrow(runtime::ParseTimingMode(timing));
    reset_ = ValueOrThrow(x86_host::ParseResetPolicy(reset));
    profile_ = EnergyProfileOption(energy_profile);
    board_ = OptionOrThrow(loihi::FindBoardProfile(board));
    host_ = &x86_host::CalibratedKapohoBayHost(profile_->name);
    engine_.emplace(ValueOrThrow(runtime::Engine::Create(p, runtime::EngineOptions{})));
    plan_.emplace(ValueOrThrow(x86_host::EpochPlan::FromProgram(p, reset_)));
    if (timing_mode_ == runtime::TimingMode::kCycle) {
      runtime::TimingOptions options;
      options.profile = *profile_;
      options.board = *board_;
      timing_.emplace(ValueOrThrow(runtime::TimingModel::Create(p, options)));
    }
    output_steps_ = p.schedule->output_window->last() - p.schedule->output_window->first() + 1;
    counts_.resize(p.num_outputs);
    // Read-outs: every output a probed voltage, or none (the compiler makes
    // all outputs of a program read-outs or none; RunEvents refuses a mix too).
    auto probes = runtime::ReadoutProbes(p);
    if (!probes.ok()) ThrowValueError(program_.name + ": " + probes.status().message());
    probes_ = std::move(probes).value();
    counters_before_.resize(engine_->counters().size());
  }

  RunResult Run(py::handle events, const std::optional<std::filesystem::path>& html,
                int html_inferences, py::handle lengths_arg, int batch) {
    if (batch < 1 || batch > static_cast<int>(runtime::BatchEngine::kMaxLanes)) {
      ThrowValueError("batch = " + std::to_string(batch) + ": expected 1.." +
                      std::to_string(runtime::BatchEngine::kMaxLanes) + " (1: one at a time)");
    }
    const int inputs = static_cast<int>(program_.program->num_inputs);
    const int outputs = static_cast<int>(program_.program->num_outputs);
    const int program_timesteps = static_cast<int>(plan_->timesteps());
    const std::string expected = "(samples, T <= " + std::to_string(program_timesteps) +
                                 ", inputs = " + std::to_string(inputs) + ")";
    const BufferView view(events, "events");
    view.RequireKind(true, false, "integer (or bool) spikes, 0 or 1");
    view.RequireShape(3, expected);
    if (view.shape(1) < 1 || view.shape(1) > program_timesteps || view.shape(2) != inputs) {
      ThrowValueError(
          "events: expected shape " + expected + ", got " + view.ShapeString() +
          (view.shape(1) > program_timesteps
               ? " (the program was compiled for at most T = " + std::to_string(program_timesteps) +
                     "; sddpg_loihi.compile(..., timesteps=...))"
               : ""));
    }
    // T of the array (every sample's, unless `lengths` gives each its own).
    const int timesteps = static_cast<int>(view.shape(1));
    const Py_ssize_t samples = view.shape(0);
    const std::vector<int> lengths = SampleLengths(lengths_arg, samples, timesteps);
    // One epoch plan per distinct T_s, made before the first step.
    std::map<int, x86_host::EpochPlan> plans;
    for (int t : lengths) {
      if (plans.count(t) == 0) {
        plans.emplace(t, ValueOrThrow(x86_host::EpochPlan::FromProgram(
                             *program_.program, reset_, static_cast<std::uint32_t>(t))));
      }
    }
    const std::size_t per_sample = static_cast<std::size_t>(timesteps) * inputs;

    // uint8 / bool spikes in C order are read in place; anything else is
    // converted once. Either way every value is checked to be 0 or 1, the
    // values `loihi-emu run --spikes` accepts.
    std::vector<std::uint8_t> converted;
    const std::uint8_t* spikes = nullptr;
    if (view.itemsize() == 1 && view.kind() != ElementKind::kSigned && view.is_c_contiguous()) {
      spikes = reinterpret_cast<const std::uint8_t*>(view.data());
      for (std::size_t k = 0; k < per_sample * samples; ++k) {
        if (spikes[k] > 1) ThrowBadSpike(k, spikes[k], timesteps, inputs);
      }
    } else {
      converted.resize(per_sample * samples);
      std::size_t k = 0;
      for (Py_ssize_t n = 0; n < samples; ++n) {
        for (int t = 0; t < timesteps; ++t) {
          for (int i = 0; i < inputs; ++i, ++k) {
            const std::int64_t v = view.ReadInteger(view.At(n, t, i));
            if (v != 0 && v != 1) ThrowBadSpike(k, v, timesteps, inputs);
            converted[k] = static_cast<std::uint8_t>(v);
          }
        }
      }
      spikes = converted.data();
    }

    RunResult result;
    result.counts = py::array_t<std::int32_t>(
        {static_cast<Py_ssize_t>(samples), static_cast<Py_ssize_t>(outputs)});
    // Rows t > T_s of a shorter sample stay 0 (and its read-outs 0.0).
    result.trace = py::array_t<std::uint8_t>({static_cast<Py_ssize_t>(samples),
                                              static_cast<Py_ssize_t>(timesteps),
                                              static_cast<Py_ssize_t>(outputs)});
    std::fill_n(result.trace.mutable_data(), result.trace.size(), std::uint8_t{0});
    double* readout_out = nullptr;
    py::array_t<double> readout_trace;
    if (!probes_.empty()) {
      readout_trace =
          py::array_t<double>({static_cast<Py_ssize_t>(samples), static_cast<Py_ssize_t>(timesteps),
                               static_cast<Py_ssize_t>(outputs)});
      std::fill_n(readout_trace.mutable_data(), readout_trace.size(), 0.0);
      readout_out = readout_trace.mutable_data();
    }
    // The page's recorder is sized here, before any step (RunTrace never
    // allocates while observing); options out of range are a ValueError.
    std::optional<runtime::RunTrace> page_trace;
    if (html) {
      runtime::RunTraceOptions options;
      options.max_inferences = html_inferences;
      page_trace.emplace(
          ValueOrThrow(runtime::RunTrace::Create(*program_.program, *engine_, options)));
    }
    std::int32_t* counts_out = result.counts.mutable_data();
    std::uint8_t* trace_out = result.trace.mutable_data();

    // The GIL is released while a sample runs, so another thread could enter
    // run() on this Emulator meanwhile; the flag (set and read under the GIL)
    // refuses that instead of racing on the engine.
    if (running_)
      ThrowRuntimeError("Emulator.run is already running (one run per Emulator at a time)");
    running_ = true;
    struct Done {
      bool& flag;
      ~Done() { flag = false; }
    } done{running_};

    // Every run starts from the chip as loaded, as a new loihi-emu process does.
    engine_->ResetState();
    if (timing_) {
      timing_->ResetTotals();
      ThrowIfError(timing_->Rebase(*engine_));
    }
    x86_host::HostWork work;
    double chip_us = 0;
    // Batched: functional timing (the timing model follows one engine), no
    // page (RunTrace observes one engine), a reset that clears the chip
    // between samples; otherwise, or when the batched engine refuses the
    // program or a sample does not end at rest, one sample at a time.
    const bool batched = batch > 1 && samples > 1 && !html &&
                         timing_mode_ == runtime::TimingMode::kFunctional &&
                         reset_ != x86_host::ResetPolicy::kNone &&
                         RunLanes(plans, lengths, spikes, per_sample, timesteps,
                                  static_cast<std::uint32_t>(std::min<Py_ssize_t>(batch, samples)),
                                  counts_out, trace_out, readout_out, &work);
    for (Py_ssize_t n = 0; !batched && n < samples; ++n) {
      Status status;
      {
        py::gil_scoped_release release;
        const int steps = lengths[static_cast<std::size_t>(n)];
        const std::span<const std::uint8_t> sample(spikes + n * per_sample,
                                                   static_cast<std::size_t>(steps) * inputs);
        const std::size_t sample_rows = static_cast<std::size_t>(n) * timesteps * outputs;
        TracedChip chip{*engine_,
                        timing_ ? &*timing_ : nullptr,
                        trace_out + sample_rows,
                        page_trace ? &*page_trace : nullptr,
                        {},
                        probes_,
                        readout_out != nullptr ? readout_out + sample_rows : nullptr,
                        {},
                        steps};
        if (page_trace) {
          const auto now = engine_->counters();
          std::copy(now.begin(), now.end(), counters_before_.begin());
          page_trace->BeginInference(*engine_, sample);
        }
        const double before = timing_ ? timing_->totals().latency_ns.value : 0.0;
        x86_host::HostWork sample_work;
        status = plans.at(steps).Run(chip, sample, counts_, &sample_work);
        if (status.ok()) status = chip.timing_status;
        if (status.ok()) status = chip.probe_status;
        work += sample_work;
        // Summed per inference in microseconds, as RunRecorder sums
        // ActResult::chip_time_us, so the report's figures are the CLI's to
        // the last bit.
        const double sample_chip_us =
            timing_ ? (timing_->totals().latency_ns.value - before) * 1e-3 : 0.0;
        chip_us += sample_chip_us;
        if (page_trace && status.ok()) EndPageInference(*page_trace, sample_work, sample_chip_us);
        for (int j = 0; j < outputs; ++j) counts_out[n * outputs + j] = counts_[j];
      }
      if (!status.ok()) ThrowStatus(status.WithContext("events sample " + std::to_string(n)));
      // Ctrl-C (or any pending signal handler that raises) stops between samples.
      if (PyErr_CheckSignals() != 0) throw py::error_already_set();
    }

    if (!probes_.empty()) {
      // The final read-out of each sample: v at its step T_s, as OUT.csv has it.
      py::array_t<double> readout(
          {static_cast<Py_ssize_t>(samples), static_cast<Py_ssize_t>(outputs)});
      double* out = readout.mutable_data();
      for (Py_ssize_t n = 0; n < samples; ++n) {
        const double* last =
            readout_out + (static_cast<std::size_t>(n) * timesteps +
                           static_cast<std::size_t>(lengths[static_cast<std::size_t>(n)] - 1)) *
                              outputs;
        std::copy(last, last + outputs, out + n * outputs);
      }
      result.readout = std::move(readout);
      result.readout_trace = std::move(readout_trace);
    }
    runtime::RunTotals totals;
    totals.program_path = program_.name;
    totals.inferences = static_cast<int>(samples);
    totals.timesteps = plans.empty() ? program_timesteps : plans.rbegin()->first;
    totals.epoch_steps = static_cast<int>(plans.empty() ? plan_->epoch_length()
                                                        : plans.rbegin()->second.epoch_length());
    totals.timing = timing_mode_;
    totals.reset_policy = std::string(x86_host::ResetPolicyName(reset_));
    totals.chip_us_total = chip_us;
    totals.counters =
        batched ? std::span<const runtime::CoreCounters>(batch_counters_) : engine_->counters();
    totals.profile = profile_;
    totals.board = board_;
    totals.host_model = host_;
    totals.host = x86_host::HostCostPerInference(*host_, work, samples);
    totals.sddpg_actor = runtime::IsSddpgActor(*program_.program);
    const runtime::RunSummary summary = runtime::SummarizeRun(totals);
    result.report = JsonToPython(runtime::RunSummaryJson(summary));
    if (html) {
      runtime::HtmlReportInput input;
      input.title = "sddpg_loihi.Emulator.run " + program_.name;
      input.program = program_.program.get();
      input.summary = &summary;
      input.profile = profile_;
      input.board = board_;
      input.trace = &*page_trace;
      const std::string page = ValueOrThrow(runtime::RenderHtmlReport(input));
      ThrowIfError(WriteFileAtomically(html->string(), page));
    }
    return result;
  }

  const ProgramHandle& program() const { return program_; }
  std::string Repr() const {
    return "<sddpg_loihi.Emulator of " + program_.name + ", timing " +
           std::string(runtime::TimingModeName(timing_mode_)) + ", energy profile " +
           std::string(profile_->name) + ", reset " +
           std::string(x86_host::ResetPolicyName(reset_)) + ">";
  }

 private:
  // Runs every sample in the lanes of the batched engine
  // (runtime::EventLanes, each sample from where the previous left the
  // chip), filling the outputs, `work` and batch_counters_ (summed per
  // core). False when the batched engine refuses the program (synaptic
  // delays) or a sample other than the last did not end at rest (the next
  // one would start from its state): the caller then runs the samples one
  // at a time and overwrites everything.
  bool RunLanes(const std::map<int, x86_host::EpochPlan>& plans, const std::vector<int>& lengths,
                const std::uint8_t* spikes, std::size_t per_sample, int timesteps,
                std::uint32_t lanes, std::int32_t* counts_out, std::uint8_t* trace_out,
                double* readout_out, x86_host::HostWork* work) {
    if (batch_refused_) return false;
    if (!event_lanes_ || event_lanes_->lanes() != lanes) {
      event_lanes_.reset();
      auto made = runtime::EventLanes::Create(*program_.program, lanes);
      if (!made.ok()) {
        if (made.status().code() != StatusCode::kUnimplemented) ThrowStatus(made.status());
        batch_refused_ = true;
        return false;
      }
      event_lanes_.emplace(std::move(made).value());
    }
    const std::size_t inputs = program_.program->num_inputs;
    const std::size_t outputs = program_.program->num_outputs;
    const std::size_t samples = lengths.size();
    std::vector<std::span<const std::uint8_t>> sample_spikes(samples);
    std::vector<std::size_t> row_start(samples);
    for (std::size_t n = 0; n < samples; ++n) {
      sample_spikes[n] = {spikes + n * per_sample, static_cast<std::size_t>(lengths[n]) * inputs};
      row_start[n] = n * static_cast<std::size_t>(timesteps);
    }
    const std::size_t values = samples * static_cast<std::size_t>(timesteps) * outputs;
    runtime::EventLaneInput in;
    in.samples = sample_spikes;
    in.lengths = lengths;
    in.plans = &plans;
    in.probes = probes_;
    in.start = runtime::SampleStart::kAfterPrevious;
    runtime::EventLaneOutput out;
    out.counts = std::span<int>(counts_out, samples * outputs);
    out.row_start = row_start;
    out.trace = std::span<std::uint8_t>(trace_out, values);
    if (readout_out != nullptr) out.readout_trace = std::span<double>(readout_out, values);
    // Ctrl-C (or any pending signal handler that raises) stops between groups.
    bool interrupted = false;
    const auto check_signals = [&interrupted]() -> Status {
      py::gil_scoped_acquire acquire;
      if (PyErr_CheckSignals() == 0) return OkStatus();
      interrupted = true;
      return InternalError("interrupted");
    };
    Status status;
    {
      py::gil_scoped_release release;
      status = event_lanes_->Run(in, out, check_signals);
    }
    if (interrupted) throw py::error_already_set();
    if (status.code() == StatusCode::kUnimplemented) return false;
    if (!status.ok()) ThrowStatus(status);
    batch_counters_ = std::move(out.counters);
    *work += out.work;
    return true;
  }

  // Each sample's T: `lengths` (None: every sample the array's T), a 1-D
  // integer array of `samples` values in 1..timesteps.
  static std::vector<int> SampleLengths(py::handle lengths, Py_ssize_t samples, int timesteps) {
    std::vector<int> out(static_cast<std::size_t>(samples), timesteps);
    if (lengths.is_none()) return out;
    const BufferView view(lengths, "lengths");
    view.RequireKind(true, false, "integer steps per sample");
    view.RequireShape(1, "(samples = " + std::to_string(samples) + ",)");
    if (view.shape(0) != samples) {
      ThrowValueError("lengths: expected shape (" + std::to_string(samples) + ",), got " +
                      view.ShapeString());
    }
    for (Py_ssize_t n = 0; n < samples; ++n) {
      const std::int64_t t = view.ReadInteger(view.At(n));
      if (t < 1 || t > timesteps) {
        ThrowValueError("lengths[" + std::to_string(n) + "] = " + std::to_string(t) +
                        ": each sample's T is 1.." + std::to_string(timesteps) +
                        " (events.shape[1])");
      }
      out[static_cast<std::size_t>(n)] = static_cast<int>(t);
    }
    return out;
  }

  [[noreturn]] static void ThrowBadSpike(std::size_t k, std::int64_t value, int timesteps,
                                         int inputs) {
    const std::size_t per_sample = static_cast<std::size_t>(timesteps) * inputs;
    const std::size_t n = k / per_sample, t = (k % per_sample) / inputs, i = k % inputs;
    ThrowValueError("events[" + std::to_string(n) + ", " + std::to_string(t) + ", " +
                    std::to_string(i) + "] = " + std::to_string(value) +
                    ": explicit spikes are 0 or 1 per input and step");
  }

  // What the Controller hands its observer at the end of an inference: the
  // first two output counts (RunTrace's result columns), for a two-output
  // program (the SDDPG actor) the wheel speeds decoded as loihi-emu run
  // decodes them (default decoder, no action noise), the chip energy of
  // this inference's counters, its modelled chip time and host cost.
  void EndPageInference(runtime::RunTrace& page_trace, const x86_host::HostWork& sample_work,
                        double sample_chip_us) {
    runtime::ActResult act;
    for (int j = 0; j < 2 && j < static_cast<int>(counts_.size()); ++j) act.counts[j] = counts_[j];
    if (counts_.size() == 2) {
      act.command = wheel_decoder_.Decode(counts_, static_cast<int>(plan_->timesteps()));
    }
    const runtime::CounterInterval interval =
        runtime::ComputeIntervalEnergy(counters_before_, engine_->counters(), *profile_, *board_);
    act.synaptic_ops = interval.synaptic_ops;
    act.spikes = interval.spikes;
    act.chip_energy_uj = runtime::ToMicrojoules(interval.energy);
    act.chip_time_us = sample_chip_us;
    const x86_host::HostCost host = x86_host::HostCostPerInference(*host_, sample_work, 1);
    act.host_energy_uj = host.energy_uj;
    act.host_time_us = host.time_us;
    page_trace.EndInference(*engine_, act);
  }

  ProgramHandle program_;
  runtime::TimingMode timing_mode_ = runtime::TimingMode::kCycle;
  x86_host::ResetPolicy reset_ = x86_host::ResetPolicy::kStaggered;
  const loihi::EnergyProfile* profile_ = nullptr;
  const loihi::BoardProfile* board_ = nullptr;
  const x86_host::HostModel* host_ = nullptr;
  std::optional<runtime::Engine> engine_;
  std::optional<x86_host::EpochPlan> plan_;
  std::optional<runtime::TimingModel> timing_;
  std::uint32_t output_steps_ = 0;
  std::vector<ReadoutProbe> probes_;  // one per output for read-out programs, else empty
  std::vector<int> counts_;
  std::vector<runtime::CoreCounters> counters_before_;  // per core, for html=
  std::optional<runtime::EventLanes> event_lanes_;      // made by the first batched run
  bool batch_refused_ = false;                          // the program does not batch
  std::vector<runtime::CoreCounters> batch_counters_;   // the last batched run's, per core
  x86_host::RateDecoder wheel_decoder_{x86_host::DecoderConfig{}, 0};  // for html=
  bool running_ = false;
};

}  // namespace

void RegisterEmulator(py::module_& m) {
  py::class_<RunResult>(m, "RunResult", R"doc(
What Emulator.run returns.

counts: numpy int32 (samples, outputs), output spike counts over each sample's
  output window (for the SDDPG actor: left, right).
trace: numpy uint8 (samples, T, outputs), 1 where output j spiked at the k-th
  step of the output window (T = events.shape[1]; rows k >= lengths[n] of a
  shorter sample n are 0).
readout: for a program whose outputs are read-outs (NIR LI / CubaLI,
  OutputPort.readout_scale): numpy float64 (samples, outputs), each sample's
  final read-out voltage (at its last step) in float units, the values
  `loihi-emu run --events --out` writes; None for spiking outputs.
readout_trace: float64 (samples, T, outputs), the read-out voltage of every
  step in float units (`--out-trace`); rows past a sample's length 0.0; or None.
report: dict with the figures of `loihi-emu run --report REPORT.json`: inferences,
  timesteps_per_inference, energy_profile, energy_uj_per_inference {total,
  synaptic_ops, compartment_updates, spike_routing, barrier, x86_host, chip,
  static, basis}, time_us_per_inference {chip, host, total, basis},
  inferences_per_second, counters_per_inference, paper_measured (T = 5, 10, 25,
  50) and per_core (per core: its chip energy per inference and its counters).
  Chip energy and time are modelled (the profile named in "basis"); host figures
  are calibrated to the SDDPG paper's measured Table II.
)doc")
      .def_readonly("counts", &RunResult::counts)
      .def_readonly("trace", &RunResult::trace)
      .def_readonly("report", &RunResult::report)
      .def_readonly("readout", &RunResult::readout)
      .def_readonly("readout_trace", &RunResult::readout_trace)
      .def("__repr__", [](const RunResult& r) {
        return "<sddpg_loihi.RunResult counts " +
               std::string(py::str(py::tuple(r.counts.attr("shape")))) + ">";
      });

  py::class_<Emulator>(m, "Emulator", R"doc(
Emulator(program, timing="cycle", energy_profile="davies2018", threads=1, reset="staggered",
         board="kapoho_bay")

Runs a Program on the emulated Loihi chip bit-exactly, as `loihi-emu run --spikes`
does, with event counters, the cycle-level timing model and the energy model.

program: the Program to run (sddpg_loihi.compile or Program.load).
timing: "cycle" (chip time from the cycle-level timing model) or "functional"
  (counters and energy only; identical spikes, no chip time modelled).
energy_profile: "davies2018" (Davies et al. 2018; the default, as for loihi-emu) or
  "sanafe" (SANA-FE's Loihi figures), the per-event energies the chip energy is modelled with.
threads: emulator threads; 1 (this engine runs one thread per Emulator).
reset: host reset policy: "staggered" (the compiled per-layer resets, each
  inference starts from zero like the float model), "epoch" (clear all at the end
  of each epoch) or "none" (as the reference deployment ran).
board: the board profile for inter-chip links and static power ("kapoho_bay").

Raises ValueError for an unknown option or a program without a schedule.
)doc")
      .def(py::init<const ProgramHandle&, const std::string&, const std::string&, int,
                    const std::string&, const std::string&>(),
           py::arg("program"), py::arg("timing") = "cycle",
           py::arg("energy_profile") = "davies2018", py::arg("threads") = 1,
           py::arg("reset") = "staggered", py::arg("board") = "kapoho_bay")
      .def("run", &Emulator::Run, py::arg("events"), py::arg("html") = py::none(),
           py::arg("html_inferences") = 100, py::arg("lengths") = py::none(), py::arg("batch") = 64,
           R"doc(
Runs one inference per sample and returns a RunResult (counts, trace, report).

events: integer (or bool) numpy array (samples, T, inputs) of explicit input
  spikes, 0 or 1, T at most the program's timesteps: events[n, t, i] = 1 sends a spike
  to input i at the t-th step of sample n's input window (`loihi-emu run --spikes`,
  whose SPIKES.csv row (inference n, t + 1) holds the same values). For the SDDPG
  actor: (inferences, T, 24). uint8 or bool arrays in C order are read in place;
  other integer dtypes or layouts are converted once.

html: optional path (str or os.PathLike). When given, also writes the page
  `loihi-emu run --html` writes: one self-contained HTML file (no external URL)
  with the chip mesh coloured by a chosen measure, the energy per category and per
  layer with each figure's basis, the spike raster of a chosen recorded sample,
  and with timing="cycle" the per-step critical path. Written atomically after
  the run; the report dict is unchanged.
  For a two-output program (the SDDPG actor) the page's wheel speeds are decoded
  as loihi-emu run decodes them (no action noise).
html_inferences: samples recorded step by step for the page (0..100000, default
  100); the totals cover every sample.
lengths: optional 1-D integer array (samples,): sample n runs lengths[n] steps
  (1..T; events[n, lengths[n]:] is ignored), the ragged streams of an EVENTS.csv
  whose samples differ in T. Each sample runs its own steps plus the pipeline
  drain; between samples the `reset` policy clears the chip as for every run.
batch: with timing="functional", samples run together in this many lanes of the
  batched engine (1..4096, default 64 as `loihi-emu run --batch`; 1: one at a
  time): counts, trace, read-outs and report identical, faster on many samples
  (about 1.4x on 28 000 SAN states, docs/PERFORMANCE.md; the lanes are
  runtime::EventLanes, as for `loihi-emu run --events --batch`).
  timing="cycle" (the timing model follows one engine), html= (the page
  records one engine step by step), reset="none" (each sample starts from the
  state the previous one left), programs with synaptic delays and programs
  with shared convolutions (population axons: slower in lanes) run one sample
  at a time; so does the whole call when a sample does not end at rest.

Each call starts from the chip as loaded (compartments, counters, timing), so
two calls on the same events give the same result. The GIL is released while a
sample runs; Ctrl-C interrupts between samples (KeyboardInterrupt).
Raises TypeError for a non-integer dtype, ValueError for a wrong shape or a value
other than 0 or 1.
)doc")
      .def_property_readonly(
          "program", [](const Emulator& e) { return e.program(); }, "The Program it runs.")
      .def("__repr__", &Emulator::Repr);
}

}  // namespace sddpg::python
