// sddpgc: the SDDPG-to-Loihi compiler's command line.
#include <iostream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "inspect.h"

int main(int argc, char** argv) {
  CLI::App app{
      "sddpgc: compiles a trained spiking actor network (SDDPG pickles, PyTorch .pt) into a\n"
      "Loihi-style program of cores, axons and synapses (.lnet), and inspects both."};
  app.require_subcommand(1);
  app.set_version_flag("--version", "sddpgc 0.1.0 (lnet schema 1)");

  sddpg::compiler::InspectOptions inspect_options;
  std::vector<std::string> inspect_paths;
  CLI::App* inspect = app.add_subcommand(
      "inspect",
      "Print what a checkpoint (WEIGHTS.p BIAS.p pair, or MODEL.pt) or a compiled NET.lnet "
      "holds: per layer its shape, weight and bias ranges (float units, read from the file) "
      "and T; for a program its cores, resources and schedule.");
  inspect->add_option("files", inspect_paths, "Checkpoint file(s) or .lnet program(s)")
      ->required()
      ->check(CLI::ExistingFile);
  inspect->add_flag("--json", inspect_options.json, "Print JSON instead of tables");
  inspect->add_option("--timesteps", inspect_options.timesteps,
                      "T to assume for a checkpoint that does not record it")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  inspect->add_option("--format", inspect_options.format,
                      "Override content detection: sddpg, torch, nir or lnet")
      ->check(CLI::IsMember({"sddpg", "torch", "nir", "lnet"}));

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }

  if (inspect->parsed()) {
    const sddpg::Status status =
        sddpg::compiler::RunInspect(inspect_paths, inspect_options, std::cout);
    if (!status.ok()) {
      std::cerr << "sddpgc inspect: error: " << status.message() << "\n";
      return 1;
    }
  }
  return 0;
}
