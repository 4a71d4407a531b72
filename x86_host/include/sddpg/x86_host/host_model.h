// Time and energy of the embedded x86 host and the host <-> chip channel.
//
// The chip's own time and energy are modelled from its event counters; the
// host part cannot be: no public figure gives Loihi 1's x86 or channel costs
// (LOIHI.md, "Host <-> chip"). The SDDPG paper's measured inference rates and
// energies (Table II) are far above what the cores need, so the host
// dominates them. This model therefore has per-step and per-inference
// constants CALIBRATED to Table II at T = 5 and T = 50 (two points, two
// constants each), after subtracting the modelled chip part; T = 10 and 25
// are then predictions, reported with their residuals (docs/FIDELITY.md).
// Only the T = 5 actor is published, so the fit runs its weights at every T,
// while the paper measured actors trained at each T: the predictions carry
// that difference too.
//
// Resets are an assumption on top: the measured runs made none (the
// reference's reset bug, SDDPG.md 6), so their cost cannot be calibrated and
// is a named, documented guess.
#ifndef SDDPG_X86_HOST_HOST_MODEL_H_
#define SDDPG_X86_HOST_HOST_MODEL_H_

#include <string>
#include <string_view>

#include "sddpg/x86_host/epoch.h"

namespace sddpg::x86_host {

struct HostModel {
  std::string name;
  std::string basis;               // how the constants were obtained
  double step_time_us = 0;         // x86 management + spiking phase, per timestep
  double inference_time_us = 0;    // channel round trip and decode, per inference
  double step_energy_uj = 0;       // dynamic energy per timestep
  double inference_energy_uj = 0;  // dynamic energy per inference
  double reset_write_time_us = 0;  // per compartment range written (assumed)
  double reset_compartment_time_us = 0;
  double reset_compartment_energy_uj = 0;
};

// Calibrated to SDDPG Table II (Kapoho Bay, T = 5 and T = 50) together with
// the chip model of `energy_profile` ("davies2018" or "sanafe"; the chip part
// differs, so the host part does too); see the .cc for the derivation and
// docs/FIDELITY.md for the residuals at T = 10, 25.
const HostModel& CalibratedKapohoBayHost(std::string_view energy_profile);

struct HostCost {
  double time_us = 0;
  double energy_uj = 0;
};

// The host's cost for the work of `inferences` inferences, per inference.
HostCost HostCostPerInference(const HostModel& model, const HostWork& work,
                              std::uint64_t inferences);

}  // namespace sddpg::x86_host

#endif  // SDDPG_X86_HOST_HOST_MODEL_H_
