#include "sddpg/runtime/report.h"

#include <algorithm>
#include <cstdio>

#include <nlohmann/json.hpp>

#include "sddpg/base/text_format.h"
#include "sddpg/runtime/energy_report.h"

namespace sddpg::runtime {
namespace {}  // namespace

std::optional<PaperLoihiRow> PaperRowFor(int timesteps) {
  static constexpr PaperLoihiRow kRows[] = {
      {5, 453, 15.53}, {10, 396, 28.47}, {25, 203, 67.29}, {50, 125, 131.99}};
  for (const PaperLoihiRow& row : kRows) {
    if (row.timesteps == timesteps) return row;
  }
  return std::nullopt;
}

bool IsSddpgActor(const ir::Program& program) {
  static constexpr std::uint32_t kShape[][2] = {{24, 256}, {256, 256}, {256, 256}, {256, 2}};
  if (program.num_inputs != 24 || program.num_outputs != 2 || program.layers.size() != 4) {
    return false;
  }
  for (std::size_t i = 0; i < 4; ++i) {
    const auto& layer = program.layers[i];
    if (layer == nullptr || layer->inputs != kShape[i][0] || layer->outputs != kShape[i][1]) {
      return false;
    }
  }
  return true;
}

std::string RunSummary::rate_basis() const {
  if (!chip_time_modelled) {
    return "not modelled: no chip time with --timing functional (use --timing cycle)";
  }
  return "1e6 / total time: modelled chip (profile " + energy_profile + ") + calibrated host";
}

RunRecorder::RunRecorder(const ir::Program& program, const Controller& controller,
                         TimingMode timing)
    : controller_(controller), timing_(timing), sddpg_actor_(IsSddpgActor(program)) {
  timesteps_ = static_cast<int>(program.schedule->timesteps);
  epoch_steps_ = static_cast<int>(program.schedule->epoch_length);
  reset_policy_ = std::string(x86_host::ResetPolicyName(controller.config().reset));
}

void RunRecorder::EndInference(const ActResult& result) {
  ++inferences_;
  chip_us_ += result.chip_time_us;
}

RunSummary RunRecorder::Summarize(const std::string& program_path) const {
  RunTotals t;
  t.program_path = program_path;
  t.inferences = inferences_;
  t.timesteps = timesteps_;
  t.epoch_steps = epoch_steps_;
  t.reset_policy = reset_policy_;
  t.timing = timing_;
  t.counters = controller_.engine().counters();
  t.chip_us_total = chip_us_;
  t.host = x86_host::HostCostPerInference(controller_.host_model(), controller_.host_work(),
                                          static_cast<std::uint64_t>(inferences_));
  t.host_model = &controller_.host_model();
  t.profile = &controller_.energy_profile();
  t.board = &controller_.board();
  t.sddpg_actor = sddpg_actor_;
  return SummarizeRun(t);
}

RunSummary SummarizeRun(const RunTotals& t) {
  RunSummary s;
  s.program = t.program_path;
  s.inferences = t.inferences;
  s.timesteps = t.timesteps;
  s.epoch_steps = t.epoch_steps;
  s.energy_profile = std::string(t.profile->name);
  s.timing_mode = std::string(TimingModeName(t.timing));
  s.reset_policy = t.reset_policy;
  s.chip_time_modelled = t.timing == TimingMode::kCycle;
  s.sddpg_actor = t.sddpg_actor;
  if (s.sddpg_actor) s.paper = PaperRowFor(t.timesteps);
  const double n = std::max(1, t.inferences);
  const auto counters = t.counters;
  const EnergyReport energy = ComputeEnergyReport(counters, *t.profile, *t.board);
  s.energy_basis = energy.basis;
  s.synaptic_ops_uj = ToMicrojoules(energy.total.synaptic_ops_pj) / n;
  s.compartment_updates_uj = ToMicrojoules(energy.total.compartment_updates_pj) / n;
  s.spike_routing_uj = ToMicrojoules(energy.total.spike_routing_pj) / n;
  s.barrier_uj = ToMicrojoules(energy.total.barrier_pj) / n;
  for (const CoreEnergy& core : energy.per_core) {
    s.per_core_uj.push_back(ToMicrojoules(core.energy.total_pj()) / n);
  }
  s.host_uj = t.host.energy_uj;
  s.host_us = t.host.time_us;
  s.host_basis = t.host_model->basis;
  s.chip_us = t.chip_us_total / n;
  s.timing_basis = t.timing == TimingMode::kCycle
                       ? "modelled (cycle-level timing, profile " + s.energy_profile + ", " +
                             std::to_string(t.profile->link_buffer_messages) +
                             "-message link buffers)"
                       : "not modelled (--timing functional)";
  const CoreCounters total = TotalCounters(counters);
  s.synaptic_ops = static_cast<double>(total[Counter::kSynapticOps]) / n;
  s.compartment_updates = static_cast<double>(total.compartment_updates()) / n;
  s.spikes = static_cast<double>(total[Counter::kSpikesOut]) / n;
  s.hops = static_cast<double>(total.hops()) / n;
  s.per_core_total.assign(counters.begin(), counters.end());
  s.static_uj = ToMicrojoules(StaticEnergy(*t.board, loihi::Nanoseconds{s.total_us() * 1e3}));
  return s;
}

std::string FormatRunSummary(const RunSummary& s) {
  std::string out;
  out += "loihi-emu: " + std::to_string(s.inferences) + " inferences of " + s.program +
         ", T = " + std::to_string(s.timesteps) + " (" + std::to_string(s.epoch_steps) +
         " steps per inference), reset " + s.reset_policy + ", timing " + s.timing_mode + "\n\n";
  out += "energy per inference (dynamic)             uJ        basis\n";
  auto row = [&](const std::string& name, double uj, const std::string& basis) {
    out += "  " + PadCell(name, 40) + PadCell(FormatFixed(uj, 3), 10) + basis + "\n";
  };
  row("chip: synaptic ops", s.synaptic_ops_uj, s.energy_basis);
  row("chip: compartment updates", s.compartment_updates_uj, s.energy_basis);
  row("chip: spike routing", s.spike_routing_uj, s.energy_basis);
  row("chip: barrier", s.barrier_uj, "no published barrier energy: 0");
  row("host: embedded x86 + channel", s.host_uj, s.host_basis);
  row("total", s.total_uj(), "modelled chip + calibrated host");
  out += "  (static: " + FormatFixed(s.static_uj, 1) +
         " uJ per inference at the board's idle power, reported apart as the paper does)\n\n";
  out += "time per inference                          us\n";
  const std::string none = "-";
  out += "  " + PadCell("chip", 40) +
         PadCell(s.chip_time_modelled ? FormatFixed(s.chip_us, 1) : none, 10) + s.timing_basis +
         "\n";
  out += "  " + PadCell("host: embedded x86 + channel", 40) +
         PadCell(FormatFixed(s.host_us, 1), 10) + s.host_basis + "\n";
  out +=
      "  " + PadCell("total", 40) +
      PadCell(s.chip_time_modelled ? FormatFixed(s.total_us(), 1) : none, 10) +
      (s.chip_time_modelled ? "modelled chip + calibrated host" : "not modelled (no chip time)") +
      "\n";
  const std::optional<double> rate = s.inferences_per_second();
  out += "  " + PadCell("inferences per second", 40) +
         PadCell(rate ? FormatFixed(*rate, 1) : none, 10) + s.rate_basis() + "\n\n";
  out += "per inference: " + FormatFixed(s.synaptic_ops, 0) + " synaptic ops, " +
         FormatFixed(s.compartment_updates, 0) + " compartment updates, " +
         FormatFixed(s.spikes, 1) + " spikes, " + FormatFixed(s.hops, 1) +
         " hops (counted by the emulator)\n";
  if (s.paper) {
    out += "\nSDDPG paper, Table II, Loihi T = " + std::to_string(s.paper->timesteps) + ": " +
           FormatFixed(s.paper->dynamic_uj_per_inference, 2) + " uJ per inference, " +
           FormatFixed(s.paper->inferences_per_second, 0) +
           " inferences/s (measured on Kapoho Bay, an actor trained at that T); this run: " +
           FormatFixed(s.total_uj(), 2) + " uJ (modelled chip + calibrated host)";
    if (rate) {
      out += ", " + FormatFixed(*rate, 0) +
             " inferences/s (modelled chip time + calibrated host time)";
    }
    out += "\n";
  }
  return out;
}

std::string RunSummaryJson(const RunSummary& s) {
  using nlohmann::ordered_json;
  ordered_json j;
  j["program"] = s.program;
  j["inferences"] = s.inferences;
  j["timesteps_per_inference"] = s.timesteps;
  j["steps_per_inference"] = s.epoch_steps;
  j["reset_policy"] = s.reset_policy;
  j["timing"] = s.timing_mode;
  j["energy_profile"] = s.energy_profile;
  j["energy_uj_per_inference"] = {{"total", s.total_uj()},
                                  {"synaptic_ops", s.synaptic_ops_uj},
                                  {"compartment_updates", s.compartment_updates_uj},
                                  {"spike_routing", s.spike_routing_uj},
                                  {"barrier", s.barrier_uj},
                                  {"x86_host", s.host_uj},
                                  {"chip", s.chip_uj()},
                                  {"static", s.static_uj},
                                  {"basis",
                                   {{"chip", s.energy_basis},
                                    {"x86_host", s.host_basis},
                                    {"static", "board idle power x time (not in total)"}}}};
  // chip and total are null when no chip time was modelled (--timing
  // functional), and so is inferences_per_second.
  const ordered_json unmodelled = nullptr;
  j["time_us_per_inference"] = {
      {"chip", s.chip_time_modelled ? ordered_json(s.chip_us) : unmodelled},
      {"host", s.host_us},
      {"total", s.chip_time_modelled ? ordered_json(s.total_us()) : unmodelled},
      {"chip_modelled", s.chip_time_modelled},
      {"basis",
       {{"chip", s.timing_basis},
        {"host", s.host_basis},
        {"total", s.chip_time_modelled ? "modelled chip + calibrated host"
                                       : "not modelled (no chip time)"}}}};
  const std::optional<double> rate = s.inferences_per_second();
  j["inferences_per_second"] = rate ? ordered_json(*rate) : unmodelled;
  j["inferences_per_second_basis"] = s.rate_basis();
  j["counters_per_inference"] = {{"synaptic_ops", s.synaptic_ops},
                                 {"compartment_updates", s.compartment_updates},
                                 {"spikes", s.spikes},
                                 {"hops", s.hops}};
  j["sddpg_actor"] = s.sddpg_actor;
  if (s.paper) {
    j["paper_measured"] = {
        {"source", "SDDPG paper Table II, Kapoho Bay (an actor trained at this T)"},
        {"timesteps", s.paper->timesteps},
        {"energy_uj_per_inference", s.paper->dynamic_uj_per_inference},
        {"inferences_per_second", s.paper->inferences_per_second}};
  }
  j["per_core"] = ordered_json::array();
  for (std::size_t c = 0; c < s.per_core_total.size(); ++c) {
    ordered_json core;
    core["core"] = s.per_core_total[c].core_id;
    core["energy_uj_per_inference"] = c < s.per_core_uj.size() ? s.per_core_uj[c] : 0.0;
    ordered_json counters;
    for (const CounterInfo& info : kCounterInfo) {
      counters[std::string(info.name)] = s.per_core_total[c][info.counter];
    }
    core["counters_total"] = counters;
    j["per_core"].push_back(core);
  }
  return j.dump(2) + "\n";
}

std::string RunSummarySvg(const RunSummary& s) {
  struct Bar {
    std::string label;
    double uj;
  };
  std::vector<Bar> bars = {{"synaptic ops", s.synaptic_ops_uj},
                           {"compartment updates", s.compartment_updates_uj},
                           {"spike routing", s.spike_routing_uj},
                           {"barrier", s.barrier_uj},
                           {"x86 host + channel", s.host_uj}};
  for (std::size_t c = 0; c < s.per_core_uj.size(); ++c) {
    bars.push_back({"core " + std::to_string(s.per_core_total[c].core_id), s.per_core_uj[c]});
  }
  double max_uj = 1e-9;
  for (const Bar& b : bars) max_uj = std::max(max_uj, b.uj);
  const int row_height = 22, left = 170, width = 420;
  const int height = 60 + row_height * static_cast<int>(bars.size()) + 20;
  std::string svg = "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" +
                    std::to_string(left + width + 120) + "\" height=\"" + std::to_string(height) +
                    "\" font-family=\"sans-serif\" font-size=\"12\">\n";
  svg += "<text x=\"10\" y=\"20\" font-size=\"14\">Energy per inference, uJ (chip: modelled, " +
         s.energy_profile + "; host: calibrated)</text>\n";
  svg += "<text x=\"10\" y=\"38\">" + std::to_string(s.inferences) +
         " inferences, T = " + std::to_string(s.timesteps) + ", reset " + s.reset_policy +
         "; per-core bars are chip " + "energy only</text>\n";
  int y = 52;
  for (std::size_t i = 0; i < bars.size(); ++i) {
    const Bar& b = bars[i];
    const int w = static_cast<int>(width * b.uj / max_uj);
    const char* color = i < 4 ? "#4a78b5" : (i == 4 ? "#c27c3a" : "#7a9e5a");
    svg += "<text x=\"10\" y=\"" + std::to_string(y + 15) + "\">" + b.label + "</text>\n";
    svg += "<rect x=\"" + std::to_string(left) + "\" y=\"" + std::to_string(y + 3) + "\" width=\"" +
           std::to_string(std::max(w, 1)) + "\" height=\"16\" fill=\"" + color + "\"/>\n";
    svg += "<text x=\"" + std::to_string(left + std::max(w, 1) + 6) + "\" y=\"" +
           std::to_string(y + 15) + "\">" + FormatFixed(b.uj, 3) + "</text>\n";
    y += row_height;
  }
  svg += "</svg>\n";
  return svg;
}

}  // namespace sddpg::runtime
