#include "sddpg/converter/convert_cli.h"

#include <iostream>
#include <sstream>
#include <variant>

#include <nlohmann/json.hpp>

#include "sddpg/base/file_util.h"
#include "sddpg/formats/checkpoint.h"
#include "sddpg/formats/lnet.h"
#include "sddpg/formats/traces.h"

namespace sddpg::converter {
namespace {

StatusOr<std::vector<double>> ParseGrid(const std::string& text) {
  std::vector<double> grid;
  if (text.empty()) return grid;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) {
    std::size_t used = 0;
    double value = 0;
    try {
      value = std::stod(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != item.size() || !(value > 0)) {
      return InvalidArgumentError("--thresholds: \"" + item.substr(0, 32) +
                                  "\" is not a number > 0");
    }
    grid.push_back(value);
  }
  return grid;
}

Status RunConvert(const ConvertArgs& args) {
  ASSIGN_OR_RETURN(const formats::ActorModel actor, formats::LoadActorCheckpoint({args.input}));
  const auto* ann = std::get_if<ir::AnnModel>(&actor);
  if (ann == nullptr) {
    return InvalidArgumentError(args.input +
                                " holds a spiking actor already; compile it with sddpgc compile");
  }
  ASSIGN_OR_RETURN(const ir::StatesTrace states,
                   formats::ReadStatesCsv(args.states_path, ann->num_inputs));
  converter::ConvertOptions options = args.convert;
  options.normalization = args.normalization == "percentile" ? converter::Normalization::kPercentile
                                                             : converter::Normalization::kMax;
  options.objective = args.objective == "action" ? converter::Objective::kActionError
                                                 : converter::Objective::kSteering;
  ASSIGN_OR_RETURN(options.threshold_grid, ParseGrid(args.thresholds));
  ASSIGN_OR_RETURN(options.output_threshold_grid, ParseGrid(args.output_thresholds));
  auto converted = converter::ConvertAnnToSan(*ann, states, options);
  if (!converted.ok()) return converted.status().WithContext(args.input);
  compiler::CompileOptions compile = args.compile;
  compile.timesteps = options.timesteps;
  auto compiled = compiler::Compile(converted->model, compile);
  if (!compiled.ok()) return compiled.status().WithContext(args.input + " (converted)");
  ASSIGN_OR_RETURN(const std::vector<std::uint8_t> bytes,
                   formats::SerializeProgram(compiled->program));
  std::string report_json;
  if (!args.report_path.empty()) {
    nlohmann::ordered_json j =
        nlohmann::ordered_json::parse(compiler::CompileReportJson(compiled->report));
    const converter::ConversionReport& r = converted->report;
    nlohmann::ordered_json grid = nlohmann::ordered_json::array();
    for (const auto& g : r.grid) {
      grid.push_back({{"threshold", g.threshold},
                      {"output_threshold", g.output_threshold},
                      {"mean_action_error", g.mean_action_error},
                      {"steering_error", g.steering_error}});
    }
    j["conversion"] = {{"normalization", r.normalization},
                       {"calibration_states", r.calibration_states},
                       {"layer_scales", r.layer_scales},
                       {"sigmoid_fold_error", r.sigmoid_fold_error},
                       {"threshold_grid", grid},
                       {"chosen_threshold", r.chosen_threshold},
                       {"chosen_output_threshold", r.chosen_output_threshold},
                       {"objective", r.objective},
                       {"mean_action_error", r.mean_action_error},
                       {"steering_error", r.steering_error}};
    report_json = j.dump(2) + "\n";
  }
  RETURN_IF_ERROR(WriteFileAtomically(args.output, bytes));
  if (!args.report_path.empty()) {
    if (Status s = WriteFileAtomically(args.report_path, report_json); !s.ok()) {
      std::remove(args.output.c_str());
      return s;
    }
  }
  if (!args.quiet) {
    std::cout << converter::FormatConversionReport(converted->report, options.timesteps) << "\n"
              << compiler::FormatCompileReport(compiled->report) << "wrote " << args.output << " ("
              << bytes.size() << " bytes)\n";
  }
  return OkStatus();
}

}  // namespace

CLI::App* AddConvertCommand(CLI::App& app, ConvertArgs* args) {
  CLI::App* c = app.add_subcommand(
      "convert",
      "Convert a ReLU actor with rate inputs and a sigmoid output (ddpg_poisson.pt) into a SAN "
      "by data-based weight normalisation (Diehl 2015; or a percentile, Rueckauer 2017), IF "
      "neurons, the sigmoid folded into a hard sigmoid, and a threshold grid search against the "
      "ANN on the calibration states; then compile it like sddpgc compile.");
  c->add_option("model", args->input, "The ANN (.pt)")->required()->check(CLI::ExistingFile);
  c->add_option("--states", args->states_path,
                "Calibration states (STATES.csv, p0..: the ANN's rate inputs in [0,1])")
      ->required()
      ->check(CLI::ExistingFile);
  c->add_option("-o,--output", args->output, "The program to write (.lnet)")->required();
  c->add_option("--timesteps", args->convert.timesteps, "T, timesteps per inference")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  c->add_option("--normalization", args->normalization,
                "max: each layer's largest activation; percentile: --percentile of them")
      ->check(CLI::IsMember({"max", "percentile"}))
      ->capture_default_str();
  c->add_option("--percentile", args->convert.percentile, "For --normalization percentile")
      ->check(CLI::Range(0.001, 100.0))
      ->capture_default_str();
  c->add_option("--thresholds", args->thresholds,
                "Comma-separated hidden-layer thresholds to search, in normalised units "
                "(default 0.4,0.6,...,2.0)");
  c->add_option("--output-thresholds", args->output_thresholds,
                "Comma-separated output-layer thresholds to search (default 0.1,0.2,...,1.0)");
  c->add_option("--objective", args->objective,
                "What the grid search minimises: steering (|d(right-left)| + |d(right+left)|/4, "
                "the default) or action (mean |d action|)")
      ->check(CLI::IsMember({"steering", "action"}))
      ->capture_default_str();
  c->add_option("--calibration-limit", args->convert.calibration_limit,
                "Use the first N states (0: all)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  c->add_option("--current-decay", args->convert.current_decay,
                "d_c of the converted neurons (fraction of the current kept per step)")
      ->check(CLI::Range(0.0, 0.999))
      ->capture_default_str();
  c->add_option("--voltage-decay", args->convert.voltage_decay,
                "d_v of the converted neurons (1: integrate-and-fire)")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  c->add_option("--seed", args->convert.seed, "Poisson seed of the grid search")
      ->capture_default_str();
  c->add_option("--report", args->report_path,
                "Also write the compile report with a \"conversion\" section as JSON");
  c->add_flag("-q,--quiet", args->quiet, "Print nothing on success");
  return c;
}

int RunConvertCommand(const ConvertArgs& args) {
  const Status status = RunConvert(args);
  if (!status.ok()) {
    std::cerr << "sddpgc convert: error: " << status.message() << "\n";
    return 1;
  }
  return 0;
}

}  // namespace sddpg::converter
