#include "sddpg/fidelity/verify_cli.h"

#include "sddpg/formats/export_nir_cli.h"

#include "sddpg/base/file_util.h"
#include "sddpg/compiler/compile.h"
#include "sddpg/fidelity/event_verify.h"
#include "sddpg/formats/checkpoint.h"
#include "sddpg/formats/events.h"
#include "sddpg/formats/lnet.h"
#include "sddpg/formats/traces.h"
#include "sddpg/runtime/distributed_words.h"
#include "sddpg/runtime/event_runner.h"
#include "sddpg/x86_host/epoch.h"

namespace sddpg::fidelity {

namespace {

// What a --states verify reads, before any rank starts.
struct StatesRun {
  ir::Program program;
  ir::SanModel model;
  ir::StatesTrace states;
  fidelity::VerifyOptions options;
};

StatusOr<StatesRun> LoadStatesRun(const VerifyArgs& args) {
  StatesRun run;
  ASSIGN_OR_RETURN(run.program, formats::ReadProgramFile(args.program_path));
  const int timesteps = static_cast<int>(run.program.schedule->timesteps);
  ASSIGN_OR_RETURN(const formats::NirImportOptions nir, args.nir.ImportOptions(timesteps));
  ASSIGN_OR_RETURN(run.model,
                   formats::LoadSpikingModel(args.checkpoint, args.format, timesteps, nir));
  if (run.program.provenance != nullptr) {
    for (const std::string& option : run.program.provenance->compiler_options) {
      if (option == compiler::kHostResetOption) {
        return InvalidArgumentError(args.program_path +
                                    ": compiled with --inference-reset host; verify it with "
                                    "--events (--states runs inferences back to back)");
      }
    }
  }
  ASSIGN_OR_RETURN(run.states, formats::ReadStatesCsv(args.states_path,
                                                      static_cast<int>(run.program.num_inputs)));
  run.options = args.options;
  run.options.rates = args.full_precision_rates ? x86_host::RateQuantization::kFullPrecision
                                                : x86_host::RateQuantization::kHundredths;
  ASSIGN_OR_RETURN(run.options.reset, x86_host::ParseResetPolicy(args.reset));
  return run;
}

Status RunEventsVerify(const VerifyArgs& args, std::ostream& out, bool* passed) {
  if (args.json || !args.report_path.empty()) {
    return InvalidArgumentError(
        std::string(args.json ? "--json" : "--report") +
        " writes the --states verify report (VerifyReportJson); with --events the report is "
        "printed as text");
  }
  ASSIGN_OR_RETURN(const ir::Program program, formats::ReadProgramFile(args.program_path));
  const int timesteps = static_cast<int>(program.schedule->timesteps);
  ASSIGN_OR_RETURN(const formats::NirImportOptions nir, args.nir.ImportOptions(timesteps));
  ASSIGN_OR_RETURN(const ir::SanModel model,
                   formats::LoadSpikingModel(args.checkpoint, args.format, timesteps, nir));
  formats::PrintNirImportWarnings(model);
  ASSIGN_OR_RETURN(const ir::EventStreams events,
                   formats::ReadEvents(args.events_path, static_cast<int>(program.num_inputs)));
  runtime::EventRunOptions run;
  run.keep_trace = false;
  ASSIGN_OR_RETURN(const fidelity::EventVerifyReport report,
                   fidelity::VerifyEvents(program, model, events, run));
  ASSIGN_OR_RETURN(const std::string layer_energy,
                   runtime::FormatEventLayerEnergy(report.emulator, program));
  out << fidelity::FormatEventVerifyReport(report)
      << runtime::FormatEventRunSummary(report.emulator, program) << layer_energy;
  *passed = report.integer_class_agree == report.samples &&
            report.float_class_agreement() >= args.min_float_class_agreement;
  if (report.readout) {
    *passed = *passed && report.readout_integer_equal == report.samples &&
              report.readout_relative_error() <= args.max_readout_relative_error;
  }
  out << (*passed ? "PASS\n" : "FAIL\n");
  return OkStatus();
}

}  // namespace

Status RunVerify(const VerifyArgs& args, std::ostream& out, bool* passed) {
  runtime::DistributedContext* const context = args.options.context.get();
  const bool ranks = context != nullptr && context->size() > 1;
  const bool leader = context == nullptr || context->rank() == 0;
  *passed = true;
  if (!args.events_path.empty()) {  // one process: rank 0 alone
    return leader ? RunEventsVerify(args, out, passed) : OkStatus();
  }
  StatusOr<StatesRun> loaded = LoadStatesRun(args);
  Status ready = loaded.status();
  if (ranks) ready = runtime::AgreeOnStatus(*context, ready);
  RETURN_IF_ERROR(ready);
  auto report = fidelity::Verify(loaded->program, loaded->model, loaded->states, loaded->options);
  if (!report.ok()) {
    return report.status().WithContext(args.program_path + " against " + args.checkpoint[0]);
  }
  if (!leader) return OkStatus();  // rank 0 alone writes and prints
  const std::string json = fidelity::VerifyReportJson(*report);
  if (!args.report_path.empty()) RETURN_IF_ERROR(WriteFileAtomically(args.report_path, json));
  out << (args.json ? json : fidelity::FormatVerifyReport(*report));
  *passed = report->passed();
  return OkStatus();
}

StatusOr<fidelity::VerifyReport> QuickVerify(const ir::Program& program, const ir::SanModel& model,
                                             const std::string& states_path, int limit) {
  ASSIGN_OR_RETURN(const ir::StatesTrace states,
                   formats::ReadStatesCsv(states_path, static_cast<int>(program.num_inputs)));
  fidelity::VerifyOptions options;
  options.max_inferences = limit;
  return fidelity::Verify(program, model, states, options);
}

}  // namespace sddpg::fidelity
