#include "sddpg/fidelity/verify.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <memory>
#include <optional>
#include <span>
#include <thread>
#include <unordered_map>

#include <nlohmann/json.hpp>

#include "sddpg/base/text_format.h"
#include "sddpg/fidelity/dequantize.h"
#include "sddpg/fidelity/float_reference.h"
#include "sddpg/fidelity/program_layers.h"
#include "sddpg/runtime/batch_engine.h"
#include "sddpg/runtime/distributed_words.h"
#include "sddpg/runtime/engine.h"

namespace sddpg::fidelity {
namespace {

// The engine as the epoch plan's chip, counting every layer neuron's spikes
// (the engine itself only counts whole layers).
class CountingChip {
 public:
  CountingChip(runtime::Engine& engine, const std::vector<std::int32_t>& layer_of,
               const std::vector<std::int32_t>& neuron_of,
               std::vector<std::vector<int>>& neuron_counts)
      : engine_(engine), layer_of_(layer_of), neuron_of_(neuron_of), counts_(neuron_counts) {}

  Status SendInput(std::uint32_t input) { return engine_.SendInput(input); }
  Status SendToAxon(std::uint32_t chip, std::uint32_t core, std::uint32_t axon) {
    return engine_.SendToAxon(chip, core, axon);
  }
  void Step() {
    engine_.Step();
    for (const std::uint32_t g : engine_.last_step_spikes()) {
      if (layer_of_[g] >= 0) ++counts_[layer_of_[g]][neuron_of_[g]];
    }
  }
  std::span<const std::uint8_t> last_step_output_spikes() const {
    return engine_.last_step_output_spikes();
  }
  Status ResetCompartments(std::uint32_t core, std::uint32_t first, std::uint32_t count) {
    return engine_.ResetCompartments(core, first, count);
  }

 private:
  runtime::Engine& engine_;
  const std::vector<std::int32_t>& layer_of_;
  const std::vector<std::int32_t>& neuron_of_;
  std::vector<std::vector<int>>& counts_;
};

// The batched engine as the epoch plan's chip (EpochPlan::RunLanes),
// counting every compartment's spikes in every lane into `counts`
// (compartments x lanes, BatchEngine::AddLastStepSpikes).
class BatchCountingChip {
 public:
  BatchCountingChip(runtime::BatchEngine& engine, std::vector<std::uint32_t>& counts)
      : engine_(engine), counts_(counts) {}

  Status SendInput(std::uint32_t lane, std::uint32_t input) {
    return engine_.SendInput(lane, input);
  }
  Status SendToAxon(std::uint32_t lane, std::uint32_t chip, std::uint32_t core,
                    std::uint32_t axon) {
    return engine_.SendToAxon(lane, chip, core, axon);
  }
  void Step() {
    engine_.Step();
    engine_.AddLastStepSpikes(counts_);
  }
  std::span<const std::uint8_t> last_step_output_spikes(std::uint32_t lane) const {
    return engine_.last_step_output_spikes(lane);
  }
  Status ResetCompartmentsAllLanes(std::uint32_t core, std::uint32_t first, std::uint32_t count) {
    return engine_.ResetCompartmentsAllLanes(core, first, count);
  }

 private:
  runtime::BatchEngine& engine_;
  std::vector<std::uint32_t>& counts_;
};

Status CheckCompatible(const ir::Program& program, const ir::SanModel& checkpoint,
                       const ir::StatesTrace& states) {
  RETURN_IF_ERROR(checkpoint.Validate());
  if (static_cast<int>(program.num_inputs) != checkpoint.num_inputs) {
    return InvalidArgumentError("program has " + std::to_string(program.num_inputs) +
                                " inputs, the checkpoint " + std::to_string(checkpoint.num_inputs));
  }
  if (program.layers.size() != checkpoint.layers.size()) {
    return InvalidArgumentError(
        "program has " + std::to_string(program.layers.size()) + " layers, the checkpoint " +
        std::to_string(checkpoint.layers.size()) + " (" + checkpoint.ShapeString() + ")");
  }
  for (std::size_t k = 0; k < program.layers.size(); ++k) {
    const lnet::LayerQuantizationT& p = *program.layers[k];
    const ir::DenseLayer& d = checkpoint.layers[k].dense;
    if (static_cast<int>(p.inputs) != d.inputs || static_cast<int>(p.outputs) != d.outputs) {
      return InvalidArgumentError("layer " + std::to_string(k) + " is " + std::to_string(p.inputs) +
                                  " -> " + std::to_string(p.outputs) + " in the program but " +
                                  std::to_string(d.inputs) + " -> " + std::to_string(d.outputs) +
                                  " in the checkpoint");
    }
  }
  if (states.num_inputs != checkpoint.num_inputs) {
    return InvalidArgumentError("states have " + std::to_string(states.num_inputs) +
                                " columns, the network " + std::to_string(checkpoint.num_inputs) +
                                " inputs");
  }
  if (states.num_rows() == 0) return InvalidArgumentError("states hold no rows");
  return OkStatus();
}

// Running sums of one comparison.
struct Accumulator {
  std::vector<long long> identical, abs_diff, spikes_a, spikes_b;
  std::vector<int> max_diff;
  long long identical_outputs = 0;
  double action_error_sum = 0, action_error_max = 0;

  explicit Accumulator(std::size_t layers)
      : identical(layers), abs_diff(layers), spikes_a(layers), spikes_b(layers), max_diff(layers) {}

  // Returns the inference's mean action error.
  double Add(const std::vector<std::vector<int>>& a, const std::vector<std::vector<int>>& b,
             int timesteps) {
    for (std::size_t k = 0; k < a.size(); ++k) {
      for (std::size_t n = 0; n < a[k].size(); ++n) {
        const int d = std::abs(a[k][n] - b[k][n]);
        identical[k] += d == 0;
        abs_diff[k] += d;
        max_diff[k] = std::max(max_diff[k], d);
        spikes_a[k] += a[k][n];
        spikes_b[k] += b[k][n];
      }
    }
    const std::vector<int>& oa = a.back();
    const std::vector<int>& ob = b.back();
    identical_outputs += oa == ob;
    double error = 0;
    for (std::size_t j = 0; j < oa.size(); ++j) {
      error += std::abs(oa[j] - ob[j]) / static_cast<double>(timesteps);
    }
    error /= static_cast<double>(oa.size());
    action_error_sum += error;
    action_error_max = std::max(action_error_max, error);
    return error;
  }

  Comparison Finish(std::string label, const ir::SanModel& model, int inferences) const {
    Comparison c;
    c.label = std::move(label);
    for (std::size_t k = 0; k < identical.size(); ++k) {
      LayerAgreement l;
      l.name = model.layers[k].dense.name;
      l.neurons = model.layers[k].dense.outputs;
      const double pairs = static_cast<double>(inferences) * l.neurons;
      l.identical_fraction = static_cast<double>(identical[k]) / pairs;
      l.mean_abs_diff = static_cast<double>(abs_diff[k]) / pairs;
      l.max_abs_diff = max_diff[k];
      l.mean_spikes_a = static_cast<double>(spikes_a[k]) / inferences;
      l.mean_spikes_b = static_cast<double>(spikes_b[k]) / inferences;
      c.layers.push_back(l);
    }
    c.outputs.identical_fraction = static_cast<double>(identical_outputs) / inferences;
    c.outputs.mean_action_error = action_error_sum / inferences;
    c.outputs.max_action_error = action_error_max;
    return c;
  }
};

std::string Percent(double fraction) { return FormatFixed(100.0 * fraction, 2) + " %"; }

// One inference's spike counts per layer and neuron, in the three networks.
struct InferenceCounts {
  std::vector<std::vector<int>> emulator, dequantized, floating;
};

// What one thread needs to run inferences: an engine (with the chip that
// counts per neuron), with lanes > 1 a batched engine of that many lanes
// too, and the two float executors.
class InferenceRunner {
 public:
  // `batch`: a BatchEngine of `lanes` lanes already created for the program
  // (Prepare makes the first one to learn whether the program batches at
  // all), or null for one inference at a time.
  static StatusOr<std::unique_ptr<InferenceRunner>> Create(
      const ir::Program& program, const ir::SanModel& checkpoint, const ir::SanModel& dequantized,
      std::optional<runtime::BatchEngine> batch) {
    ASSIGN_OR_RETURN(runtime::Engine engine, runtime::Engine::Create(program));
    ASSIGN_OR_RETURN(FloatReferenceExecutor float_run, FloatReferenceExecutor::Create(checkpoint));
    ASSIGN_OR_RETURN(FloatReferenceExecutor dequantized_run,
                     FloatReferenceExecutor::Create(dequantized));
    return std::unique_ptr<InferenceRunner>(
        new InferenceRunner(program, checkpoint, std::move(engine), std::move(batch),
                            std::move(float_run), std::move(dequantized_run)));
  }

  // Inferences run together (1 without a batched engine).
  std::uint32_t lanes() const { return batch_ ? batch_->lanes() : 1; }

  Status Run(const x86_host::EpochPlan& plan, std::span<const std::uint8_t> spikes, int timesteps,
             InferenceCounts* out) {
    for (auto& layer : emulator_counts_) std::fill(layer.begin(), layer.end(), 0);
    RETURN_IF_ERROR(plan.Run(chip_, spikes, output_counts_, &work_));
    out->emulator = emulator_counts_;
    return RunFloats(spikes, timesteps, out);
  }

  // Inferences first..first+n-1 (n <= lanes(); `spikes` holds their n
  // windows) in the lanes of the batched engine, each lane from the engine's
  // rest state: what Run gives one after the other on one engine as long as
  // every inference ends at rest, which is checked (Unimplemented when one
  // that is not the run's last does not).
  Status RunLanes(const x86_host::EpochPlan& plan, std::span<const std::uint8_t> spikes,
                  std::uint32_t n, int timesteps, int first, int last_of_run,
                  InferenceCounts* out) {
    batch_->ResetState();
    std::fill(lane_neuron_counts_.begin(), lane_neuron_counts_.end(), 0);
    RETURN_IF_ERROR(plan.RunLanes(
        *batch_chip_, n, spikes,
        std::span<int>(lane_output_counts_.data(), std::size_t{n} * output_counts_.size()),
        std::span<x86_host::HostWork>(lane_work_.data(), n)));
    const std::size_t L = batch_->lanes();
    const std::size_t per_inference = spikes.size() / n;
    for (std::uint32_t b = 0; b < n; ++b) {
      if (first + static_cast<int>(b) < last_of_run && !batch_->LaneAtRest(b)) {
        return UnimplementedError(Cat("verify lanes: inference ", first + b,
                                      " did not end at rest, so the next one depends on it"));
      }
      InferenceCounts& r = out[b];
      r.emulator = emulator_counts_;  // zeros, shaped
      for (std::size_t g = 0; g < layer_of_.size(); ++g) {
        if (layer_of_[g] >= 0) {
          r.emulator[static_cast<std::size_t>(layer_of_[g])]
                    [static_cast<std::size_t>(neuron_of_[g])] +=
              static_cast<int>(lane_neuron_counts_[g * L + b]);
        }
      }
      RETURN_IF_ERROR(RunFloats(spikes.subspan(b * per_inference, per_inference), timesteps, &r));
    }
    return OkStatus();
  }

 private:
  InferenceRunner(const ir::Program& program, const ir::SanModel& checkpoint,
                  runtime::Engine engine, std::optional<runtime::BatchEngine> batch,
                  FloatReferenceExecutor float_run, FloatReferenceExecutor dequantized_run)
      : engine_(std::move(engine)),
        batch_(std::move(batch)),
        float_run_(std::move(float_run)),
        dequantized_run_(std::move(dequantized_run)),
        output_counts_(checkpoint.num_outputs()) {
    // Global compartment -> (layer, neuron) for the Neuron slices.
    layer_of_.assign(engine_.num_compartments(), -1);
    neuron_of_.assign(engine_.num_compartments(), -1);
    std::unordered_map<std::uint32_t, const lnet::CoreT*> cores;
    for (const auto& core : program.cores) cores[core->id] = core.get();
    for (std::uint32_t g = 0; g < engine_.num_compartments(); ++g) {
      const runtime::CompartmentAddress at = engine_.Address(g);
      for (const auto& slice : cores.at(at.core_id)->slices) {
        if (slice->role == lnet::SliceRole::Neuron && at.compartment >= slice->first_compartment &&
            at.compartment < slice->first_compartment + slice->count) {
          layer_of_[g] = static_cast<std::int32_t>(slice->layer);
          neuron_of_[g] = static_cast<std::int32_t>(slice->first_neuron + at.compartment -
                                                    slice->first_compartment);
        }
      }
    }
    emulator_counts_.resize(checkpoint.layers.size());
    for (std::size_t k = 0; k < checkpoint.layers.size(); ++k) {
      emulator_counts_[k].assign(checkpoint.layers[k].dense.outputs, 0);
    }
    if (batch_) {
      // The batched engine numbers compartments as the engine does (the
      // same prepared plan), so layer_of_ / neuron_of_ serve both.
      const std::size_t L = batch_->lanes();
      lane_neuron_counts_.assign(std::size_t{batch_->num_compartments()} * L, 0);
      lane_output_counts_.assign(output_counts_.size() * L, 0);
      lane_work_.resize(L);
      batch_chip_.emplace(*batch_, lane_neuron_counts_);
    }
  }

  Status RunFloats(std::span<const std::uint8_t> spikes, int timesteps, InferenceCounts* out) {
    RETURN_IF_ERROR(float_run_.Run(spikes, timesteps, &float_out_));
    RETURN_IF_ERROR(dequantized_run_.Run(spikes, timesteps, &dequantized_out_));
    out->floating = float_out_.neuron_spike_counts;
    out->dequantized = dequantized_out_.neuron_spike_counts;
    return OkStatus();
  }

  runtime::Engine engine_;
  std::optional<runtime::BatchEngine> batch_;
  FloatReferenceExecutor float_run_, dequantized_run_;
  std::vector<std::int32_t> layer_of_, neuron_of_;
  std::vector<std::vector<int>> emulator_counts_;
  CountingChip chip_{engine_, layer_of_, neuron_of_, emulator_counts_};
  std::vector<int> output_counts_;
  x86_host::HostWork work_;
  // The batched path's: per (compartment, lane) spikes of the group, its
  // output counts and host work per lane.
  std::vector<std::uint32_t> lane_neuron_counts_;
  std::vector<int> lane_output_counts_;
  std::vector<x86_host::HostWork> lane_work_;
  std::optional<BatchCountingChip> batch_chip_;
  FloatInference float_out_, dequantized_out_;
};

// Runs inferences [first, end) of `spikes` (a chunk: index 0 is inference
// `chunk_first` of the run, whose last is `last_of_run`) on the runners'
// threads (the caller's is the first), in groups of the runners' lanes;
// results[i] receives inference i. The first error in inference order is
// returned.
Status RunInferences(const std::vector<std::unique_ptr<InferenceRunner>>& runners,
                     const x86_host::EpochPlan& plan, std::span<const std::uint8_t> spikes,
                     std::size_t per_inference, int timesteps, int first, int end, int chunk_first,
                     int last_of_run, std::vector<InferenceCounts>& results) {
  const int lanes = static_cast<int>(runners[0]->lanes());
  const int groups = std::max(0, (end - first + lanes - 1) / lanes);
  std::vector<Status> status(static_cast<std::size_t>(groups));
  std::atomic<int> next{0};
  auto work = [&](InferenceRunner& runner) {
    for (int g = next.fetch_add(1); g < groups; g = next.fetch_add(1)) {
      const int i = first + g * lanes;
      const int n = std::min(lanes, end - i);
      const std::span<const std::uint8_t> group = spikes.subspan(
          static_cast<std::size_t>(i) * per_inference, static_cast<std::size_t>(n) * per_inference);
      InferenceCounts* out = &results[static_cast<std::size_t>(i)];
      status[static_cast<std::size_t>(g)] =
          lanes > 1 ? runner.RunLanes(plan, group, static_cast<std::uint32_t>(n), timesteps,
                                      chunk_first + i, last_of_run, out)
                    : runner.Run(plan, group, timesteps, out);
    }
  };
  std::vector<std::thread> threads;
  for (std::size_t t = 1; t < runners.size(); ++t)
    threads.emplace_back(work, std::ref(*runners[t]));
  work(*runners[0]);
  for (std::thread& t : threads) t.join();
  for (const Status& s : status) RETURN_IF_ERROR(s);
  return OkStatus();
}

// Inferences [first, end) of a chunk's results as words: their status,
// then, when it is OK, every count of the three networks.
void PackCounts(const Status& status, const std::vector<InferenceCounts>& results, int first,
                int end, runtime::WordWriter& out) {
  runtime::WriteStatus(out, status);
  if (!status.ok()) return;
  for (int i = first; i < end; ++i) {
    const InferenceCounts& r = results[static_cast<std::size_t>(i)];
    for (const auto* net : {&r.emulator, &r.dequantized, &r.floating}) {
      for (const std::vector<int>& layer : *net) {
        for (const int c : layer) out.I32(c);
      }
    }
  }
}

// The inverse of PackCounts into results[first, end), shaped as `shape`.
Status UnpackCounts(std::span<const std::uint32_t> words, const InferenceCounts& shape, int first,
                    int end, std::vector<InferenceCounts>& results) {
  runtime::WordReader in(words);
  RETURN_IF_ERROR(runtime::ReadStatus(in));
  for (int i = first; i < end; ++i) {
    InferenceCounts& r = results[static_cast<std::size_t>(i)];
    r = shape;
    for (auto* net : {&r.emulator, &r.dequantized, &r.floating}) {
      for (std::vector<int>& layer : *net) {
        for (int& c : layer) c = in.I32();
      }
    }
  }
  RETURN_IF_ERROR(in.status());
  if (!in.at_end()) return InternalError("a rank sent more verify counts than its inferences");
  return OkStatus();
}

// Everything Verify needs before the inferences run; an error here is
// agreed on by the ranks before any of them starts the chunks.
struct Prepared {
  ir::SanModel dequantized;
  std::optional<x86_host::EpochPlan> plan;
  std::vector<std::unique_ptr<InferenceRunner>> runners;
};

// `batch`: the lanes asked for; the runners get fewer when there are fewer
// inferences, and 1 (one inference at a time) with reset none or when the
// batched engine refuses the program.
Status Prepare(const ir::Program& program, const ir::SanModel& checkpoint,
               const ir::StatesTrace& states, const VerifyOptions& options, int batch,
               Prepared* p) {
  RETURN_IF_ERROR(CheckCompatible(program, checkpoint, states));
  if (options.max_inferences < 0 || options.worst < 0) {
    return InvalidArgumentError("max_inferences and worst must be >= 0");
  }
  ASSIGN_OR_RETURN(std::vector<ir::QuantizedLayer> integers, ExtractQuantizedLayers(program));
  for (std::size_t k = 0; k < integers.size(); ++k) {
    // A recurrent checkpoint layer whose every recurrent weight quantized to
    // 0 leaves no synapse to read back.
    const std::size_t outputs = integers[k].bias.size();
    if (checkpoint.layers[k].recurrent.has_value() && integers[k].recurrent_weights.empty()) {
      integers[k].recurrent_weights.assign(outputs * outputs, 0);
    }
  }
  ASSIGN_OR_RETURN(p->dequantized, DequantizeModel(checkpoint, integers, DequantizeUnits::kBinary));
  if (options.threads < 1 || options.threads > 256) {
    return InvalidArgumentError("verify threads must be 1..256, got " +
                                std::to_string(options.threads));
  }
  const bool several = options.threads > 1 || (options.context && options.context->size() > 1);
  if (several && options.reset == x86_host::ResetPolicy::kNone) {
    return InvalidArgumentError(
        "verify on several threads or MPI ranks needs a reset policy that clears the state "
        "between inferences (staggered or epoch); with reset none each inference starts where "
        "the previous one ended");
  }
  if (options.batch < 1 || options.batch > static_cast<int>(runtime::BatchEngine::kMaxLanes)) {
    return InvalidArgumentError(
        Cat("verify batch must be 1..", runtime::BatchEngine::kMaxLanes, ", got ", options.batch));
  }
  ASSIGN_OR_RETURN(p->plan, x86_host::EpochPlan::FromProgram(program, options.reset));
  const int inferences = options.max_inferences > 0
                             ? std::min(options.max_inferences, states.num_rows())
                             : states.num_rows();
  // Lanes only pay with inferences to fill them; reset none carries each
  // inference's state into the next, so those run one after the other.
  const auto lanes = static_cast<std::uint32_t>(std::min(batch, inferences));
  const bool batched = lanes > 1 && options.reset != x86_host::ResetPolicy::kNone;
  // One runner per thread: its own engine(s), chip and float executors.
  for (int t = 0; t < options.threads; ++t) {
    std::optional<runtime::BatchEngine> engine;
    if (batched) {
      auto made = runtime::BatchEngine::Create(program, lanes);
      // Unimplemented: a program the batched engine does not step (synaptic
      // delays); the inferences then run one at a time.
      if (!made.ok() && made.status().code() != StatusCode::kUnimplemented) return made.status();
      if (made.ok()) engine.emplace(std::move(made).value());
    }
    ASSIGN_OR_RETURN(
        std::unique_ptr<InferenceRunner> runner,
        InferenceRunner::Create(program, checkpoint, p->dequantized, std::move(engine)));
    p->runners.push_back(std::move(runner));
  }
  return OkStatus();
}

// Verify with the emulator's inferences in groups of `batch` lanes (1: one
// at a time). *not_at_rest: set when the lanes refused the run (an inference
// that did not end at rest; on every rank alike), the report then being empty.
StatusOr<VerifyReport> VerifyInBatches(const ir::Program& program, const ir::SanModel& checkpoint,
                                       const ir::StatesTrace& states, const VerifyOptions& options,
                                       int batch, bool* not_at_rest) {
  runtime::DistributedContext* const context = options.context.get();
  const int ranks = context != nullptr ? context->size() : 1;
  const int rank = context != nullptr ? context->rank() : 0;
  Prepared prepared;
  Status ready = Prepare(program, checkpoint, states, options, batch, &prepared);
  if (ranks > 1) ready = runtime::AgreeOnStatus(*context, ready);
  RETURN_IF_ERROR(ready);
  const x86_host::EpochPlan& plan = *prepared.plan;
  const std::vector<std::unique_ptr<InferenceRunner>>& runners = prepared.runners;
  const int timesteps = static_cast<int>(plan.timesteps());
  const int inputs = checkpoint.num_inputs;
  const int inferences = options.max_inferences > 0
                             ? std::min(options.max_inferences, states.num_rows())
                             : states.num_rows();
  const std::size_t layers = checkpoint.layers.size();
  InferenceCounts shape;  // the per-neuron counts of one inference, zeros
  for (const auto& layer : checkpoint.layers) shape.emulator.emplace_back(layer.dense.outputs, 0);
  shape.dequantized = shape.floating = shape.emulator;

  x86_host::PoissonEncoder encoder(options.seed, options.rates);
  const std::size_t per_inference = static_cast<std::size_t>(timesteps) * inputs;
  // Inferences go in chunks: the spikes of a chunk are drawn in order (one
  // encoder stream, as serially; every rank draws them all), its inferences
  // run on the ranks (a block each) and their threads, and rank 0 sums their
  // counts in order.
  const int lanes = static_cast<int>(runners[0]->lanes());
  const int chunk = std::max(256, lanes * options.threads) * ranks;
  std::vector<std::uint8_t> spikes(per_inference * static_cast<std::size_t>(chunk));
  std::vector<InferenceCounts> results(static_cast<std::size_t>(chunk));
  Accumulator emu_float(layers), emu_deq(layers), deq_float(layers);

  VerifyReport report;
  report.inferences = inferences;
  report.timesteps = timesteps;
  report.seed = options.seed;
  report.rates =
      options.rates == x86_host::RateQuantization::kHundredths ? "hundredths" : "full-precision";
  report.reset = std::string(x86_host::ResetPolicyName(options.reset));
  report.criteria = options;
  std::vector<WorstInference> worst;
  auto block = [&](int r, int count) { return static_cast<int>(std::int64_t{count} * r / ranks); };
  for (int first = 0; first < inferences; first += chunk) {
    const int count = std::min(chunk, inferences - first);
    for (int i = 0; i < count; ++i) {
      encoder.EncodeWindow(states.Row(first + i), timesteps,
                           std::span(spikes).subspan(i * per_inference, per_inference));
    }
    Status ran = RunInferences(runners, plan, spikes, per_inference, timesteps, block(rank, count),
                               block(rank + 1, count), first, inferences - 1, results);
    if (ranks > 1) {
      runtime::WordWriter mine;
      PackCounts(ran, results, block(rank, count), block(rank + 1, count), mine);
      const std::vector<std::vector<std::uint32_t>> all =
          runtime::GatherWords(*context, mine.words());
      for (int r = 1; rank == 0 && r < ranks && ran.ok(); ++r) {  // `all`: rank 0's only
        ran = UnpackCounts(all[static_cast<std::size_t>(r)], shape, block(r, count),
                           block(r + 1, count), results)
                  .WithContext(Cat("MPI rank ", r));
      }
      ran = runtime::AgreeOnStatus(*context, ran);
    }
    // Unimplemented from the lanes (as from runtime::BatchController): not
    // batched; the one-at-a-time run then gives the results, or the same
    // error if it was not the lanes'.
    if (!ran.ok() && lanes > 1 && ran.code() == StatusCode::kUnimplemented) {
      *not_at_rest = true;
      return VerifyReport{};
    }
    RETURN_IF_ERROR(ran);
    if (rank != 0) continue;  // the counts are summed on rank 0 alone
    for (int i = 0; i < count; ++i) {
      const int n = first + i;
      const InferenceCounts& r = results[static_cast<std::size_t>(i)];
      const double error = emu_float.Add(r.emulator, r.floating, timesteps);
      emu_deq.Add(r.emulator, r.dequantized, timesteps);
      deq_float.Add(r.dequantized, r.floating, timesteps);
      if (options.worst > 0 && error > 0 &&
          (static_cast<int>(worst.size()) < options.worst || error > worst.back().action_error)) {
        WorstInference w;
        w.inference = n;
        w.action_error = error;
        w.emulator_counts = r.emulator.back();
        w.dequantized_counts = r.dequantized.back();
        w.float_counts = r.floating.back();
        // Stable: among equal errors the earliest inference stays first.
        const auto at = std::upper_bound(
            worst.begin(), worst.end(), error,
            [](double e, const WorstInference& other) { return e > other.action_error; });
        worst.insert(at, std::move(w));
        if (static_cast<int>(worst.size()) > options.worst) worst.pop_back();
      }
    }
  }
  if (rank != 0) return report;  // the other ranks' report stays empty
  report.emulator_vs_float = emu_float.Finish("emulator vs float", checkpoint, inferences);
  report.emulator_vs_dequantized =
      emu_deq.Finish("emulator vs dequantized", checkpoint, inferences);
  report.dequantized_vs_float = deq_float.Finish("dequantized vs float", checkpoint, inferences);
  report.worst = std::move(worst);

  const OutputAgreement& judged = report.emulator_vs_float.outputs;
  if (judged.mean_action_error > options.max_mean_action_error) {
    report.failures.push_back("mean action error " + FormatFixed(judged.mean_action_error, 4) +
                              " exceeds --max-action-error " +
                              FormatFixed(options.max_mean_action_error, 4));
  }
  if (judged.identical_fraction < options.min_identical_outputs) {
    report.failures.push_back("identical output counts " + Percent(judged.identical_fraction) +
                              " below --min-identical " + Percent(options.min_identical_outputs));
  }
  const double agreement = report.emulator_vs_dequantized.outputs.identical_fraction;
  if (agreement < options.min_emulator_agreement) {
    report.failures.push_back("emulator vs dequantized agreement " + Percent(agreement) +
                              " below --min-emulator-agreement " +
                              Percent(options.min_emulator_agreement));
  }
  return report;
}

}  // namespace

StatusOr<VerifyReport> Verify(const ir::Program& program, const ir::SanModel& checkpoint,
                              const ir::StatesTrace& states, const VerifyOptions& options) {
  bool not_at_rest = false;
  auto report = VerifyInBatches(program, checkpoint, states, options, options.batch, &not_at_rest);
  if (!not_at_rest) return report;
  // Some inference leaves state for the next one: only the sequential run
  // gives the one-at-a-time results.
  return VerifyInBatches(program, checkpoint, states, options, 1, &not_at_rest);
}

std::string FormatVerifyReport(const VerifyReport& r) {
  std::string out;
  out += "verify: " + std::to_string(r.inferences) +
         " inferences, T = " + std::to_string(r.timesteps) + ", Poisson seed " +
         std::to_string(r.seed) + " (" + r.rates + " rates), reset " + r.reset + "\n";
  out += "all three networks see the same input spikes; counts are measured, not modelled\n\n";
  for (const Comparison* c :
       {&r.emulator_vs_float, &r.emulator_vs_dequantized, &r.dequantized_vs_float}) {
    out += c->label + "\n";
    out += "  " + PadCell("layer", 10) + PadCell("neurons", 9) + PadCell("identical", 12) +
           PadCell("mean |d|", 10) + PadCell("max |d|", 9) + "spikes/inference (a vs b)\n";
    for (const LayerAgreement& l : c->layers) {
      out += "  " + PadCell(l.name, 10) + PadCell(std::to_string(l.neurons), 9) +
             PadCell(Percent(l.identical_fraction), 12) +
             PadCell(FormatFixed(l.mean_abs_diff, 4), 10) +
             PadCell(std::to_string(l.max_abs_diff), 9) + FormatFixed(l.mean_spikes_a, 1) + " vs " +
             FormatFixed(l.mean_spikes_b, 1) + "\n";
    }
    out += "  outputs: identical " + Percent(c->outputs.identical_fraction) +
           " of inferences, action error mean " + FormatFixed(c->outputs.mean_action_error, 4) +
           " max " + FormatFixed(c->outputs.max_action_error, 4) +
           " (|count difference| / T, [0,1] action scale)\n\n";
  }
  if (!r.worst.empty()) {
    out += "worst inferences (emulator vs float)\n";
    for (const WorstInference& w : r.worst) {
      auto counts = [](const std::vector<int>& c) {
        std::string s;
        for (std::size_t j = 0; j < c.size(); ++j) s += (j ? "," : "") + std::to_string(c[j]);
        return s;
      };
      out += "  state row " + std::to_string(w.inference) + ": action error " +
             FormatFixed(w.action_error, 3) + ", counts emulator " + counts(w.emulator_counts) +
             " dequantized " + counts(w.dequantized_counts) + " float " + counts(w.float_counts) +
             "\n";
    }
    out += "\n";
  }
  out += "criteria: mean action error <= " + FormatFixed(r.criteria.max_mean_action_error, 4) +
         ", identical outputs >= " + Percent(r.criteria.min_identical_outputs) +
         ", emulator vs dequantized >= " + Percent(r.criteria.min_emulator_agreement) + "\n";
  if (r.passed()) {
    out += "PASS\n";
  } else {
    for (const std::string& f : r.failures) out += "FAIL: " + f + "\n";
  }
  return out;
}

std::string VerifyReportJson(const VerifyReport& r) {
  using nlohmann::ordered_json;
  auto comparison = [](const Comparison& c) {
    ordered_json j;
    j["label"] = c.label;
    ordered_json layers = ordered_json::array();
    for (const LayerAgreement& l : c.layers) {
      layers.push_back({{"name", l.name},
                        {"neurons", l.neurons},
                        {"identical_fraction", l.identical_fraction},
                        {"mean_abs_diff_spikes", l.mean_abs_diff},
                        {"max_abs_diff_spikes", l.max_abs_diff},
                        {"mean_spikes_per_inference_a", l.mean_spikes_a},
                        {"mean_spikes_per_inference_b", l.mean_spikes_b}});
    }
    j["layers"] = layers;
    j["outputs"] = {{"identical_fraction", c.outputs.identical_fraction},
                    {"mean_action_error", c.outputs.mean_action_error},
                    {"max_action_error", c.outputs.max_action_error}};
    return j;
  };
  ordered_json j;
  j["inferences"] = r.inferences;
  j["timesteps"] = r.timesteps;
  j["seed"] = r.seed;
  j["rates"] = r.rates;
  j["reset"] = r.reset;
  j["emulator_vs_float"] = comparison(r.emulator_vs_float);
  j["emulator_vs_dequantized"] = comparison(r.emulator_vs_dequantized);
  j["dequantized_vs_float"] = comparison(r.dequantized_vs_float);
  ordered_json worst = ordered_json::array();
  for (const WorstInference& w : r.worst) {
    worst.push_back({{"inference", w.inference},
                     {"action_error", w.action_error},
                     {"emulator_counts", w.emulator_counts},
                     {"dequantized_counts", w.dequantized_counts},
                     {"float_counts", w.float_counts}});
  }
  j["worst"] = worst;
  j["criteria"] = {{"max_mean_action_error", r.criteria.max_mean_action_error},
                   {"min_identical_outputs", r.criteria.min_identical_outputs},
                   {"min_emulator_agreement", r.criteria.min_emulator_agreement}};
  j["passed"] = r.passed();
  j["failures"] = r.failures;
  return j.dump(2) + "\n";
}

}  // namespace sddpg::fidelity
