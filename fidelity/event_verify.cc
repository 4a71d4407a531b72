#include "sddpg/fidelity/event_verify.h"

#include <cstdio>
#include <span>
#include <vector>

#include "sddpg/fidelity/dequantize.h"
#include "sddpg/fidelity/float_reference.h"
#include "sddpg/fidelity/program_layers.h"

namespace sddpg::fidelity {
namespace {

std::string Fixed(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, v);
  return buf;
}

}  // namespace

StatusOr<EventVerifyReport> VerifyEvents(const ir::Program& program, const ir::SanModel& model,
                                         const ir::EventStreams& events,
                                         const runtime::EventRunOptions& options) {
  if (model.num_inputs != static_cast<int>(program.num_inputs) ||
      model.num_outputs() != static_cast<int>(program.num_outputs)) {
    return InvalidArgumentError("the model has " + std::to_string(model.num_inputs) +
                                " inputs and " + std::to_string(model.num_outputs()) +
                                " outputs, the program " + std::to_string(program.num_inputs) +
                                " and " + std::to_string(program.num_outputs));
  }
  EventVerifyReport report;
  report.samples = events.num_samples;
  ASSIGN_OR_RETURN(report.emulator, runtime::RunEvents(program, events, options));
  ASSIGN_OR_RETURN(FloatReferenceExecutor floats, FloatReferenceExecutor::Create(model));
  ASSIGN_OR_RETURN(const std::vector<ir::QuantizedLayer> layers, ExtractQuantizedLayers(program));
  ASSIGN_OR_RETURN(QuantizedReferenceExecutor integers,
                   QuantizedReferenceExecutor::Create(model, layers, DecayArithmetic::kTruncating));
  const int m = static_cast<int>(program.num_outputs);
  for (ir::OutputCounts* c : {&report.float_counts, &report.integer_counts}) {
    c->num_outputs = m;
    c->num_samples = events.num_samples;
    c->counts.assign(static_cast<std::size_t>(events.num_samples) * m, 0);
  }
  FloatInference f;
  QuantizedInference q;
  for (int s = 0; s < events.num_samples; ++s) {
    RETURN_IF_ERROR(floats.Run(events.Sample(s), events.timesteps, &f));
    RETURN_IF_ERROR(integers.Run(events.Sample(s), events.timesteps, &q));
    const auto at = static_cast<std::size_t>(s) * m;
    bool float_equal = true, integer_equal = true, silent = true;
    for (int j = 0; j < m; ++j) {
      const std::int64_t e = report.emulator.counts.counts[at + j];
      report.float_counts.counts[at + j] = f.output_counts()[static_cast<std::size_t>(j)];
      report.integer_counts.counts[at + j] = q.output_counts()[static_cast<std::size_t>(j)];
      float_equal = float_equal && report.float_counts.counts[at + j] == e;
      integer_equal = integer_equal && report.integer_counts.counts[at + j] == e;
      silent = silent && e == 0;
    }
    const auto row = [&](const ir::OutputCounts& c) {
      return std::span<const std::int64_t>(c.counts).subspan(at, static_cast<std::size_t>(m));
    };
    const int emulated = runtime::PredictedClass(row(report.emulator.counts));
    report.float_class_agree += runtime::PredictedClass(row(report.float_counts)) == emulated;
    report.integer_class_agree += runtime::PredictedClass(row(report.integer_counts)) == emulated;
    report.float_counts_equal += float_equal;
    report.integer_counts_equal += integer_equal;
    report.silent_emulator_samples += silent;
  }
  return report;
}

std::string FormatEventVerifyReport(const EventVerifyReport& r) {
  const auto pct = [&](int n) {
    return Fixed(r.samples ? 100.0 * n / r.samples : 0.0, 1) + " % (" + std::to_string(n) + "/" +
           std::to_string(r.samples) + ")";
  };
  return "predicted class (arg-max of output spike counts), emulator vs float reference: " +
         pct(r.float_class_agree) + "\n" +
         "predicted class, emulator vs its integer (dequantized) reference: " +
         pct(r.integer_class_agree) + "\n" +
         "all output counts equal, emulator vs integer: " + pct(r.integer_counts_equal) +
         "; vs float: " + pct(r.float_counts_equal) + "\n" +
         "samples with no output spike on the emulator: " + pct(r.silent_emulator_samples) + "\n";
}

}  // namespace sddpg::fidelity
