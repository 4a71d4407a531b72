// `loihi-emu synthetic`: writes a synthetic program of whole chips (the
// generator of synthetic_program.h) for scaling runs and benchmarks.
#ifndef SDDPG_RUNTIME_SYNTHETIC_CLI_H_
#define SDDPG_RUNTIME_SYNTHETIC_CLI_H_

#include <string>

#include <CLI/CLI.hpp>

#include "sddpg/base/status.h"
#include "sddpg/runtime/synthetic_program.h"

namespace sddpg::runtime {

struct SyntheticArgs {
  std::string output;
  MultiChipShape shape;
  bool quiet = false;
};

CLI::App* AddSyntheticCommand(CLI::App& app, SyntheticArgs* args);
Status RunSynthetic(const SyntheticArgs& args);

}  // namespace sddpg::runtime

#endif  // SDDPG_RUNTIME_SYNTHETIC_CLI_H_
