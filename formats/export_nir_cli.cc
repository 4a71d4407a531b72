#include "sddpg/formats/export_nir_cli.h"

#include <cstdio>
#include <iostream>
#include <variant>

#include "sddpg/formats/load_model.h"

namespace sddpg::formats {

CLI::Option* AddNirDtOption(CLI::App* command, double* dt_s) {
  return command
      ->add_option("--nir-dt", *dt_s,
                   "Time step in seconds that maps NIR's continuous time constants to per-step "
                   "decays (d = 1 - dt/tau); NIR stores none. snnTorch exports with 1e-4.")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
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
  AddNirDtOption(command, &args->nir_dt_s);
  command->add_flag("-q,--quiet", args->quiet, "Print nothing on success");
  return command;
}

Status RunExportNir(const ExportNirArgs& args, std::ostream& out) {
  ASSIGN_OR_RETURN(const ir::SanModel model,
                   LoadSpikingModel(args.inputs, args.format, args.timesteps, args.nir_dt_s));
  formats::NirExportOptions options;
  options.dt_s = args.nir_dt_s;
  Status written = formats::WriteNirModel(model, args.output, options);
  if (!written.ok()) return written.WithContext(args.output);
  if (!args.quiet) {
    int recurrent = 0;
    for (const auto& layer : model.layers) recurrent += layer.recurrent.has_value() ? 1 : 0;
    char dt[32];
    std::snprintf(dt, sizeof(dt), "%g", args.nir_dt_s);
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
