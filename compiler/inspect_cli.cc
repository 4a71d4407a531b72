#include "sddpg/compiler/inspect_cli.h"

#include <algorithm>
#include <cstdio>
#include <limits>
#include <string>
#include <variant>

#include <nlohmann/json.hpp>

#include "sddpg/base/text_format.h"
#include "sddpg/compiler/lnet_inspect_cli.h"
#include "sddpg/formats/checkpoint.h"

namespace sddpg::compiler {
namespace {

using nlohmann::ordered_json;

struct Range {
  float min = std::numeric_limits<float>::infinity();
  float max = -std::numeric_limits<float>::infinity();
};

Range RangeOf(const std::vector<float>& values) {
  Range r;
  for (float v : values) {
    r.min = std::min(r.min, v);
    r.max = std::max(r.max, v);
  }
  return r;
}

template <typename Model>
ordered_json CommonJson(const Model& model) {
  ordered_json j;
  j["sources"] = model.provenance.source_files;
  j["format"] = model.provenance.format;
  j["shape"] = model.ShapeString();
  j["inputs"] = model.num_inputs;
  j["outputs"] = model.num_outputs();
  j["conversions"] = model.provenance.conversions;
  return j;
}

ordered_json LayerJson(const ir::DenseLayer& dense) {
  const Range w = RangeOf(dense.weights);
  const Range b = RangeOf(dense.bias);
  ordered_json j;
  j["name"] = dense.name;
  j["outputs"] = dense.outputs;
  j["inputs"] = dense.inputs;
  j["weight_min"] = w.min;
  j["weight_max"] = w.max;
  j["bias_min"] = b.min;
  j["bias_max"] = b.max;
  return j;
}

void PrintLayerRow(const ir::DenseLayer& dense, std::size_t index, const std::string& extra,
                   std::ostream& out) {
  const Range w = RangeOf(dense.weights);
  const Range b = RangeOf(dense.bias);
  out << PadCell(std::to_string(index), 7) << PadCell(dense.name, 8)
      << PadCell(std::to_string(dense.outputs) + " x " + std::to_string(dense.inputs), 12)
      << PadCell(FormatFixed(w.min, 6), 12) << PadCell(FormatFixed(w.max, 6), 12)
      << PadCell(FormatFixed(b.min, 6), 12) << PadCell(FormatFixed(b.max, 6), 12) << extra << "\n";
}

ordered_json SanJson(const ir::SanModel& model, bool timesteps_assumed) {
  ordered_json j = CommonJson(model);
  j["kind"] = "spiking-actor";
  j["timesteps"] = model.timesteps;
  j["timesteps_source"] =
      timesteps_assumed ? "assumed (--timesteps; not stored in the file)" : "read from the file";
  j["layers"] = ordered_json::array();
  for (const ir::SanLayer& layer : model.layers) {
    ordered_json l = LayerJson(layer.dense);
    l["threshold"] = layer.neuron.threshold;
    l["current_decay"] = layer.neuron.current_decay;
    l["voltage_decay"] = layer.neuron.voltage_decay;
    if (layer.neuron.readout) l["readout"] = true;  // LI / CubaLI: output is v, no threshold
    j["layers"].push_back(l);
  }
  return j;
}

ordered_json AnnJson(const ir::AnnModel& model) {
  ordered_json j = CommonJson(model);
  j["kind"] = "ann-actor";
  j["layers"] = ordered_json::array();
  for (const ir::AnnLayer& layer : model.layers) {
    ordered_json l = LayerJson(layer.dense);
    l["activation"] = ir::ActivationName(layer.activation);
    j["layers"].push_back(l);
  }
  return j;
}

void PrintSan(const ir::SanModel& model, bool timesteps_assumed, std::ostream& out) {
  out << "spiking actor network " << model.ShapeString() << ", T = " << model.timesteps
      << (timesteps_assumed ? " timesteps (assumed: the file does not record T; set --timesteps)"
                            : " timesteps")
      << "\n";
  out << PadCell("layer", 7) << PadCell("name", 8) << PadCell("out x in", 12)
      << PadCell("weight min", 12) << PadCell("weight max", 12) << PadCell("bias min", 12)
      << PadCell("bias max", 12) << "V_th  d_c   d_v\n";
  for (std::size_t k = 0; k < model.layers.size(); ++k) {
    const ir::LifParams& n = model.layers[k].neuron;
    PrintLayerRow(
        model.layers[k].dense, k,
        (n.readout ? std::string("none (read-out: output is v)") : FormatFixed(n.threshold, 3)) +
            " " + FormatFixed(n.current_decay, 3) + " " + FormatFixed(n.voltage_decay, 3),
        out);
  }
}

void PrintAnn(const ir::AnnModel& model, std::ostream& out) {
  out << "deep (non-spiking) actor network " << model.ShapeString() << "\n";
  out << PadCell("layer", 7) << PadCell("name", 8) << PadCell("out x in", 12)
      << PadCell("weight min", 12) << PadCell("weight max", 12) << PadCell("bias min", 12)
      << PadCell("bias max", 12) << "activation\n";
  for (std::size_t k = 0; k < model.layers.size(); ++k) {
    PrintLayerRow(model.layers[k].dense, k,
                  std::string(ir::ActivationName(model.layers[k].activation)), out);
  }
}

template <typename Model>
void PrintHeader(const Model& model, std::ostream& out) {
  out << "checkpoint: ";
  for (std::size_t i = 0; i < model.provenance.source_files.size(); ++i) {
    out << (i ? " + " : "") << model.provenance.source_files[i];
  }
  out << " (" << model.provenance.format << ")\n";
  for (const std::string& c : model.provenance.conversions) out << "  conversion: " << c << "\n";
}

}  // namespace

Status RunInspect(const std::vector<std::string>& paths, const InspectOptions& options,
                  std::ostream& out) {
  formats::FileFormat forced = formats::FileFormat::kUnknown;
  if (!options.format.empty()) {
    ASSIGN_OR_RETURN(forced, formats::ParseFileFormatName(options.format));
  }
  ordered_json all = ordered_json::array();
  std::size_t i = 0;
  bool first_block = true;
  while (i < paths.size()) {
    formats::FileFormat format = forced;
    if (format == formats::FileFormat::kUnknown) {
      ASSIGN_OR_RETURN(format, formats::DetectFileFormat(paths[i]));
    }
    if (!options.json && !first_block) out << "\n";
    first_block = false;
    if (format == formats::FileFormat::kLnet) {
      if (options.json) {
        ASSIGN_OR_RETURN(ordered_json j, InspectProgramJson(paths[i]));
        all.push_back(std::move(j));
      } else {
        RETURN_IF_ERROR(PrintProgram(paths[i], out));
      }
      ++i;
      continue;
    }
    std::vector<std::string> group = {paths[i]};
    if (format == formats::FileFormat::kPickle) {
      if (i + 1 >= paths.size()) {
        return InvalidArgumentError(paths[i] +
                                    ": an SDDPG checkpoint is a pair of pickles; give "
                                    "WEIGHTS.p BIAS.p together");
      }
      group.push_back(paths[i + 1]);
    }
    i += group.size();
    formats::CheckpointOptions checkpoint_options;
    checkpoint_options.timesteps = options.timesteps;
    checkpoint_options.format = format;
    checkpoint_options.nir = options.nir;
    ASSIGN_OR_RETURN(const formats::ActorModel model,
                     formats::LoadActorCheckpoint(group, checkpoint_options));
    // Neither the SDDPG pickles nor a state_dict stores T.
    const bool timesteps_assumed = true;
    if (const auto* san = std::get_if<ir::SanModel>(&model)) {
      if (options.json) {
        all.push_back(SanJson(*san, timesteps_assumed));
      } else {
        PrintHeader(*san, out);
        PrintSan(*san, timesteps_assumed, out);
      }
    } else {
      const auto& ann = std::get<ir::AnnModel>(model);
      if (options.json) {
        all.push_back(AnnJson(ann));
      } else {
        PrintHeader(ann, out);
        PrintAnn(ann, out);
      }
    }
    if (!options.json) out << "(weights and biases in float units, as stored in the file)\n";
  }
  if (options.json) out << (all.size() == 1 ? all[0] : all).dump(2) << "\n";
  return OkStatus();
}

}  // namespace sddpg::compiler
