// Internal to formats/: the one place NIR's continuous-time neurons become
// the discrete SDDPG neuron (forward Euler, current before voltage). The
// derivation, a worked example and the conventions of each exporter are in
// docs/NIR.md and spec/NIR.md; every formula here is one line of that text.
//   CubaLIF  d_c = 1 - dt/tau_syn, d_v = 1 - dt/tau_mem,
//            gain k = (r dt/tau_mem) (w_in dt/tau_syn)
//   LIF      d_c = 0, d_v = 1 - dt/tau, k = r dt/tau
//   IF       d_c = 0, d_v = 1, k = r (per step, no dt: Norse, Sinabs, snnTorch)
// The gain multiplies the weights and bias of the synapses feeding the node.
#ifndef SDDPG_FORMATS_NIR_DISCRETISE_H_
#define SDDPG_FORMATS_NIR_DISCRETISE_H_

namespace sddpg::formats::nir_detail {

// The fraction of a state kept per step, 1 - dt / tau; in [0, 1] when the
// time constant is at least one step.
inline double EulerDecay(double dt, double tau) { return 1.0 - dt / tau; }

// CubaLIF: tau_syn dI/dt = -I + w_in S, tau_mem dv/dt = (v_leak - v) + r I.
inline double CubaLifGain(double r, double tau_mem, double w_in, double tau_syn, double dt) {
  return (r * dt / tau_mem) * (w_in * dt / tau_syn);
}
inline constexpr char kCubaLifGainFormula[] = "(r dt/tau_mem)(w_in dt/tau_syn)";

// LIF: tau dv/dt = (v_leak - v) + r I.
inline double LifGain(double r, double tau, double dt) { return r * dt / tau; }
inline constexpr char kLifGainFormula[] = "r dt/tau";

// IF: v += r I per step, as the exporters read dv/dt = r I.
inline double IfGain(double r) { return r; }
inline constexpr char kIfGainFormula[] = "r";

}  // namespace sddpg::formats::nir_detail

#endif  // SDDPG_FORMATS_NIR_DISCRETISE_H_
