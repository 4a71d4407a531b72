// `sddpgc verify` and `sddpgc compile --verify`: the fidelity report of
// runtime/verify.h on the command line.
#ifndef SDDPG_COMPILER_VERIFY_CLI_H_
#define SDDPG_COMPILER_VERIFY_CLI_H_

#include <ostream>
#include <string>
#include <vector>

#include "export_nir_cli.h"
#include "sddpg/base/status.h"
#include "sddpg/formats/lnet.h"
#include "sddpg/formats/nir.h"
#include "sddpg/formats/san_model.h"
#include "sddpg/runtime/verify.h"

namespace sddpg::compiler {

// Exit code of a verification that ran but missed a criterion (errors in
// the input exit with 1).
inline constexpr int kVerifyFailedExitCode = 2;

struct VerifyArgs {
  std::string program_path;
  std::vector<std::string> checkpoint;
  std::string format;
  NirCliArgs nir;  // for a .nir checkpoint
  std::string states_path;
  std::string events_path;  // --events: the generic streams (any program)
  double min_float_class_agreement = 0.9;
  std::string report_path;  // JSON copy of the report
  bool json = false;        // print JSON instead of tables
  bool full_precision_rates = false;
  std::string reset = "staggered";
  runtime::VerifyOptions options;
};

// Reads the program, checkpoint and states, verifies, prints the report to
// `out`. The report's pass/fail is returned in *passed.
Status RunVerify(const VerifyArgs& args, std::ostream& out, bool* passed);

// The quick verify of `sddpgc compile --verify`: the program just compiled,
// the model it came from, the first `limit` states.
StatusOr<runtime::VerifyReport> QuickVerify(const formats::Program& program,
                                            const formats::SanModel& model,
                                            const std::string& states_path, int limit);

}  // namespace sddpg::compiler

#endif  // SDDPG_COMPILER_VERIFY_CLI_H_
