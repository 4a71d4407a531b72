// The emulator on explicit event streams (runtime/event_runner.h) against
// the float model and against the program's own integers: the `sddpgc
// verify --events` report for any program (the NIR graphs).
#ifndef SDDPG_FIDELITY_EVENT_VERIFY_H_
#define SDDPG_FIDELITY_EVENT_VERIFY_H_

#include <string>

#include "sddpg/base/status.h"
#include "sddpg/ir/events.h"
#include "sddpg/ir/program.h"
#include "sddpg/ir/san_model.h"
#include "sddpg/runtime/event_runner.h"

namespace sddpg::fidelity {

// The emulator against the float model (FloatReferenceExecutor on the
// imported SanModel) and against the program's own integers
// (QuantizedReferenceExecutor, the chip's truncating arithmetic, on the
// layers read back from the program) on the same streams. The class of a
// sample is the arg-max of its output spike counts (the first maximum), or
// of its final read-out voltages for a read-out program.
struct EventVerifyReport {
  int samples = 0;
  int float_class_agree = 0;
  int integer_class_agree = 0;
  int integer_counts_equal = 0;  // every output count identical
  int float_counts_equal = 0;
  int silent_emulator_samples = 0;  // no output spike at all
  double float_class_agreement() const { return samples ? 1.0 * float_class_agree / samples : 0; }
  double integer_class_agreement() const {
    return samples ? 1.0 * integer_class_agree / samples : 0;
  }
  double integer_counts_agreement() const {
    return samples ? 1.0 * integer_counts_equal / samples : 0;
  }
  runtime::EventRunResult emulator;
  ir::OutputCounts float_counts;
  ir::OutputCounts integer_counts;

  // Read-out programs (LI / CubaLI outputs): the class is the arg-max of the
  // final read-out voltage, the counts above stay zero and the voltages are
  // compared at every step of every sample, in float units.
  bool readout = false;
  double readout_max_abs_error = 0;  // max |v_emulator - v_float| over samples, steps, outputs
  double readout_max_abs_float = 0;  // max |v_float|, the scale of the relative error
  // readout_max_abs_error / readout_max_abs_float (0 when the float read-out
  // is identically 0 and the emulator's too).
  double readout_relative_error() const {
    return readout_max_abs_float > 0 ? readout_max_abs_error / readout_max_abs_float
                                     : (readout_max_abs_error > 0 ? 1.0 : 0.0);
  }
  int readout_integer_equal = 0;  // samples whose every emulated voltage equals the integers'
};
StatusOr<EventVerifyReport> VerifyEvents(const ir::Program& program, const ir::SanModel& model,
                                         const ir::EventStreams& events,
                                         const runtime::EventRunOptions& options = {});
std::string FormatEventVerifyReport(const EventVerifyReport& report);

}  // namespace sddpg::fidelity

#endif  // SDDPG_FIDELITY_EVENT_VERIFY_H_
