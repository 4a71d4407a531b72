#include "sddpg/converter/convert.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Dense>

#include "sddpg/base/text_format.h"
#include "sddpg/fidelity/float_reference.h"
#include "sddpg/x86_host/encoder.h"

namespace sddpg::converter {
namespace {

using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

double Sigmoid(double z) { return 1.0 / (1.0 + std::exp(-z)); }
double HardSigmoid(double z) { return std::clamp(z / 4.0 + 0.5, 0.0, 1.0); }

Status CheckAnn(const ir::AnnModel& ann, const ir::StatesTrace& states) {
  RETURN_IF_ERROR(ann.Validate());
  for (std::size_t k = 0; k + 1 < ann.layers.size(); ++k) {
    if (ann.layers[k].activation != ir::Activation::kRelu) {
      return InvalidArgumentError("layer " + ann.layers[k].dense.name + " is " +
                                  std::string(ir::ActivationName(ann.layers[k].activation)) +
                                  "; conversion needs ReLU hidden layers (a ReLU is a rate)");
    }
  }
  if (ann.layers.back().activation != ir::Activation::kSigmoid) {
    return InvalidArgumentError(
        "output layer " + ann.layers.back().dense.name + " is " +
        std::string(ir::ActivationName(ann.layers.back().activation)) +
        "; conversion maps a sigmoid output to rates (SDDPG actors end in a sigmoid)");
  }
  if (states.num_inputs != ann.num_inputs) {
    return InvalidArgumentError("calibration states have " + std::to_string(states.num_inputs) +
                                " columns, the ANN " + std::to_string(ann.num_inputs) +
                                " inputs (conversion needs one rate input per SAN input, e.g. "
                                "ddpg_poisson.pt with 24)");
  }
  if (states.num_rows() == 0) return InvalidArgumentError("no calibration states");
  for (std::size_t i = 0; i < states.probabilities.size(); ++i) {
    const float p = states.probabilities[i];
    if (!(p >= 0.0f && p <= 1.0f)) {
      return InvalidArgumentError("calibration state row " + std::to_string(i / states.num_inputs) +
                                  ", input " + std::to_string(i % states.num_inputs) + " is " +
                                  std::to_string(p) + ", expected a rate in [0, 1]");
    }
  }
  return OkStatus();
}

double Percentile(std::vector<float> values, double percentile) {
  if (values.empty()) return 0;
  // Nearest rank: the smallest value with at least p % of the data at or
  // below it.
  const double rank = std::ceil(percentile / 100.0 * static_cast<double>(values.size()));
  const std::size_t index =
      static_cast<std::size_t>(std::clamp(rank, 1.0, static_cast<double>(values.size()))) - 1;
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(index),
                   values.end());
  return values[index];
}

// The normalised SAN (every threshold `threshold`, IF neurons).
ir::SanModel BuildSan(const ir::AnnModel& ann, const std::vector<double>& lambda, double threshold,
                      double output_threshold, const ConvertOptions& options) {
  const int timesteps = options.timesteps;
  const double gain = 1.0 - options.current_decay;
  ir::SanModel san;
  san.num_inputs = ann.num_inputs;
  san.timesteps = timesteps;
  san.decoding = ann.decoding;
  san.provenance = ann.provenance;
  const std::size_t layers = ann.layers.size();
  for (std::size_t k = 0; k < layers; ++k) {
    ir::SanLayer l;
    l.dense = ann.layers[k].dense;
    const double previous = k == 0 ? 1.0 : lambda[k - 1];
    const bool last = k + 1 == layers;
    const double weight_factor = last ? previous / 4.0 : previous / lambda[k];
    for (float& w : l.dense.weights) w = static_cast<float>(w * weight_factor * gain);
    for (float& b : l.dense.bias) {
      b = static_cast<float>((last ? b / 4.0 + 0.5 : b / lambda[k]) * gain);
    }
    l.neuron.threshold = static_cast<float>(last ? output_threshold : threshold);
    l.neuron.current_decay = static_cast<float>(options.current_decay);
    l.neuron.voltage_decay = static_cast<float>(options.voltage_decay);
    san.layers.push_back(std::move(l));
  }
  return san;
}

}  // namespace

StatusOr<std::vector<std::vector<float>>> AnnActivations(const ir::AnnModel& ann,
                                                         const ir::StatesTrace& states, int rows) {
  RETURN_IF_ERROR(CheckAnn(ann, states));
  rows = std::min(rows, states.num_rows());
  RowMatrix a = Eigen::Map<const RowMatrix>(states.probabilities.data(), rows, states.num_inputs);
  std::vector<std::vector<float>> out;
  for (std::size_t k = 0; k < ann.layers.size(); ++k) {
    const ir::DenseLayer& d = ann.layers[k].dense;
    const Eigen::Map<const RowMatrix> w(d.weights.data(), d.outputs, d.inputs);
    const Eigen::Map<const Eigen::RowVectorXf> b(d.bias.data(), d.outputs);
    RowMatrix z = a * w.transpose();
    z.rowwise() += b;
    if (k + 1 < ann.layers.size()) z = z.cwiseMax(0.0f);
    out.emplace_back(z.data(), z.data() + z.size());
    a = std::move(z);
  }
  return out;
}

StatusOr<ConversionResult> ConvertAnnToSan(const ir::AnnModel& ann,
                                           const ir::StatesTrace& calibration,
                                           const ConvertOptions& options) {
  if (options.timesteps < 1) return InvalidArgumentError("timesteps must be >= 1");
  if (!(options.current_decay >= 0 && options.current_decay < 1) ||
      !(options.voltage_decay >= 0 && options.voltage_decay <= 1)) {
    return InvalidArgumentError("decays must be 0 <= d_c < 1 and 0 <= d_v <= 1");
  }
  if (options.normalization == Normalization::kPercentile &&
      !(options.percentile > 0 && options.percentile <= 100)) {
    return InvalidArgumentError("percentile " + std::to_string(options.percentile) +
                                " is outside (0, 100]");
  }
  const int rows = options.calibration_limit > 0
                       ? std::min(options.calibration_limit, calibration.num_rows())
                       : calibration.num_rows();
  ASSIGN_OR_RETURN(const std::vector<std::vector<float>> activations,
                   AnnActivations(ann, calibration, rows));
  ConversionResult result;
  ConversionReport& report = result.report;
  report.calibration_states = rows;
  report.normalization = options.normalization == Normalization::kMax
                             ? "max"
                             : FormatFixed(options.percentile, 1) + "th percentile";
  const std::size_t layers = ann.layers.size();
  std::vector<double> lambda(layers, 1.0);
  for (std::size_t k = 0; k + 1 < layers; ++k) {
    lambda[k] = options.normalization == Normalization::kMax
                    ? *std::max_element(activations[k].begin(), activations[k].end())
                    : Percentile(activations[k], options.percentile);
    if (!(lambda[k] > 0)) {
      return InvalidArgumentError("layer " + ann.layers[k].dense.name +
                                  " never activates on the calibration states; its neurons "
                                  "could never spike");
    }
  }
  report.layer_scales = lambda;

  // The ANN's own actions and what the hard-sigmoid fold costs.
  const std::vector<float>& z = activations.back();
  std::vector<double> target(z.size());
  double fold = 0;
  for (std::size_t i = 0; i < z.size(); ++i) {
    target[i] = Sigmoid(z[i]);
    fold += std::abs(HardSigmoid(z[i]) - target[i]);
  }
  report.sigmoid_fold_error = fold / static_cast<double>(z.size());

  std::vector<double> grid = options.threshold_grid;
  if (grid.empty()) {
    for (int i = 2; i <= 10; ++i) grid.push_back(i / 5.0);
  }
  std::vector<double> output_grid = options.output_threshold_grid;
  if (output_grid.empty()) {
    for (int i = 1; i <= 10; ++i) output_grid.push_back(i / 10.0);
  }
  for (const double t : output_grid) {
    if (!(t > 0)) {
      return InvalidArgumentError("output threshold " + std::to_string(t) + " must be > 0");
    }
  }
  const int timesteps = options.timesteps;
  const int inputs = ann.num_inputs;
  const int outputs = ann.num_outputs();
  // One set of spikes for every grid point, so they differ only in alpha.
  std::vector<std::uint8_t> spikes(static_cast<std::size_t>(rows) * timesteps * inputs);
  x86_host::PoissonEncoder encoder(options.seed);
  const std::size_t window = static_cast<std::size_t>(timesteps) * inputs;
  for (int n = 0; n < rows; ++n) {
    encoder.EncodeWindow(calibration.Row(n), timesteps,
                         std::span(spikes).subspan(n * window, window));
  }
  double best = std::numeric_limits<double>::infinity();
  fidelity::FloatInference inference;
  for (const double threshold : grid) {
    if (!(threshold > 0)) {
      return InvalidArgumentError("threshold factor " + std::to_string(threshold) + " must be > 0");
    }
    for (const double output_threshold : output_grid) {
      ir::SanModel san = BuildSan(ann, lambda, threshold, output_threshold, options);
      ASSIGN_OR_RETURN(fidelity::FloatReferenceExecutor executor,
                       fidelity::FloatReferenceExecutor::Create(san));
      double error = 0, steering = 0;
      for (int n = 0; n < rows; ++n) {
        RETURN_IF_ERROR(
            executor.Run(std::span(spikes).subspan(n * window, window), timesteps, &inference));
        for (int j = 0; j < outputs; ++j) {
          error += std::abs(inference.output_counts()[j] / static_cast<double>(timesteps) -
                            target[static_cast<std::size_t>(n) * outputs + j]);
        }
        if (outputs == 2) {
          const double l = inference.output_counts()[0] / static_cast<double>(timesteps);
          const double r = inference.output_counts()[1] / static_cast<double>(timesteps);
          const double tl = target[static_cast<std::size_t>(n) * 2];
          const double tr = target[static_cast<std::size_t>(n) * 2 + 1];
          steering += std::abs((r - l) - (tr - tl)) + 0.25 * std::abs((r + l) - (tr + tl));
        }
      }
      error /= static_cast<double>(rows) * outputs;
      steering /= rows;
      report.grid.push_back({threshold, output_threshold, error, steering});
      const double objective =
          options.objective == Objective::kSteering && outputs == 2 ? steering : error;
      if (objective < best) {
        best = objective;
        report.chosen_threshold = threshold;
        report.chosen_output_threshold = output_threshold;
        result.model = std::move(san);
      }
    }
  }
  for (const GridPoint& g : report.grid) {
    if (g.threshold == report.chosen_threshold &&
        g.output_threshold == report.chosen_output_threshold) {
      report.mean_action_error = g.mean_action_error;
      report.steering_error = g.steering_error;
    }
  }
  report.objective = options.objective == Objective::kSteering && outputs == 2
                         ? "steering + speed / 4"
                         : "mean action error";
  result.model.provenance.conversions.push_back(
      "DNN-to-SNN conversion: " + report.normalization + " data-based normalisation on " +
      std::to_string(rows) + " states, neurons d_c " + FormatFixed(options.current_decay, 3) +
      ", d_v " + FormatFixed(options.voltage_decay, 3) +
      " (reset to zero), hard-sigmoid "
      "output fold, threshold " +
      FormatFixed(report.chosen_threshold, 2) +
      " by grid search at T = " + std::to_string(timesteps));
  return result;
}

std::string FormatConversionReport(const ConversionReport& r, int timesteps) {
  std::string out = "converted with " + r.normalization + " normalisation over " +
                    std::to_string(r.calibration_states) +
                    " calibration states, T = " + std::to_string(timesteps) +
                    "\n  layer scales (lambda):";
  for (double l : r.layer_scales) out += " " + FormatFixed(l, 4);
  out += "\n  sigmoid -> hard sigmoid fold: mean |error| " + FormatFixed(r.sigmoid_fold_error, 4) +
         " (action scale, on the ANN's own outputs)\n  threshold grid, " + r.objective +
         " of the float SNN against the ANN on the host's Poisson spikes (rows: hidden "
         "threshold, columns: output threshold):\n        ";
  std::vector<double> columns;
  for (const GridPoint& g : r.grid) {
    if (std::find(columns.begin(), columns.end(), g.output_threshold) == columns.end()) {
      columns.push_back(g.output_threshold);
    }
  }
  for (double c : columns) out += PadCell(FormatFixed(c, 2), 8);
  double row = std::numeric_limits<double>::quiet_NaN();
  for (const GridPoint& g : r.grid) {
    if (g.threshold != row) {
      row = g.threshold;
      out += "\n    " + PadCell(FormatFixed(row, 2), 4);
    }
    const bool chosen =
        g.threshold == r.chosen_threshold && g.output_threshold == r.chosen_output_threshold;
    const double shown =
        r.objective == "mean action error" ? g.mean_action_error : g.steering_error;
    out += PadCell(FormatFixed(shown, 4) + (chosen ? "*" : ""), 8);
  }
  out += "\n  chosen (*) by " + r.objective + ": hidden " + FormatFixed(r.chosen_threshold, 2) +
         ", output " + FormatFixed(r.chosen_output_threshold, 2) + "; mean action error " +
         FormatFixed(r.mean_action_error, 4) + ", steering + speed / 4 error " +
         FormatFixed(r.steering_error, 4) + "\n";
  return out;
}

}  // namespace sddpg::converter
