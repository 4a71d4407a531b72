// The calibrated host model (x86_host/host_model.h): its arithmetic by hand,
// and its constants re-derived here from their stated calibration: SDDPG
// Table II (spec/SDDPG.md section 7) at T = 5 and T = 50 minus the modelled
// chip part that bench/calibrate_host printed (docs/FIDELITY.md, "Host
// calibration"). When the chip model changes and calibrate_host is re-run,
// its chip figures replace the ones below along with the constants.
#include "sddpg/x86_host/host_model.h"

#include <algorithm>
#include <string>

#include <gtest/gtest.h>

namespace sddpg::x86_host {
namespace {

// Table II, SDDPG T = 5 and T = 50 on Loihi (spec/SDDPG.md 7).
constexpr double kPaperInferencesPerS[2] = {453, 125};
constexpr double kPaperUjPerInference[2] = {15.53, 131.99};
// Steps per inference of the reference deployment (T + 5 without resets).
constexpr double kSteps[2] = {10, 55};

struct ChipFigures {
  const char* profile;
  double chip_us[2];  // modelled, T = 5 and T = 50
  double chip_uj[2];
};
// docs/FIDELITY.md, "Host calibration" table (rounded to 0.1 us, 0.01 uJ).
constexpr ChipFigures kChip[] = {
    {"sanafe", {1025.3, 7398.0}, {22.49, 183.16}},
    {"davies2018", {792.6, 5738.7}, {14.68, 119.64}},
};

// The two-point fit the model documents: per-step and per-inference constants
// y(T) = step * steps(T) + inference, both held non-negative. If the exact
// solution has a negative constant, that one is 0 and the other is the
// least-squares fit of the two points.
struct Fit {
  double step = 0;
  double inference = 0;
};
Fit FitTwoPoints(const double y[2]) {
  Fit f;
  f.step = (y[1] - y[0]) / (kSteps[1] - kSteps[0]);
  f.inference = y[0] - f.step * kSteps[0];
  if (f.step >= 0 && f.inference >= 0) return f;
  if (f.inference < 0) {
    f.inference = 0;
    f.step = std::max(0.0, (kSteps[0] * y[0] + kSteps[1] * y[1]) /
                               (kSteps[0] * kSteps[0] + kSteps[1] * kSteps[1]));
  } else {
    f.step = 0;
    f.inference = std::max(0.0, (y[0] + y[1]) / 2);
  }
  return f;
}

TEST(HostModelTest, ConstantsAreTheTwoPointFitToTableTwo) {
  for (const ChipFigures& chip : kChip) {
    SCOPED_TRACE(chip.profile);
    const HostModel& host = CalibratedKapohoBayHost(chip.profile);
    EXPECT_EQ(host.name, chip.profile);
    EXPECT_NE(host.basis.find("calibrated to SDDPG Table II"), std::string::npos) << host.basis;
    double host_us[2], host_uj[2];
    for (int i = 0; i < 2; ++i) {
      host_us[i] = 1e6 / kPaperInferencesPerS[i] - chip.chip_us[i];
      host_uj[i] = kPaperUjPerInference[i] - chip.chip_uj[i];
    }
    const Fit time = FitTwoPoints(host_us);
    const Fit energy = FitTwoPoints(host_uj);
    // Tolerances: the table's rounding (0.05 us, 0.005 uJ) through the fit.
    EXPECT_NEAR(host.step_time_us, time.step, 0.005);
    EXPECT_NEAR(host.inference_time_us, time.inference, 0.15);
    EXPECT_NEAR(host.step_energy_uj, energy.step, 0.0005);
    EXPECT_NEAR(host.inference_energy_uj, energy.inference, 0.01);
    // Where the fit is the exact two-point solution (davies2018), the model
    // gives back the paper's rate at both points; sanafe's chip time grows
    // faster per step than the measured time, so its fit is one
    // per-inference constant and the documented residuals (+15.1 % at T = 5,
    // -3.5 % at T = 50) remain.
    const bool exact = std::string(chip.profile) == "davies2018";
    for (int i = 0; exact && i < 2; ++i) {
      const double total_us =
          chip.chip_us[i] + host.step_time_us * kSteps[i] + host.inference_time_us;
      EXPECT_NEAR(1e6 / total_us, kPaperInferencesPerS[i], 0.05) << "T point " << i;
    }
  }
  // With sanafe the modelled chip energy alone exceeds the measurement at
  // both points, so the host's energy is 0 (not negative), and the host time
  // is the mean of the two residual times: ((1e6/453 - 1025.3) + (1e6/125 -
  // 7398.0)) / 2 = 892.1 us, no per-step part.
  EXPECT_EQ(CalibratedKapohoBayHost("sanafe").step_time_us, 0.0);
  EXPECT_NEAR(CalibratedKapohoBayHost("sanafe").inference_time_us, 892.1, 0.15);
  EXPECT_EQ(CalibratedKapohoBayHost("sanafe").step_energy_uj, 0.0);
  EXPECT_EQ(CalibratedKapohoBayHost("sanafe").inference_energy_uj, 0.0);
}

// The reset costs cannot be fitted (the measured runs made none): the
// documented assumption is 0.5 us per range written, 10 ns and 50 pJ per
// compartment.
TEST(HostModelTest, ResetCostsAreTheDocumentedAssumption) {
  for (const char* profile : {"sanafe", "davies2018"}) {
    SCOPED_TRACE(profile);
    const HostModel& host = CalibratedKapohoBayHost(profile);
    EXPECT_DOUBLE_EQ(host.reset_write_time_us, 0.5);
    EXPECT_DOUBLE_EQ(host.reset_compartment_time_us, 0.010);
    EXPECT_DOUBLE_EQ(host.reset_compartment_energy_uj, 50e-6);
    EXPECT_NE(host.basis.find("reset costs assumed"), std::string::npos) << host.basis;
  }
}

// 100 inferences, 1 000 steps, 400 reset writes of 77 000 compartments in
// all, with a hand-made model: per inference
//   time   = (2 x 1000 + 1000 x 100 + 0.5 x 400 + 0.01 x 77000) / 100 = 1029.7 us
//   energy = (0.2 x 1000 + 3 x 100 + 50e-6 x 77000) / 100 = 5.0385 uJ
// Spikes and channel words are free in this model (folded into the per-step
// and per-inference constants).
TEST(HostModelTest, CostPerInferenceByHand) {
  HostModel model;
  model.step_time_us = 2;
  model.inference_time_us = 1000;
  model.step_energy_uj = 0.2;
  model.inference_energy_uj = 3;
  model.reset_write_time_us = 0.5;
  model.reset_compartment_time_us = 0.01;
  model.reset_compartment_energy_uj = 50e-6;
  HostWork work;
  work.steps = 1000;
  work.reset_writes = 400;
  work.compartments_reset = 77000;
  work.input_spikes = 12345;
  work.bias_spikes = 678;
  work.channel_words_in = 600;
  work.channel_words_out = 100;
  const HostCost cost = HostCostPerInference(model, work, 100);
  EXPECT_NEAR(cost.time_us, 1029.7, 1e-9);
  EXPECT_NEAR(cost.energy_uj, 5.0385, 1e-12);
  // No inferences: no cost (and no division by zero).
  const HostCost none = HostCostPerInference(model, work, 0);
  EXPECT_EQ(none.time_us, 0.0);
  EXPECT_EQ(none.energy_uj, 0.0);
}

}  // namespace
}  // namespace sddpg::x86_host
