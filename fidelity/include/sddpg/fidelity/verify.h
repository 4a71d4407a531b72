// The fidelity check users run after every retrain (`sddpgc verify`): a
// compiled program against the float checkpoint it came from, on explicit
// input spikes drawn from recorded robot states.
//
// Three networks see the same spikes:
//   emulator     the Program on runtime::Engine, driven by the x86 host's
//                epoch plan (the deployed path, staggered resets);
//   dequantized  the program's own integers (ExtractQuantizedLayers) in float
//                binary units on the float reference: what the chip computes
//                with exact arithmetic (runtime/dequantize.h);
//   float        the checkpoint on the float reference (SDDPG.md 1).
// emulator vs dequantized is the emulator's own error (about zero: only the
// chip's truncating decays remain); dequantized vs float is quantization
// error; emulator vs float is what a user of the chip gets, and is what the
// pass/fail thresholds judge.
#ifndef SDDPG_FIDELITY_VERIFY_H_
#define SDDPG_FIDELITY_VERIFY_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "sddpg/base/status.h"
#include "sddpg/ir/program.h"
#include "sddpg/ir/san_model.h"
#include "sddpg/ir/traces.h"
#include "sddpg/runtime/distributed_context.h"
#include "sddpg/x86_host/encoder.h"
#include "sddpg/x86_host/epoch.h"

namespace sddpg::fidelity {

struct VerifyOptions {
  std::uint64_t seed = 1;  // of the Poisson encoder drawing the input spikes
  x86_host::RateQuantization rates = x86_host::RateQuantization::kHundredths;
  x86_host::ResetPolicy reset = x86_host::ResetPolicy::kStaggered;
  int max_inferences = 0;  // 0: every state
  int worst = 5;           // worst inferences listed
  // Threads running inferences (each its own engine and float executors);
  // the input spikes are drawn in order first and the results summed in
  // order, so the report is identical for every value. More than 1 needs a
  // reset policy that clears the state between inferences (not kNone).
  int threads = 1;
  // Inferences each thread's emulator runs together in the lanes of the
  // batched engine (runtime::BatchEngine), 1..4096; 1: one at a time. The
  // report is identical for every value. Reset none, and a program the
  // batched engine refuses (synaptic delays), run one at a time; so does the
  // whole run, again from the start, when an inference does not end at rest
  // (the next one would depend on it).
  int batch = 64;
  // Ranks (null: this process alone). With more than one, every rank calls
  // Verify with the same arguments; each runs a contiguous block of every
  // chunk of inferences (on `threads` threads), rank 0 gathers the counts
  // and sums them in inference order, so its report is identical to the
  // single-process one. The other ranks return an empty report (no
  // comparison, no criteria judged) and must write nothing. An error on any
  // rank is returned on every rank.
  std::shared_ptr<runtime::DistributedContext> context;
  // Pass criteria, emulator vs float checkpoint.
  double max_mean_action_error = 0.03;  // [0, 1] action scale
  double min_identical_outputs = 0.75;
  // And the emulator against its own dequantized integers.
  double min_emulator_agreement = 0.995;
};

// Spike-count agreement of one layer between two networks, over every
// (inference, neuron) pair.
struct LayerAgreement {
  std::string name;
  int neurons = 0;
  double identical_fraction = 0;  // pairs with equal counts
  double mean_abs_diff = 0;       // spikes per neuron per inference
  int max_abs_diff = 0;
  double mean_spikes_a = 0;  // whole layer, per inference
  double mean_spikes_b = 0;
};

// Output agreement between two networks.
struct OutputAgreement {
  double identical_fraction = 0;  // inferences whose output counts all agree
  double mean_action_error = 0;   // mean over inferences and outputs of |dcount| / T
  double max_action_error = 0;
};

struct Comparison {
  std::string label;  // "emulator vs float"
  std::vector<LayerAgreement> layers;
  OutputAgreement outputs;
};

struct WorstInference {
  int inference = 0;  // row of the states file, from 0
  double action_error = 0;
  std::vector<int> emulator_counts;
  std::vector<int> dequantized_counts;
  std::vector<int> float_counts;
};

struct VerifyReport {
  int inferences = 0;
  int timesteps = 0;
  std::uint64_t seed = 0;
  std::string rates;
  std::string reset;
  Comparison emulator_vs_float;        // what users get (judged)
  Comparison emulator_vs_dequantized;  // the emulator's own error (judged)
  Comparison dequantized_vs_float;     // quantization error
  std::vector<WorstInference> worst;   // by emulator-vs-float action error
  VerifyOptions criteria;
  std::vector<std::string> failures;  // empty: passed
  bool passed() const { return failures.empty(); }
};

// InvalidArgument when the checkpoint and the program disagree on the inputs,
// the layer count or a layer's shape, or when the states' width is not the
// number of inputs; Unimplemented from ExtractQuantizedLayers.
StatusOr<VerifyReport> Verify(const ir::Program& program, const ir::SanModel& checkpoint,
                              const ir::StatesTrace& states, const VerifyOptions& options);

std::string FormatVerifyReport(const VerifyReport& report);
std::string VerifyReportJson(const VerifyReport& report);

}  // namespace sddpg::fidelity

#endif  // SDDPG_FIDELITY_VERIFY_H_
