#include "sddpg/x86_host/host_model.h"

namespace sddpg::x86_host {

const HostModel& CalibratedKapohoBayHost() {
  // Placeholder constants until the calibration run (see docs/FIDELITY.md);
  // replaced in this session by the fitted values.
  static const HostModel model = [] {
    HostModel m;
    m.name = "kapoho_bay_x86";
    m.basis = "calibrated to SDDPG Table II (T = 5, 50); resets assumed";
    return m;
  }();
  return model;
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
