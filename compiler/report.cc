#include <cstdio>
#include <string>

#include <nlohmann/json.hpp>

#include "sddpg/base/text_format.h"
#include "sddpg/compiler/compile.h"
#include "sddpg/loihi_model/chip.h"

namespace sddpg::compiler {
namespace {

std::string Format(const char* format, double value) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), format, value);
  return buffer;
}

std::string UsedOf(std::uint64_t used, std::uint64_t limit) {
  return std::to_string(used) + " (" + Format("%.1f%%", 100.0 * used / limit) + ")";
}

}  // namespace

std::string FormatCompileReport(const CompileReport& r) {
  const loihi::CoreLimits& lim = loihi::kCoreLimits;
  std::string out;
  out += "compiled " + r.source + "\n";
  out += "placement " + std::string(PlacementName(r.options.placement)) + ": " +
         std::to_string(r.cores.size()) + " cores on " + std::to_string(r.chips) +
         " chip(s); epoch " + std::to_string(r.epoch_length) + " steps = T " +
         std::to_string(r.options.timesteps) + " + pipeline depth " +
         std::to_string(r.pipeline_depth) + "\n\n";

  out += "quantization (" + std::string(ScalingName(r.options.scaling)) + ", " +
         std::string(loihi::WeightRoundingName(r.options.weight_rounding)) + ", " +
         std::string(SignHandlingName(r.options.sign_handling)) +
         " sign groups); errors are |w_int/scale - w| in float units\n";
  out += PadCell("layer", 8) + PadCell("shape", 11) + PadCell("scale", 10) +
         PadCell("vth_mant", 9) + PadCell("dU/dV", 10) + PadCell("d_c,d_v kept", 17) +
         PadCell("zeroed", 8) + PadCell("clipped", 8) + PadCell("max err", 10) +
         PadCell("mean err", 10) + "cores\n";
  for (const ir::LayerReport& l : r.layers) {
    out += PadCell(l.name, 8) +
           PadCell(std::to_string(l.outputs) + "x" + std::to_string(l.inputs), 11) +
           PadCell(Format("%.4f", l.scale), 10) +
           PadCell(std::to_string(l.vth_mant) +
                       (l.distinct_thresholds > 1 ? "+" + std::to_string(l.distinct_thresholds - 1)
                                                  : ""),
                   9) +
           PadCell(std::to_string(l.decay_u) + "/" + std::to_string(l.decay_v), 10) +
           PadCell(Format("%.6f", l.effective_current_decay) + "," +
                       Format("%.4f", l.effective_voltage_decay),
                   17) +
           PadCell(std::to_string(l.weights_rounded_to_zero), 8) +
           PadCell(std::to_string(l.values_clipped), 8) +
           PadCell(Format("%.2e", l.max_abs_error), 10) +
           PadCell(Format("%.2e", l.mean_abs_error), 10) + std::to_string(l.cores) + "\n";
  }
  if (r.options.scaling == Scaling::kPerNeuron) {
    out +=
        "(per-neuron: scale and vth_mant are the smallest group's; +N counts the other "
        "thresholds)\n";
  }

  out += "\ncores (count and % of the per-core limit)\n";
  out += PadCell("core", 5) + PadCell("chip:x,y:c", 11) + PadCell("compartments", 14) +
         PadCell("input axons", 14) + PadCell("output axons", 14) + PadCell("synapse bits", 18) +
         "holds\n";
  std::uint64_t cx = 0, in = 0, outx = 0, bits = 0, syn = 0;
  for (const CoreReport& c : r.cores) {
    out += PadCell(std::to_string(c.id), 5) +
           PadCell(std::to_string(c.chip) + ":" + std::to_string(c.tile_x) + "," +
                       std::to_string(c.tile_y) + ":" + std::to_string(c.core_in_tile),
                   11) +
           PadCell(UsedOf(c.compartments, lim.compartments), 14) +
           PadCell(UsedOf(c.input_axons, lim.input_axons), 14) +
           PadCell(UsedOf(c.output_axons, lim.output_axons), 14) +
           PadCell(UsedOf(c.synapse_bits, lim.synapse_bits), 18) + c.contents + "\n";
    cx += c.compartments;
    in += c.input_axons;
    outx += c.output_axons;
    bits += c.synapse_bits;
    syn += c.synapses;
  }
  out += PadCell("total", 16) + PadCell(std::to_string(cx), 14) + PadCell(std::to_string(in), 14) +
         PadCell(std::to_string(outx), 14) + PadCell(std::to_string(bits), 18) +
         std::to_string(syn) + " synapses stored\n";
  for (const CoreReport& c : r.cores) {
    if (c.delays.delay_bits == 0) continue;
    out += "synaptic delays on core " + std::to_string(c.id) + ": max " +
           std::to_string(c.delays.max_delay) + " steps (" +
           std::to_string(c.delays.max_delay + 1) + " dendritic ring slots), " +
           std::to_string(c.delays.delay_bits) + " delay bits per entry, " +
           std::to_string(c.delays.delayed_synapses) + " delayed synapses, " +
           std::to_string(c.delays.memory_bits) +
           " synapse bits for the delays (modelled, nengo-loihi bits_per_axon)\n";
  }
  if (!r.conv_layers.empty()) {
    out += "\nconvolutions (--conv " + std::string(ConvLoweringName(r.options.conv)) +
           "): synapse memory as stored against the same layer as discrete lists "
           "(dense-folded), modelled with nengo-loihi's bits_per_axon\n";
    out += PadCell("layer", 10) + PadCell("atoms x pos", 13) + PadCell("stored as", 18) +
           PadCell("synapse bits", 14) + PadCell("discrete bits", 15) + PadCell("ratio", 8) +
           "axons (pop / discrete)\n";
    for (const ConvLayerReport& c : r.conv_layers) {
      out +=
          PadCell(c.name, 10) +
          PadCell(std::to_string(c.atoms) + "x" + std::to_string(c.positions), 13) +
          PadCell(c.shared ? std::to_string(c.tables) + " shared tables" : "discrete lists", 18) +
          PadCell(std::to_string(c.synapse_bits), 14) +
          PadCell(std::to_string(c.discrete_bits), 15) +
          PadCell(c.synapse_bits == 0 ? "-"
                                      : Format("%.1f", static_cast<double>(c.discrete_bits) /
                                                           static_cast<double>(c.synapse_bits)) +
                                            "x",
                  8) +
          (c.shared ? std::to_string(c.population_axons) + " pop32 (2 slots) / " +
                          std::to_string(c.discrete_axons)
                    : "- / " + std::to_string(c.discrete_axons)) +
          (c.reason.empty() ? "" : "  (discrete: " + c.reason + ")") + "\n";
    }
  }
  for (const std::string& w : r.warnings) out += "warning: " + w + "\n";
  return out;
}

std::string CompileReportJson(const CompileReport& r) {
  using nlohmann::ordered_json;
  const loihi::CoreLimits& lim = loihi::kCoreLimits;
  ordered_json j;
  j["source"] = r.source;
  j["options"] = {{"timesteps", r.options.timesteps},
                  {"weight_rounding", loihi::WeightRoundingName(r.options.weight_rounding)},
                  {"scaling", ScalingName(r.options.scaling)},
                  {"threshold_profiles", r.options.threshold_profiles},
                  {"sign_mode", SignHandlingName(r.options.sign_handling)},
                  {"reference_decays", r.options.reference_decays},
                  {"placement", PlacementName(r.options.placement)},
                  {"chips", r.options.max_chips}};
  j["chips"] = r.chips;
  j["epoch_length_steps"] = r.epoch_length;
  j["pipeline_depth_steps"] = r.pipeline_depth;
  j["limits"] = {{"compartments", lim.compartments},
                 {"input_axons", lim.input_axons},
                 {"output_axons", lim.output_axons},
                 {"synapse_bits", lim.synapse_bits},
                 {"source", "spec/LOIHI.md (nengo-loihi limits)"}};
  j["layers"] = ordered_json::array();
  for (const ir::LayerReport& l : r.layers) {
    j["layers"].push_back({{"name", l.name},
                           {"inputs", l.inputs},
                           {"outputs", l.outputs},
                           {"scale", l.scale},
                           {"vth_mant", l.vth_mant},
                           {"distinct_thresholds", l.distinct_thresholds},
                           {"decay_u", l.decay_u},
                           {"decay_v", l.decay_v},
                           {"effective_current_decay", l.effective_current_decay},
                           {"effective_voltage_decay", l.effective_voltage_decay},
                           {"weights_rounded_to_zero", l.weights_rounded_to_zero},
                           {"values_clipped", l.values_clipped},
                           {"max_abs_error_float_units", l.max_abs_error},
                           {"mean_abs_error_float_units", l.mean_abs_error},
                           {"worst_case_q", l.worst_case_q},
                           {"cores", l.cores}});
  }
  j["cores"] = ordered_json::array();
  for (const CoreReport& c : r.cores) {
    j["cores"].push_back({{"id", c.id},
                          {"chip", c.chip},
                          {"tile_x", c.tile_x},
                          {"tile_y", c.tile_y},
                          {"core_in_tile", c.core_in_tile},
                          {"holds", c.contents},
                          {"compartments", c.compartments},
                          {"input_axons", c.input_axons},
                          {"output_axons", c.output_axons},
                          {"synapses", c.synapses},
                          {"synapse_bits", c.synapse_bits},
                          {"profiles", c.profiles}});
    if (c.delays.delay_bits > 0) {
      j["cores"].back()["max_delay_steps"] = c.delays.max_delay;
      j["cores"].back()["delay_bits"] = c.delays.delay_bits;
      j["cores"].back()["delayed_synapses"] = c.delays.delayed_synapses;
      j["cores"].back()["delay_memory_bits"] = c.delays.memory_bits;
    }
  }
  if (!r.conv_layers.empty()) {
    j["convolutions"] = ordered_json::array();
    for (const ConvLayerReport& c : r.conv_layers) {
      j["convolutions"].push_back({{"name", c.name},
                                   {"conv", ConvLoweringName(r.options.conv)},
                                   {"atoms", c.atoms},
                                   {"positions", c.positions},
                                   {"shared", c.shared},
                                   {"reason_discrete", c.reason},
                                   {"tables", c.tables},
                                   {"population_axons", c.population_axons},
                                   {"table_entries", c.table_entries},
                                   {"synapse_bits", c.synapse_bits},
                                   {"discrete_equivalent_synapse_bits", c.discrete_bits},
                                   {"discrete_equivalent_input_axons", c.discrete_axons},
                                   {"bits_unit", "bits, modelled (nengo-loihi bits_per_axon)"}});
    }
  }
  j["warnings"] = r.warnings;
  return j.dump(2) + "\n";
}

}  // namespace sddpg::compiler
