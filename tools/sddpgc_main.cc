// sddpgc: the SDDPG-to-Loihi compiler's command line.
#include <iostream>
#include <map>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "sddpg/base/file_util.h"
#include "sddpg/compiler/compile.h"
#include "sddpg/compiler/inspect_cli.h"
#include "sddpg/converter/convert_cli.h"
#include "sddpg/fidelity/verify_cli.h"
#include "sddpg/formats/checkpoint.h"
#include "sddpg/formats/export_nir_cli.h"
#include "sddpg/formats/lnet.h"
#include "sddpg/ir/program.h"
#include "sddpg/loihi_model/energy_profile.h"
#include "sddpg/runtime/emu_scale_cli.h"

namespace {

using sddpg::Status;
namespace compiler = sddpg::compiler;
namespace formats = sddpg::formats;
namespace ir = sddpg::ir;
namespace fidelity = sddpg::fidelity;
namespace converter = sddpg::converter;

struct CompileArgs {
  std::vector<std::string> inputs;
  std::string output;
  std::string report_path;
  std::string format;
  compiler::CompileOptions options;
  bool quiet = false;
  std::string verify_states;  // --verify STATES.csv
  int verify_limit = 1000;
  formats::NirCliArgs nir;  // --nir-dt, --nir-reset for a .nir input
  std::string inference_reset = "auto";
  CLI::Option* sign_mode_option = nullptr;  // counts an explicit --sign-mode
};

Status RunCompile(const CompileArgs& args, bool* verify_failed) {
  ASSIGN_OR_RETURN(const formats::NirImportOptions nir,
                   args.nir.ImportOptions(args.options.timesteps));
  ASSIGN_OR_RETURN(
      const ir::SanModel model,
      formats::LoadSpikingModel(args.inputs, args.format, args.options.timesteps, nir));
  formats::PrintNirImportWarnings(model);
  compiler::CompileOptions options = args.options;
  bool recurrent = false;
  for (const auto& layer : model.layers) recurrent = recurrent || layer.recurrent.has_value();
  options.host_resets_between_inferences =
      args.inference_reset == "host" ||
      (args.inference_reset == "auto" && recurrent && model.provenance.format == "nir-hdf5");
  auto compiled = compiler::Compile(model, options);
  // Split sign groups need two axons per source; a wide network (the NIR
  // paper's CNN) that does not fit the chips that way may fit with one
  // signed axon per source. Only when the user did not choose.
  const bool sign_chosen = args.sign_mode_option != nullptr && args.sign_mode_option->count() > 0;
  if (!compiled.ok() && compiled.status().code() == sddpg::StatusCode::kResourceExhausted &&
      !sign_chosen && options.sign_handling == compiler::SignHandling::kSplit) {
    compiler::CompileOptions mixed = options;
    mixed.sign_handling = compiler::SignHandling::kMixed;
    auto retried = compiler::Compile(model, mixed);
    if (retried.ok()) {
      if (!args.quiet) {
        std::cout << "note: split sign groups do not fit (" << compiled.status().message()
                  << "); compiled with --sign-mode mixed (one signed axon per source, weights "
                     "in steps of 2)\n";
      }
      compiled = std::move(retried);
    }
  }
  if (!compiled.ok()) {
    return compiled.status().WithContext(
        args.inputs.size() == 2 ? args.inputs[0] + " + " + args.inputs[1] : args.inputs[0]);
  }
  // Serialize and verify first: no output file unless all outputs can be made.
  ASSIGN_OR_RETURN(const std::vector<std::uint8_t> bytes,
                   formats::SerializeProgram(compiled->program));
  std::optional<sddpg::fidelity::VerifyReport> verified;
  if (!args.verify_states.empty()) {
    ASSIGN_OR_RETURN(verified, fidelity::QuickVerify(compiled->program, model, args.verify_states,
                                                     args.verify_limit));
  }
  std::string report_json = compiler::CompileReportJson(compiled->report);
  if (verified) {
    nlohmann::ordered_json merged = nlohmann::ordered_json::parse(report_json);
    merged["verify"] = nlohmann::ordered_json::parse(sddpg::fidelity::VerifyReportJson(*verified));
    report_json = merged.dump(2) + "\n";
  }
  RETURN_IF_ERROR(sddpg::WriteFileAtomically(args.output, bytes));
  if (!args.report_path.empty()) {
    Status written = sddpg::WriteFileAtomically(args.report_path, report_json);
    if (!written.ok()) {
      std::remove(args.output.c_str());
      return written;
    }
  }
  if (!args.quiet) {
    std::cout << compiler::FormatCompileReport(compiled->report) << "wrote " << args.output << " ("
              << bytes.size() << " bytes)\n";
    if (verified) std::cout << "\n" << sddpg::fidelity::FormatVerifyReport(*verified);
  }
  if (verified && !verified->passed()) *verify_failed = true;
  return sddpg::OkStatus();
}

// --help shows the names and the default by name (CLI11 would print the
// enum's numbers, or raw bytes for a char-sized enum).
template <typename Enum>
CLI::Option* AddEnum(CLI::App* app, const std::string& name, Enum& value,
                     const std::map<std::string, Enum>& choices, const std::string& help) {
  std::string names, current;
  for (const auto& [choice, v] : choices) {
    names += (names.empty() ? "" : ",") + choice;
    if (v == value) current = choice;
  }
  CLI::CheckedTransformer by_name(choices, CLI::ignore_case);
  by_name.description("{" + names + "}");
  return app->add_option(name, value, help)
      ->transform(by_name)
      ->type_name("TEXT")
      ->default_str(current);
}

}  // namespace

int main(int argc, char** argv) {
  // Under mpirun, `verify` spreads its inferences over the ranks; every other
  // subcommand runs on rank 0 alone.
  auto session = sddpg::runtime::ScaleSession::Start(&argc, &argv, "sddpgc verify");
  if (!session.ok()) {
    std::cerr << "sddpgc: error: " << session.status().message() << "\n";
    return 1;
  }
  const sddpg::runtime::ScaleSession& where = **session;
  CLI::App app{
      "sddpgc: compiles a trained spiking actor network (SDDPG pickles, PyTorch .pt, NIR) into a\n"
      "Loihi-style program of cores, axons and synapses (.lnet), and inspects both."};
  app.require_subcommand(1);
  // The lnet schema versions it reads (it writes the lowest a program needs).
  app.set_version_flag("--version", "sddpgc 0.1.0 (lnet schemas 1.." +
                                        std::to_string(sddpg::ir::kLnetSchemaVersion) + ")");

  CompileArgs compile_args;
  CLI::App* compile = app.add_subcommand("compile",
                                         "Compile WEIGHTS.p BIAS.p (SDDPG pickle pair), MODEL.pt "
                                         "or MODEL.nir into NET.lnet, printing the "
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
          {{"round", sddpg::loihi::WeightRounding::kNearestEven},
           {"truncate", sddpg::loihi::WeightRounding::kTowardZero}},
          "How weights, biases and threshold mantissas become integers: round (the paper) or "
          "truncate (toward zero, as the reference code did)");
  AddEnum(
      compile, "--scaling", compile_args.options.scaling,
      {{"per-layer", compiler::Scaling::kPerLayer}, {"per-neuron", compiler::Scaling::kPerNeuron}},
      "One scale per layer (the reference), or per neuron in --threshold-profiles groups");
  compile
      ->add_option("--threshold-profiles", compile_args.options.threshold_profiles,
                   "Scale groups (distinct thresholds) per layer for --scaling per-neuron; a core "
                   "holds 8 thresholds, so cores are split to keep each within them")
      ->check(CLI::Range(1, 8))
      ->capture_default_str();
  compile_args.sign_mode_option = AddEnum(
      compile, "--sign-mode", compile_args.options.sign_handling,
      {{"split", compiler::SignHandling::kSplit}, {"mixed", compiler::SignHandling::kMixed}},
      "split: excitatory and inhibitory axons, 8-bit magnitudes (the reference); mixed: one "
      "signed axon, weights in steps of 2. Not given: split, or mixed when split does not fit "
      "the chips (the compile prints a note)");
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
  AddEnum(compile, "--conv", compile_args.options.conv,
          {{"dense", compiler::ConvLowering::kDense}, {"shared", compiler::ConvLowering::kShared}},
          "How a NIR convolution is stored: shared (the default: population axons whose "
          "spikes carry the channel as an atom into weight tables shared across positions, "
          "as Loihi stores a convolution; memory grows with the kernel; a layer where tables "
          "would not save memory stays discrete, and the report says why) or dense (its "
          "folded weight matrix as one discrete synapse list per source; memory grows with "
          "the image). Same integer results; the report compares the memory with the dense "
          "equivalent");
  compile
      ->add_option("--spread-cores", compile_args.options.spread_cores,
                   "Cores to spread over with --placement spread (0: one per 64 neurons)")
      ->check(CLI::Range(0, 100000));
  compile
      ->add_option("--chips", compile_args.options.max_chips,
                   "Most chips the program may use (Kapoho Bay has 2)")
      ->check(CLI::Range(1, 65535))
      ->capture_default_str();
  // --board: the preset's chip count becomes --chips.
  compile
      ->add_option_function<std::string>(
          "--board",
          [&compile_args](const std::string& name) {
            const auto board = sddpg::loihi::FindBoardProfile(name);
            if (!board.ok()) throw CLI::ValidationError("--board", board.status().message());
            compile_args.options.max_chips = (*board)->chips;
          },
          "Place on a board preset instead of --chips: kapoho_bay (2 chips) or nahuku32 "
          "(32 chips); programs larger than a chip continue on the next chip")
      ->excludes("--chips");
  compile->add_option("--report", compile_args.report_path,
                      "Also write the resource report as JSON to this file");
  compile->add_flag("-q,--quiet", compile_args.quiet, "Print nothing on success");
  compile->add_flag("!--no-source-provenance", compile_args.options.source_provenance,
                    "Leave the source files, their format and the import conversions out of the "
                    "program, so that one network compiles to the same bytes from any file "
                    "format (e.g. the SDDPG pickles and their NIR export)");
  formats::AddNirOptions(compile, &compile_args.nir);
  compile
      ->add_option("--inference-reset", compile_args.inference_reset,
                   "How a recurrent layer starts each inference from rest: schedule (the "
                   "epoch's resets; needs its positive recurrent weights per neuron to sum to at "
                   "most V_th), host (the host resets the chip state between inferences, as "
                   "loihi-emu run --events does; recorded as inference_reset=host), auto (host "
                   "for a recurrent NIR graph, else schedule)")
      ->check(CLI::IsMember({"auto", "schedule", "host"}))
      ->capture_default_str();
  formats::ExportNirArgs export_nir_args;
  CLI::App* export_nir = formats::AddExportNirCommand(app, &export_nir_args);
  converter::ConvertArgs convert_args;
  CLI::App* convert = converter::AddConvertCommand(app, &convert_args);
  compile
      ->add_option("--verify", compile_args.verify_states,
                   "Also run a quick verify (as `sddpgc verify`, default criteria) of the new "
                   "program against the checkpoint on these states; its report is printed and "
                   "added to --report as \"verify\". The program is still written when a "
                   "criterion fails, but the exit code is 2.")
      ->check(CLI::ExistingFile);
  compile
      ->add_option("--verify-limit", compile_args.verify_limit,
                   "Use at most this many states for --verify")
      ->check(CLI::Range(1, 100000000))
      ->capture_default_str();

  fidelity::VerifyArgs verify_args;
  CLI::App* verify = app.add_subcommand(
      "verify",
      "Run NET.lnet on the emulator, its own integers dequantized (exact arithmetic) and the "
      "float checkpoint on identical Poisson input spikes drawn from STATES.csv, and report "
      "per-layer spike-count agreement, identical-output fraction, action error and the worst "
      "inferences; or, with --events, any program on EVENTS.csv / .npy against the float model "
      "and its own integers (predicted class, read-out error). Exit 0 when every criterion "
      "holds, 2 when one fails, 1 on bad input.");
  verify->add_option("program", verify_args.program_path, "The compiled program (.lnet)")
      ->required()
      ->check(CLI::ExistingFile);
  verify
      ->add_option("--checkpoint", verify_args.checkpoint,
                   "The float checkpoint it was compiled from: WEIGHTS.p BIAS.p, MODEL.pt or "
                   "MODEL.nir")
      ->required()
      ->check(CLI::ExistingFile);
  verify
      ->add_option("--format", verify_args.format,
                   "Override checkpoint content detection: sddpg, torch or nir")
      ->check(CLI::IsMember({"sddpg", "torch", "nir"}));
  auto* verify_states =
      verify
          ->add_option("--states", verify_args.states_path,
                       "Input probabilities, header p0,...; one inference per row (e.g. nav-eval "
                       "--record-states)")
          ->check(CLI::ExistingFile);
  auto* verify_events =
      verify
          ->add_option("--events", verify_args.events_path,
                       "Instead of --states, for any program (the NIR graphs): EVENTS.csv or "
                       ".npy as for loihi-emu run --events. Reports the predicted class (arg-max "
                       "of output counts) of the emulator against the float model and against "
                       "the program's own integers; fails below --min-float-class-agreement "
                       "or when the integers disagree on any sample")
          ->check(CLI::ExistingFile);
  verify_states->excludes(verify_events);
  verify_events->excludes(verify_states);
  verify
      ->add_option("--min-float-class-agreement", verify_args.min_float_class_agreement,
                   "With --events: the least fraction of samples whose emulated class equals "
                   "the float model's")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  verify
      ->add_option("--max-readout-error", verify_args.max_readout_relative_error,
                   "With --events on a program whose outputs are LI / CubaLI read-outs: the "
                   "largest allowed relative error of the emulated read-out voltages against "
                   "the float model, max |v_emu - v_float| / max |v_float| over every step")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  verify->add_option("--seed", verify_args.options.seed, "Seed of the Poisson encoder")
      ->capture_default_str();
  verify->add_flag("--full-precision-rates", verify_args.full_precision_rates,
                   "Spike with probability p itself instead of the host's 1/100 rates");
  verify
      ->add_option("--reset", verify_args.reset,
                   "Host reset policy for the emulator: staggered, epoch or none")
      ->check(CLI::IsMember({"staggered", "epoch", "none"}))
      ->capture_default_str();
  verify
      ->add_option("--limit", verify_args.options.max_inferences,
                   "Use at most this many states (0: all)")
      ->check(CLI::NonNegativeNumber);
  verify
      ->add_option("--threads", verify_args.options.threads,
                   "Run inferences on this many threads (each its own emulator and float "
                   "executors); the input spikes are drawn and the results summed in order, so "
                   "the report is identical for every value (needs --reset staggered or epoch). "
                   "Under `mpirun -np N sddpgc verify ...` the inferences are also spread over "
                   "the N ranks (each running this many threads) and rank 0 alone prints and "
                   "writes the same report; --events runs on rank 0 alone")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  verify
      ->add_option("--batch", verify_args.options.batch,
                   "With --states: inferences each thread's emulator steps together in the "
                   "lanes of the batched engine (identical report; 1: one at a time). --reset "
                   "none, programs with synaptic delays and --events run one at a time")
      ->check(CLI::Range(1, 4096))
      ->capture_default_str();
  verify->add_option("--worst", verify_args.options.worst, "Worst inferences to list")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  verify
      ->add_option("--max-action-error", verify_args.options.max_mean_action_error,
                   "Fail when the mean |action difference| (emulator vs float, [0,1] action "
                   "scale) exceeds this")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  verify
      ->add_option("--min-identical", verify_args.options.min_identical_outputs,
                   "Fail when fewer inferences than this fraction have output counts identical "
                   "to the float checkpoint's")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  verify
      ->add_option("--min-emulator-agreement", verify_args.options.min_emulator_agreement,
                   "Fail when the emulator's outputs equal its dequantized integers' on fewer "
                   "inferences than this fraction")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  formats::AddNirOptions(verify, &verify_args.nir);
  verify->add_flag("--json", verify_args.json,
                   "With --states: print the report as JSON instead of tables (--events "
                   "prints text only)");
  verify->add_option("--report", verify_args.report_path,
                     "With --states: also write the JSON report here");

  sddpg::compiler::InspectOptions inspect_options;
  std::vector<std::string> inspect_paths;
  CLI::App* inspect = app.add_subcommand(
      "inspect",
      "Print what a checkpoint (WEIGHTS.p BIAS.p pair, MODEL.pt or MODEL.nir) or a compiled "
      "NET.lnet "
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
  formats::NirCliArgs inspect_nir;
  formats::AddNirOptions(inspect, &inspect_nir);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return where.rank() == 0 ? app.exit(e) : 1;
  }
  if (where.rank() != 0 && !verify->parsed()) return 0;

  if (compile->parsed()) {
    bool verify_failed = false;
    const Status status = RunCompile(compile_args, &verify_failed);
    if (!status.ok()) {
      std::cerr << "sddpgc compile: error: " << status.message() << "\n";
      return 1;
    }
    if (verify_failed) return fidelity::kVerifyFailedExitCode;
  }
  if (export_nir->parsed()) return formats::RunExportNirCommand(export_nir_args);
  if (convert->parsed()) return converter::RunConvertCommand(convert_args);
  if (verify->parsed()) {
    bool passed = false;
    if (verify_args.states_path.empty() && verify_args.events_path.empty()) {
      if (where.rank() == 0) {
        std::cerr << "sddpgc verify: error: one of --states or --events is required\n";
      }
      return 1;
    }
    if (where.ranks() > 1) verify_args.options.context = where.context();
    const Status status = fidelity::RunVerify(verify_args, std::cout, &passed);
    if (!status.ok()) {
      // Every rank has the same (agreed) error; rank 0 says it.
      if (where.rank() == 0) std::cerr << "sddpgc verify: error: " << status.message() << "\n";
      return 1;
    }
    if (!passed) return fidelity::kVerifyFailedExitCode;
  }
  if (inspect->parsed()) {
    auto nir = inspect_nir.ImportOptions(inspect_options.timesteps);
    if (!nir.ok()) {
      std::cerr << "sddpgc inspect: error: " << nir.status().message() << "\n";
      return 1;
    }
    inspect_options.nir = *nir;
    const Status status = sddpg::compiler::RunInspect(inspect_paths, inspect_options, std::cout);
    if (!status.ok()) {
      std::cerr << "sddpgc inspect: error: " << status.message() << "\n";
      return 1;
    }
  }
  return 0;
}
