// `sddpgc verify` and `sddpgc compile --verify`: the fidelity report of
// runtime/verify.h on the command line.
#ifndef SDDPG_FIDELITY_VERIFY_CLI_H_
#define SDDPG_FIDELITY_VERIFY_CLI_H_

#include <ostream>
#include <string>
#include <vector>

#include "sddpg/base/status.h"
#include "sddpg/fidelity/verify.h"
#include "sddpg/formats/export_nir_cli.h"
#include "sddpg/formats/nir.h"
#include "sddpg/ir/program.h"
#include "sddpg/ir/san_model.h"

namespace sddpg::fidelity {

// Exit code of a verification that ran but missed a criterion (errors in
// the input exit with 1).
inline constexpr int kVerifyFailedExitCode = 2;

struct VerifyArgs {
  std::string program_path;
  std::vector<std::string> checkpoint;
  std::string format;
  formats::NirCliArgs nir;  // for a .nir checkpoint
  std::string states_path;
  std::string events_path;  // --events: the generic streams (any program)
  double min_float_class_agreement = 0.9;
  std::string report_path;  // JSON copy of the report
  bool json = false;        // print JSON instead of tables
  bool full_precision_rates = false;
  std::string reset = "staggered";
  fidelity::VerifyOptions options;
};

// Reads the program, checkpoint and states, verifies, prints the report to
// `out`. The report's pass/fail is returned in *passed. With
// args.options.context over several ranks (mpirun), every rank calls it
// alike: the --states inferences are spread over the ranks, rank 0 alone
// prints and writes the report (identical to one process's), and an error on
// any rank is returned on every rank (print it on rank 0 only). --events
// runs on rank 0 alone.
Status RunVerify(const VerifyArgs& args, std::ostream& out, bool* passed);

// The quick verify of `sddpgc compile --verify`: the program just compiled,
// the model it came from, the first `limit` states.
StatusOr<fidelity::VerifyReport> QuickVerify(const ir::Program& program, const ir::SanModel& model,
                                             const std::string& states_path, int limit);

}  // namespace sddpg::fidelity

#endif  // SDDPG_FIDELITY_VERIFY_CLI_H_
