// sddpgc: the SDDPG-to-Loihi compiler's command line.
#include <iostream>
#include <map>
#include <string>
#include <variant>
#include <vector>

#include <CLI/CLI.hpp>

#include "inspect.h"
#include "sddpg/base/file_util.h"
#include "sddpg/compiler/compile.h"
#include "sddpg/formats/checkpoint.h"
#include "sddpg/formats/lnet.h"

namespace {

using sddpg::Status;
namespace compiler = sddpg::compiler;
namespace formats = sddpg::formats;

struct CompileArgs {
  std::vector<std::string> inputs;
  std::string output;
  std::string report_path;
  std::string format;
  compiler::CompileOptions options;
  bool quiet = false;
};

Status RunCompile(const CompileArgs& args) {
  formats::CheckpointOptions load;
  load.timesteps = args.options.timesteps;
  load.torch_is_spiking = true;  // compiling means the fcN state_dict is a SAN
  if (!args.format.empty()) {
    ASSIGN_OR_RETURN(load.format, formats::ParseFileFormatName(args.format));
  }
  ASSIGN_OR_RETURN(formats::ActorModel actor, formats::LoadActorCheckpoint(args.inputs, load));
  auto* model = std::get_if<formats::SanModel>(&actor);
  if (model == nullptr) return sddpg::InternalError("checkpoint did not load as a spiking actor");
  if (load.format == formats::FileFormat::kTorchLegacy ||
      load.format == formats::FileFormat::kTorchZip ||
      (load.format == formats::FileFormat::kUnknown &&
       model->provenance.format.rfind("torch", 0) == 0)) {
    model->provenance.conversions.push_back(
        "PyTorch fcN state_dict read as a spiking actor with SDDPG neuron defaults");
  }
  auto compiled = compiler::Compile(*model, args.options);
  if (!compiled.ok()) {
    return compiled.status().WithContext(
        args.inputs.size() == 2 ? args.inputs[0] + " + " + args.inputs[1] : args.inputs[0]);
  }
  // Serialize everything first: no output file unless all outputs can be made.
  ASSIGN_OR_RETURN(const std::vector<std::uint8_t> bytes,
                   formats::SerializeProgram(compiled->program));
  RETURN_IF_ERROR(sddpg::WriteFileAtomically(args.output, bytes));
  if (!args.report_path.empty()) {
    Status written =
        sddpg::WriteFileAtomically(args.report_path, compiler::CompileReportJson(compiled->report));
    if (!written.ok()) {
      std::remove(args.output.c_str());
      return written;
    }
  }
  if (!args.quiet) {
    std::cout << compiler::FormatCompileReport(compiled->report) << "wrote " << args.output << " ("
              << bytes.size() << " bytes)\n";
  }
  return sddpg::OkStatus();
}

template <typename Enum>
CLI::Option* AddEnum(CLI::App* app, const std::string& name, Enum& value,
                     const std::map<std::string, Enum>& choices, const std::string& help) {
  return app->add_option(name, value, help)
      ->transform(CLI::CheckedTransformer(choices, CLI::ignore_case))
      ->capture_default_str();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "sddpgc: compiles a trained spiking actor network (SDDPG pickles, PyTorch .pt) into a\n"
      "Loihi-style program of cores, axons and synapses (.lnet), and inspects both."};
  app.require_subcommand(1);
  app.set_version_flag("--version", "sddpgc 0.1.0 (lnet schema 1)");

  CompileArgs compile_args;
  CLI::App* compile = app.add_subcommand(
      "compile",
      "Compile WEIGHTS.p BIAS.p (SDDPG pickle pair) or MODEL.pt into NET.lnet, printing the "
      "resource report. On error nothing is written.");
  compile->add_option("checkpoint", compile_args.inputs, "WEIGHTS.p BIAS.p, or MODEL.pt")
      ->required()
      ->check(CLI::ExistingFile);
  compile->add_option("-o,--output", compile_args.output, "The program to write (.lnet)")
      ->required();
  compile->add_option("--timesteps", compile_args.options.timesteps, "T, timesteps per inference")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  compile
      ->add_option("--format", compile_args.format,
                   "Override content detection: sddpg, torch or nir")
      ->check(CLI::IsMember({"sddpg", "torch", "nir"}));
  AddEnum(compile, "--weight-rounding", compile_args.options.weight_rounding,
          {{"round", compiler::WeightRounding::kRound},
           {"truncate", compiler::WeightRounding::kTruncate}},
          "round (the paper) or truncate (toward zero, as the reference code did)");
  AddEnum(
      compile, "--scaling", compile_args.options.scaling,
      {{"per-layer", compiler::Scaling::kPerLayer}, {"per-neuron", compiler::Scaling::kPerNeuron}},
      "One scale per layer (the reference), or per neuron in --threshold-profiles groups");
  compile
      ->add_option("--threshold-profiles", compile_args.options.threshold_profiles,
                   "Scale groups (distinct thresholds) per layer for --scaling per-neuron")
      ->check(CLI::Range(1, 31))
      ->capture_default_str();
  AddEnum(compile, "--sign-mode", compile_args.options.sign_handling,
          {{"split", compiler::SignHandling::kSplit}, {"mixed", compiler::SignHandling::kMixed}},
          "split: excitatory and inhibitory axons, 8-bit magnitudes (the reference); mixed: one "
          "signed axon, weights in steps of 2");
  compile->add_flag("--reference-decays", compile_args.options.reference_decays,
                    "Use the reference deployment's dU = 2048, dV = 1024 instead of the exact "
                    "dU = 2047 for d_c = 0.5");
  AddEnum(compile, "--placement", compile_args.options.placement,
          {{"pack", compiler::Placement::kPack},
           {"spread", compiler::Placement::kSpread},
           {"reference", compiler::Placement::kReference}},
          "pack: fewest cores; spread: balance synaptic work over cores; reference: the 9-core "
          "layout of the SDDPG deployment");
  AddEnum(compile, "--synapse-encoding", compile_args.options.synapse_encoding,
          {{"auto", compiler::SynapseEncodingChoice::kAuto},
           {"sparse", compiler::SynapseEncodingChoice::kSparse},
           {"dense", compiler::SynapseEncodingChoice::kDense}},
          "auto: fewest synapse-memory bits per list (dense lists store zero weights, which the "
          "chip reads as synaptic ops); sparse: only non-zero weights; dense: always dense");
  compile
      ->add_option("--spread-cores", compile_args.options.spread_cores,
                   "Cores to spread over with --placement spread (0: one per 64 neurons)")
      ->check(CLI::Range(0, 100000));
  compile
      ->add_option("--chips", compile_args.options.max_chips,
                   "Most chips the program may use (Kapoho Bay has 2)")
      ->check(CLI::Range(1, 65535))
      ->capture_default_str();
  compile->add_option("--report", compile_args.report_path,
                      "Also write the resource report as JSON to this file");
  compile->add_flag("-q,--quiet", compile_args.quiet, "Print nothing on success");

  sddpg::compiler::InspectOptions inspect_options;
  std::vector<std::string> inspect_paths;
  CLI::App* inspect = app.add_subcommand(
      "inspect",
      "Print what a checkpoint (WEIGHTS.p BIAS.p pair, or MODEL.pt) or a compiled NET.lnet "
      "holds: per layer its shape, weight and bias ranges (float units, read from the file) "
      "and T; for a program its layers, scales, thresholds, decays, cores with their "
      "resources, and the epoch schedule.");
  inspect->add_option("files", inspect_paths, "Checkpoint file(s) or .lnet program(s)")
      ->required()
      ->check(CLI::ExistingFile);
  inspect->add_flag("--json", inspect_options.json, "Print JSON instead of tables");
  inspect
      ->add_option("--timesteps", inspect_options.timesteps,
                   "T to assume for a checkpoint that does not record it")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  inspect
      ->add_option("--format", inspect_options.format,
                   "Override content detection: sddpg, torch, nir or lnet")
      ->check(CLI::IsMember({"sddpg", "torch", "nir", "lnet"}));

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }

  if (compile->parsed()) {
    const Status status = RunCompile(compile_args);
    if (!status.ok()) {
      std::cerr << "sddpgc compile: error: " << status.message() << "\n";
      return 1;
    }
  }
  if (inspect->parsed()) {
    const Status status = sddpg::compiler::RunInspect(inspect_paths, inspect_options, std::cout);
    if (!status.ok()) {
      std::cerr << "sddpgc inspect: error: " << status.message() << "\n";
      return 1;
    }
  }
  return 0;
}
