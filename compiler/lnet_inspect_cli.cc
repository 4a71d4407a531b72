#include "sddpg/compiler/lnet_inspect_cli.h"

#include <cstdio>
#include <string>

#include "sddpg/base/text_format.h"
#include "sddpg/compiler/program_summary.h"
#include "sddpg/formats/lnet.h"
#include "sddpg/loihi_model/chip.h"

namespace sddpg::compiler {
namespace {

using nlohmann::ordered_json;

std::string Percent(double used, double limit) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.1f%%", 100.0 * used / limit);
  return buffer;
}

std::string UsedOf(std::uint64_t used, std::uint64_t limit) {
  return std::to_string(used) + " (" + Percent(static_cast<double>(used), limit) + ")";
}

std::size_t OutputAxons(const lnet::CoreT& core) { return core.out_axons.size(); }

std::string Window(const lnet::StepWindow* w) {
  if (w == nullptr) return "none";
  return std::to_string(w->first()) + ".." + std::to_string(w->last());
}

ordered_json WindowJson(const lnet::StepWindow* w) {
  if (w == nullptr) return nullptr;
  return ordered_json{{"first", w->first()}, {"last", w->last()}};
}

const char* RoundingName(lnet::WeightRounding r) {
  return loihi::WeightRoundingName(ir::FromLnet(r));
}
const char* ScalingName(lnet::ScalingMode s) {
  return s == lnet::ScalingMode::PerNeuron ? "per-neuron" : "per-layer";
}

ordered_json ProgramJson(const ir::Program& program, const std::string& path) {
  ordered_json j;
  j["file"] = path;
  j["schema_version"] = program.schema_version;
  j["inputs"] = program.num_inputs;
  j["outputs"] = program.num_outputs;
  if (program.geometry) {
    j["geometry"] = {{"chips", program.geometry->num_chips},
                     {"tiles_x", program.geometry->tiles_x},
                     {"tiles_y", program.geometry->tiles_y},
                     {"cores_per_tile", program.geometry->cores_per_tile}};
  }
  j["layers"] = ordered_json::array();
  for (const auto& layer : program.layers) {
    j["layers"].push_back({{"name", layer->name},
                           {"inputs", layer->inputs},
                           {"outputs", layer->outputs},
                           {"scale", layer->scale},
                           {"vth_mant", layer->vth_mant},
                           {"weight_rounding", RoundingName(layer->weight_rounding)},
                           {"scaling", ScalingName(layer->scaling)},
                           {"decay_u", layer->decay_u},
                           {"decay_v", layer->decay_v},
                           {"effective_current_decay", layer->effective_current_decay},
                           {"effective_voltage_decay", layer->effective_voltage_decay},
                           {"weights_rounded_to_zero", layer->weights_rounded_to_zero},
                           {"values_clipped", layer->values_clipped},
                           {"max_abs_error", layer->max_abs_error},
                           {"mean_abs_error", layer->mean_abs_error}});
  }
  j["cores"] = ordered_json::array();
  for (const auto& core : program.cores) {
    const lnet::CoreLocation& loc = *core->location;
    j["cores"].push_back({{"id", core->id},
                          {"chip", loc.chip()},
                          {"tile_x", loc.tile_x()},
                          {"tile_y", loc.tile_y()},
                          {"core_in_tile", loc.core_in_tile()},
                          {"compartments", core->num_compartments},
                          {"input_axons", core->num_input_axons},
                          {"output_axons", OutputAxons(*core)},
                          {"synapses", core->synapses.size()},
                          {"synapse_bits", core->synapse_bits},
                          {"profiles", core->profiles.size()}});
  }
  if (program.schedule) {
    const auto& s = *program.schedule;
    ordered_json schedule = {{"timesteps", s.timesteps},
                             {"pipeline_depth", s.pipeline_depth},
                             {"epoch_length", s.epoch_length},
                             {"input_window", WindowJson(s.input_window.get())},
                             {"output_window", WindowJson(s.output_window.get())}};
    schedule["bias_trains"] = ordered_json::array();
    for (const auto& b : s.bias_trains) {
      schedule["bias_trains"].push_back({{"layer", b->layer},
                                         {"core", b->core},
                                         {"axon", b->axon},
                                         {"window", WindowJson(b->window.get())}});
    }
    schedule["resets"] = ordered_json::array();
    for (const auto& r : s.resets) {
      schedule["resets"].push_back({{"step", r->step},
                                    {"core", r->core},
                                    {"first_compartment", r->first_compartment},
                                    {"count", r->count}});
    }
    j["schedule"] = schedule;
  }
  if (program.provenance) {
    j["provenance"] = {{"source_files", program.provenance->source_files},
                       {"source_format", program.provenance->source_format},
                       {"conversions", program.provenance->conversions},
                       {"compiler", program.provenance->compiler},
                       {"compiler_options", program.provenance->compiler_options}};
  }
  return j;
}

}  // namespace

std::string ProgramSummaryJson(const ir::Program& program, const std::string& file) {
  return ProgramJson(program, file).dump(2) + "\n";
}

StatusOr<ordered_json> InspectProgramJson(const std::string& path) {
  ASSIGN_OR_RETURN(const ir::Program program, formats::ReadProgramFile(path));
  return ProgramJson(program, path);
}

Status PrintProgram(const std::string& path, std::ostream& out) {
  ASSIGN_OR_RETURN(const ir::Program program, formats::ReadProgramFile(path));
  const loihi::CoreLimits& limits = loihi::kCoreLimits;
  out << "program: " << path << " (lnet schema " << program.schema_version << ")\n";
  if (program.provenance) {
    out << "compiled from:";
    for (const auto& f : program.provenance->source_files) out << " " << f;
    out << " (" << program.provenance->source_format << ") by " << program.provenance->compiler
        << "\n";
  }
  out << "network: " << program.num_inputs << " inputs, " << program.num_outputs << " outputs, "
      << program.cores.size() << " cores on "
      << (program.geometry ? program.geometry->num_chips : 0) << " chip(s)\n\n";

  out << "layers (integer units per float unit = scale; thresholds are mantissas, vth = "
         "vth_mant * 64)\n";
  out << PadCell("layer", 8) << PadCell("shape", 12) << PadCell("scale", 12)
      << PadCell("vth_mant", 10) << PadCell("dU", 6) << PadCell("dV", 6) << PadCell("d_c eff", 10)
      << PadCell("d_v eff", 10) << PadCell("rounding", 10) << "scaling\n";
  for (const auto& layer : program.layers) {
    char scale[32], dc[32], dv[32];
    std::snprintf(scale, sizeof(scale), "%.4f", layer->scale);
    std::snprintf(dc, sizeof(dc), "%.6f", layer->effective_current_decay);
    std::snprintf(dv, sizeof(dv), "%.6f", layer->effective_voltage_decay);
    out << PadCell(layer->name, 8)
        << PadCell(std::to_string(layer->outputs) + " x " + std::to_string(layer->inputs), 12)
        << PadCell(scale, 12) << PadCell(std::to_string(layer->vth_mant), 10)
        << PadCell(std::to_string(layer->decay_u), 6) << PadCell(std::to_string(layer->decay_v), 6)
        << PadCell(dc, 10) << PadCell(dv, 10) << PadCell(RoundingName(layer->weight_rounding), 10)
        << ScalingName(layer->scaling) << "\n";
  }

  out << "\ncores (count and % of the per-core limit)\n";
  out << PadCell("core", 6) << PadCell("chip:x,y:c", 12) << PadCell("compartments", 16)
      << PadCell("input axons", 16) << PadCell("output axons", 16) << "synapse bits\n";
  std::uint64_t total_cx = 0, total_in = 0, total_out = 0, total_bits = 0;
  for (const auto& core : program.cores) {
    const lnet::CoreLocation& loc = *core->location;
    const std::string where = std::to_string(loc.chip()) + ":" + std::to_string(loc.tile_x()) +
                              "," + std::to_string(loc.tile_y()) + ":" +
                              std::to_string(loc.core_in_tile());
    out << PadCell(std::to_string(core->id), 6) << PadCell(where, 12)
        << PadCell(UsedOf(core->num_compartments, limits.compartments), 16)
        << PadCell(UsedOf(core->num_input_axons, limits.input_axons), 16)
        << PadCell(UsedOf(OutputAxons(*core), limits.output_axons), 16)
        << UsedOf(core->synapse_bits, limits.synapse_bits) << "\n";
    total_cx += core->num_compartments;
    total_in += core->num_input_axons;
    total_out += OutputAxons(*core);
    total_bits += core->synapse_bits;
  }
  out << PadCell("total", 18) << PadCell(std::to_string(total_cx), 16)
      << PadCell(std::to_string(total_in), 16) << PadCell(std::to_string(total_out), 16)
      << total_bits << "\n";

  if (program.schedule) {
    const auto& s = *program.schedule;
    out << "\nepoch schedule: T = " << s.timesteps << " timesteps, pipeline depth "
        << s.pipeline_depth << ", epoch " << s.epoch_length << " steps\n";
    out << "  host input spikes at steps " << Window(s.input_window.get()) << "\n";
    for (const auto& b : s.bias_trains) {
      out << "  bias spikes for layer " << b->layer << " at steps " << Window(b->window.get())
          << " (core " << b->core << ", axon " << b->axon << ")\n";
    }
    out << "  output spikes counted at steps " << Window(s.output_window.get()) << "\n";
    if (s.resets.empty()) {
      out << "  resets: none (state carries over between inferences)\n";
    } else {
      for (const auto& r : s.resets) {
        out << "  reset at end of step " << r->step << ": core " << r->core << " compartments "
            << r->first_compartment << ".." << (r->first_compartment + r->count - 1) << "\n";
      }
    }
  }
  return OkStatus();
}

}  // namespace sddpg::compiler
