#include "sddpg/formats/export_nir_cli.h"

#include <cstdio>
#include <iostream>
#include <variant>

#include "sddpg/formats/load_model.h"

namespace sddpg::formats {

void AddNirOptions(CLI::App* command, NirCliArgs* args) {
  args->dt_option =
      command
          ->add_option("--nir-dt", args->dt_s,
                       "Time step in seconds that maps NIR's continuous time constants to "
                       "per-step decays (d = 1 - dt/tau). A graph's /node/metadata/dt is used "
                       "when present and this option is not given; else this default (snnTorch "
                       "and the NIR paper's graphs use 1e-4).")
          ->check(CLI::PositiveNumber)
          ->capture_default_str();
  args->reset_option =
      command
          ->add_option("--nir-reset", args->reset,
                       "How the NIR graph's neurons reset after a spike, which NIR files do not "
                       "record: zero (NIR's v = v_reset = 0, the chip's reset) or subtract "
                       "(snnTorch's default v -= v_threshold: verify and loihi-emu reference "
                       "compute it; compile and export-nir refuse it, a Loihi 1 compartment "
                       "resets v to 0). Recorded in the program's provenance. Without this option "
                       "a neuron whose file records reset_mechanism = 'subtract' (node or its "
                       "metadata) is read as subtract; with it the option wins (a warning says so "
                       "when they disagree).")
          ->check(CLI::IsMember({"zero", "subtract"}))
          ->capture_default_str();
}

StatusOr<formats::NirImportOptions> NirCliArgs::ImportOptions(int timesteps) const {
  formats::NirImportOptions nir;
  nir.dt_s = dt_s;
  nir.dt_explicit = dt_option != nullptr && dt_option->count() > 0;
  nir.timesteps = timesteps;
  ASSIGN_OR_RETURN(nir.reset, formats::ParseNirReset(reset));
  nir.reset_explicit = reset_option != nullptr && reset_option->count() > 0;
  return nir;
}

void PrintNirImportWarnings(const ir::SanModel& model) {
  for (const std::string& c : model.provenance.conversions) {
    if (c.rfind("warning: ", 0) == 0) std::cerr << c << "\n";
  }
}

CLI::App* AddExportNirCommand(CLI::App& app, ExportNirArgs* args) {
  CLI::App* command = app.add_subcommand(
      "export-nir",
      "Write a spiking actor (WEIGHTS.p BIAS.p, MODEL.pt or MODEL.nir) as a NIR graph in "
      "snnTorch's layout (Affine + CubaLIF per layer, r = tau_mem/dt, w_in = tau_syn/dt), "
      "which snnTorch, Norse, Sinabs, Rockpool and other NIR readers load. See docs/NIR.md.");
  command->add_option("checkpoint", args->inputs, "WEIGHTS.p BIAS.p, MODEL.pt or MODEL.nir")
      ->required()
      ->check(CLI::ExistingFile);
  command->add_option("-o,--output", args->output, "The NIR file to write (.nir)")->required();
  command->add_option("--format", args->format, "Override content detection: sddpg, torch or nir")
      ->check(CLI::IsMember({"sddpg", "torch", "nir"}));
  command
      ->add_option("--timesteps", args->timesteps,
                   "T, recorded in the file's metadata (NIR itself has no T)")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  AddNirOptions(command, &args->nir);
  command->add_flag("-q,--quiet", args->quiet, "Print nothing on success");
  return command;
}

Status RunExportNir(const ExportNirArgs& args, std::ostream& out) {
  ASSIGN_OR_RETURN(const NirImportOptions nir, args.nir.ImportOptions(args.timesteps));
  ASSIGN_OR_RETURN(const ir::SanModel model,
                   LoadSpikingModel(args.inputs, args.format, args.timesteps, nir));
  formats::NirExportOptions options;
  options.dt_s = args.nir.dt_s;
  Status written = formats::WriteNirModel(model, args.output, options);
  if (!written.ok()) return written.WithContext(args.output);
  if (!args.quiet) {
    int recurrent = 0;
    for (const auto& layer : model.layers) recurrent += layer.recurrent.has_value() ? 1 : 0;
    char dt[32];
    std::snprintf(dt, sizeof(dt), "%g", args.nir.dt_s);
    out << "wrote " << args.output << ": NIR graph " << model.ShapeString() << ", "
        << model.layers.size() << " CubaLIF layer(s)"
        << (recurrent > 0 ? " (" + std::to_string(recurrent) + " recurrent)" : std::string())
        << ", dt = " << dt << " s (tau = dt / (1 - d), r = tau_mem/dt, w_in = tau_syn/dt)\n";
  }
  return OkStatus();
}

int RunExportNirCommand(const ExportNirArgs& args) {
  const Status status = RunExportNir(args, std::cout);
  if (!status.ok()) {
    std::cerr << "sddpgc export-nir: error: " << status.message() << "\n";
    return 1;
  }
  return 0;
}

}  // namespace sddpg::formats
