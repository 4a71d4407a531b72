#include "sddpg/x86_host/host_model.h"

namespace sddpg::x86_host {
namespace {

// Fitted by bench/calibrate_host (docs/FIDELITY.md, "Host calibration"):
// the reference deployment (9 cores, truncated weights, dU = 2048, no
// resets) of the T = 5 and T = 50 programs, run on 3 799 robot states
// recorded by nav-eval in closed loop (40 training-world episodes), chip
// time from the cycle-level model and chip energy from the named profile;
// the host constants close the gap to SDDPG Table II, with host costs held
// non-negative:
//   time:   step_time * steps(T) + inference_time = 1e6 / inf_per_s(T) - chip_us(T)
//   energy: step_energy * steps(T) + inference_energy = uJ(T) - chip_uJ(T)
// With sanafe the modelled chip energy alone already exceeds the
// measurement (22.5 uJ against 15.53 at T = 5), so its host energy is 0; and
// its chip time grows faster with T than the measured time does (the
// per-step host time would be negative), so its host time is one
// per-inference constant (least squares over T = 5 and 50).
// Every T runs the published T = 5 weights with a T-step window; the paper
// measured actors trained at each T (bench/calibrate_host.cc).
// Reset costs cannot be fitted (the measured runs made no resets): they are
// assumptions, one x86 register write of 10 ns and 50 pJ per compartment
// plus 0.5 us to address each range.
HostModel Calibrated(std::string name, double step_us, double inference_us, double step_uj,
                     double inference_uj) {
  HostModel m;
  m.name = std::move(name);
  m.basis = "calibrated to SDDPG Table II (T = 5, 50, Kapoho Bay) for profile " + m.name +
            "; reset costs assumed";
  m.step_time_us = step_us;
  m.inference_time_us = inference_us;
  m.step_energy_uj = step_uj;
  m.inference_energy_uj = inference_uj;
  m.reset_write_time_us = 0.5;
  m.reset_compartment_time_us = 0.010;
  m.reset_compartment_energy_uj = 50e-6;
  return m;
}

}  // namespace

const HostModel& CalibratedKapohoBayHost(std::string_view energy_profile) {
  static const HostModel davies2018 = Calibrated("davies2018", 18.8078, 1226.8350, 0.220006, 0.0);
  static const HostModel sanafe = Calibrated("sanafe", 0.0, 892.1112, 0.0, 0.0);
  return energy_profile == "davies2018" ? davies2018 : sanafe;
}

HostCost HostCostPerInference(const HostModel& model, const HostWork& work,
                              std::uint64_t inferences) {
  if (inferences == 0) return {};
  const double n = static_cast<double>(inferences);
  HostCost cost;
  cost.time_us =
      (model.step_time_us * static_cast<double>(work.steps) + model.inference_time_us * n +
       model.reset_write_time_us * static_cast<double>(work.reset_writes) +
       model.reset_compartment_time_us * static_cast<double>(work.compartments_reset)) /
      n;
  cost.energy_uj =
      (model.step_energy_uj * static_cast<double>(work.steps) + model.inference_energy_uj * n +
       model.reset_compartment_energy_uj * static_cast<double>(work.compartments_reset)) /
      n;
  return cost;
}

}  // namespace sddpg::x86_host
