// `sddpgc convert`: a ReLU actor (ddpg_poisson.pt) -> an equivalent SAN by
// DNN-to-SNN conversion (converter/convert.h), then the normal compile path.
#ifndef SDDPG_CONVERTER_CONVERT_CLI_H_
#define SDDPG_CONVERTER_CONVERT_CLI_H_

#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "sddpg/compiler/compile.h"
#include "sddpg/converter/convert.h"

namespace sddpg::converter {

struct ConvertArgs {
  std::string input;  // MODEL.pt
  std::string states_path;
  std::string output;
  std::string report_path;
  std::string normalization = "max";
  std::string objective = "steering";
  std::string thresholds;         // comma-separated hidden grid, "" = default
  std::string output_thresholds;  // comma-separated output grid, "" = default
  converter::ConvertOptions convert;
  compiler::CompileOptions compile;
  bool quiet = false;
};

// Registers `convert` on `app`; run RunConvertCommand when it was parsed.
CLI::App* AddConvertCommand(CLI::App& app, ConvertArgs* args);
// The process exit code (errors printed to stderr; no output file then).
int RunConvertCommand(const ConvertArgs& args);

}  // namespace sddpg::converter

#endif  // SDDPG_CONVERTER_CONVERT_CLI_H_
