#include "sddpg/fidelity/verify_cli.h"

#include "sddpg/formats/export_nir_cli.h"

#include "sddpg/base/file_util.h"
#include "sddpg/compiler/compile.h"
#include "sddpg/fidelity/event_verify.h"
#include "sddpg/formats/checkpoint.h"
#include "sddpg/formats/events.h"
#include "sddpg/formats/lnet.h"
#include "sddpg/formats/traces.h"
#include "sddpg/runtime/event_runner.h"
#include "sddpg/x86_host/epoch.h"

namespace sddpg::fidelity {

Status RunVerify(const VerifyArgs& args, std::ostream& out, bool* passed) {
  ASSIGN_OR_RETURN(const ir::Program program, formats::ReadProgramFile(args.program_path));
  const int timesteps = static_cast<int>(program.schedule->timesteps);
  ASSIGN_OR_RETURN(const formats::NirImportOptions nir, args.nir.ImportOptions(timesteps));
  auto model = formats::LoadSpikingModel(args.checkpoint, args.format, timesteps, nir);
  if (!model.ok()) return model.status();
  if (!args.events_path.empty()) {
    ASSIGN_OR_RETURN(const ir::EventStreams events,
                     formats::ReadEvents(args.events_path, static_cast<int>(program.num_inputs)));
    runtime::EventRunOptions run;
    run.keep_trace = false;
    ASSIGN_OR_RETURN(const fidelity::EventVerifyReport report,
                     fidelity::VerifyEvents(program, *model, events, run));
    out << fidelity::FormatEventVerifyReport(report)
        << runtime::FormatEventRunSummary(report.emulator, program);
    *passed = report.integer_class_agree == report.samples &&
              report.float_class_agreement() >= args.min_float_class_agreement;
    out << (*passed ? "PASS\n" : "FAIL\n");
    return OkStatus();
  }
  if (program.provenance != nullptr) {
    for (const std::string& option : program.provenance->compiler_options) {
      if (option == compiler::kHostResetOption) {
        return InvalidArgumentError(args.program_path +
                                    ": compiled with --inference-reset host; verify it with "
                                    "--events (--states runs inferences back to back)");
      }
    }
  }
  ASSIGN_OR_RETURN(const ir::StatesTrace states,
                   formats::ReadStatesCsv(args.states_path, static_cast<int>(program.num_inputs)));
  fidelity::VerifyOptions options = args.options;
  options.rates = args.full_precision_rates ? x86_host::RateQuantization::kFullPrecision
                                            : x86_host::RateQuantization::kHundredths;
  ASSIGN_OR_RETURN(options.reset, x86_host::ParseResetPolicy(args.reset));
  auto report = fidelity::Verify(program, *model, states, options);
  if (!report.ok()) {
    return report.status().WithContext(args.program_path + " against " + args.checkpoint[0]);
  }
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
