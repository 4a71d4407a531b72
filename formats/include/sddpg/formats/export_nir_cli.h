// `sddpgc export-nir` and the --nir-dt option of the commands that read NIR.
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

struct ExportNirArgs {
  std::vector<std::string> inputs;  // WEIGHTS.p BIAS.p, MODEL.pt or MODEL.nir
  std::string output;
  std::string format;  // "" detects from content
  int timesteps = 5;
  double nir_dt_s = formats::kDefaultNirDtSeconds;
  bool quiet = false;
};

// Adds --nir-dt (seconds, > 0) bound to `dt_s` to `command`.
CLI::Option* AddNirDtOption(CLI::App* command, double* dt_s);

// Registers `export-nir` on `app`; the returned subcommand's parsed() says
// whether to run RunExportNirCommand.
CLI::App* AddExportNirCommand(CLI::App& app, ExportNirArgs* args);

// Loads the checkpoint as a spiking actor (a NIR file with `args.nir_dt_s`),
// writes it as NIR, prints one line to `out`. On error nothing is written.
Status RunExportNir(const ExportNirArgs& args, std::ostream& out);
// RunExportNir with the error printed to stderr; the process exit code.
int RunExportNirCommand(const ExportNirArgs& args);

}  // namespace sddpg::formats

#endif  // SDDPG_FORMATS_EXPORT_NIR_CLI_H_
