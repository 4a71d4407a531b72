// DNN-to-SNN conversion (issue 10): a ReLU actor whose inputs are rates in
// [0, 1] (the reference's ddpg_poisson.pt) becomes a SanModel that the normal
// compile path lowers to the chip.
//
// The method, as Diehl et al. (2015) and Rueckauer et al. (2017), adapted to
// the neuron Loihi (and the compiler) provides:
//
//  - Neuron: integrate-and-fire with the SDDPG two-state compartment set to
//    d_c = 0 (the current is this step's input only) and d_v = 1 (no leak),
//    so v(t) = v(t-1) (1 - o(t-1)) + W o_prev(t) + b and a spike when
//    v > threshold. The reset is to zero (Loihi's hard reset), not by
//    subtraction: a neuron whose normalised input is a constant a per step
//    spikes every n = floor(threshold / a) + 1 steps, a rate of 1/n rather
//    than a. This is the conversion's systematic error; the threshold grid
//    search below trades it against saturation.
//  - Data-based weight normalisation: with lambda_k the maximum (or the p-th
//    percentile, Rueckauer) of layer k's ReLU activation over the
//    calibration states and lambda_0 = 1 (inputs are rates),
//    W'_k = W_k lambda_{k-1} / lambda_k and b'_k = b_k / lambda_k, so every
//    normalised activation is a rate in spikes per step.
//  - The sigmoid output: replaced by the hard sigmoid clip(z/4 + 1/2, 0, 1),
//    the sigmoid's tangent at 0, folded into the last layer
//    (W'_L = W_L lambda_{L-1} / 4, b'_L = b_L / 4 + 1/2), so the output
//    neurons' rate count / T is decoded as the action exactly like the SAN's.
//    ConversionReport::sigmoid_fold_error measures what the fold costs on the
//    calibration states.
//  - Grid search: the hidden layers share one threshold alpha and the output
//    layer has its own, beta (in normalised units, where 1 is the largest
//    calibration activation). Reset to zero quantises a neuron's rate to
//    {1, 1/2, 1/3, ...} of its input's crossings, so the hidden layers lose
//    rate layer by layer (alpha < 1 compensates) while the output must reach
//    1 spike per step for a saturated sigmoid (beta near 1/2). The converted
//    SNN runs on the calibration states (float reference, the host's Poisson
//    encoder) at the target T for every (alpha, beta), and the pair with the
//    smallest Objective against the ANN's actions wins, as the paper tuned
//    its conversion baseline.
#ifndef SDDPG_CONVERTER_CONVERT_H_
#define SDDPG_CONVERTER_CONVERT_H_

#include <cstdint>
#include <string>
#include <vector>

#include "sddpg/base/status.h"
#include "sddpg/ir/san_model.h"
#include "sddpg/ir/traces.h"

namespace sddpg::converter {

enum class Normalization { kMax, kPercentile };

// What the threshold grid search minimises, against the ANN's actions on the
// calibration states.
enum class Objective {
  // mean |d(right - left)| + 1/4 mean |d(right + left)|: the turn command
  // (angular = (right - left) x 1.8 rad/s) first, the forward speed second.
  // The default: the ANN's wheel actions are mostly saturated near 1 on
  // robot states, and the plain action error is then smallest for outputs
  // stuck near 1, which do not steer (measured: docs/CONVERSION.md).
  kSteering,
  // mean |d action| over both wheels.
  kActionError,
};

struct ConvertOptions {
  int timesteps = 5;
  Normalization normalization = Normalization::kMax;
  double percentile = 99.9;  // for kPercentile, in (0, 100]
  // Hidden-layer thresholds tried (empty: 0.4, 0.6, ..., 2.0) and output
  // thresholds (empty: 0.1, 0.2, ..., 1.0).
  std::vector<double> threshold_grid;
  std::vector<double> output_threshold_grid;
  int calibration_limit = 1000;  // states used (the first N); 0: all
  // The converted neurons' decays (fraction KEPT per step). d_c > 0 low-passes
  // the input spikes, which bounds the overshoot a hard reset throws away;
  // weights and biases are multiplied by (1 - d_c) so that the steady-state
  // current still equals the normalised activation.
  double current_decay = 0.0;
  double voltage_decay = 1.0;
  std::uint64_t seed = 1;                      // of the grid search's Poisson spikes
  Objective objective = Objective::kSteering;  // kActionError for other than 2 outputs
};

struct GridPoint {
  double threshold = 0;          // hidden layers
  double output_threshold = 0;   // output layer
  double mean_action_error = 0;  // |count/T - ANN sigmoid action|, mean over states, outputs
  double steering_error = 0;     // the kSteering objective (2 outputs; else 0)
};

struct ConversionReport {
  std::vector<double> layer_scales;  // lambda_k per weighted layer (last: 1, the hard sigmoid)
  std::vector<GridPoint> grid;
  double chosen_threshold = 0;
  double chosen_output_threshold = 0;
  double mean_action_error = 0;   // of the chosen thresholds
  double steering_error = 0;      // of the chosen thresholds
  std::string objective;          // what chose them
  double sigmoid_fold_error = 0;  // mean |hard sigmoid(z) - sigmoid(z)| on the ANN's own z
  int calibration_states = 0;
  std::string normalization;  // "max" or "99.9th percentile"
};

struct ConversionResult {
  ir::SanModel model;
  ConversionReport report;
};

// The ANN's per-layer activations on `states` (inputs x rows), for tests and
// reports: activations[k] is rows x outputs_k, row-major; the last layer's
// entry holds its pre-activation z (before the sigmoid).
StatusOr<std::vector<std::vector<float>>> AnnActivations(const ir::AnnModel& ann,
                                                         const ir::StatesTrace& states, int rows);

// InvalidArgument when the ANN is not ReLU hidden layers + a sigmoid output,
// when its input count differs from the states' width, when a state is not
// in [0, 1], or when a hidden layer never activates on the calibration
// states (lambda = 0: its neurons could never spike).
StatusOr<ConversionResult> ConvertAnnToSan(const ir::AnnModel& ann,
                                           const ir::StatesTrace& calibration,
                                           const ConvertOptions& options);

std::string FormatConversionReport(const ConversionReport& report, int timesteps);

}  // namespace sddpg::converter

#endif  // SDDPG_CONVERTER_CONVERT_H_
