// `sddpgc export-nir` and the --nir-dt / --nir-reset options of every command that reads NIR.
#ifndef SDDPG_FORMATS_EXPORT_NIR_CLI_H_
#define SDDPG_FORMATS_EXPORT_NIR_CLI_H_

#include <ostream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "sddpg/base/status.h"
#include "sddpg/formats/load_model.h"
#include "sddpg/formats/nir.h"
#include "sddpg/ir/san_model.h"

namespace sddpg::formats {

// --nir-dt and --nir-reset, shared by every command that reads NIR (sddpgc
// compile, verify, inspect, export-nir; loihi-emu reference).
struct NirCliArgs {
  double dt_s = formats::kDefaultNirDtSeconds;
  std::string reset = "zero";
  CLI::Option* dt_option = nullptr;     // set by AddNirOptions; counts an explicit --nir-dt
  CLI::Option* reset_option = nullptr;  // set by AddNirOptions; counts an explicit --nir-reset
  // The import options for T = `timesteps`; InvalidArgument for a bad --nir-reset.
  StatusOr<formats::NirImportOptions> ImportOptions(int timesteps) const;
};
void AddNirOptions(CLI::App* command, NirCliArgs* args);
// Prints the import's warnings (provenance conversions that start with
// "warning: ", e.g. an explicit --nir-reset that overrides the file) to stderr.
void PrintNirImportWarnings(const ir::SanModel& model);

struct ExportNirArgs {
  std::vector<std::string> inputs;  // WEIGHTS.p BIAS.p, MODEL.pt or MODEL.nir
  std::string output;
  std::string format;  // "" detects from content
  int timesteps = 5;
  NirCliArgs nir;
  bool quiet = false;
};

// Registers `export-nir` on `app`; the returned subcommand's parsed() says
// whether to run RunExportNirCommand.
CLI::App* AddExportNirCommand(CLI::App& app, ExportNirArgs* args);

// Loads the checkpoint as a spiking actor (a NIR file with `args.nir`),
// writes it as NIR, prints one line to `out`. On error nothing is written.
Status RunExportNir(const ExportNirArgs& args, std::ostream& out);
// RunExportNir with the error printed to stderr; the process exit code.
int RunExportNirCommand(const ExportNirArgs& args);

}  // namespace sddpg::formats

#endif  // SDDPG_FORMATS_EXPORT_NIR_CLI_H_
