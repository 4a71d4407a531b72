// What `sddpgc inspect NET.lnet --json` prints, for a program in memory: the
// inputs and outputs, layers with their quantization, each core's
// compartments, axons and synapse memory, the epoch schedule and the
// provenance. The Python module's Program.summary() is this document.
#ifndef SDDPG_COMPILER_PROGRAM_SUMMARY_H_
#define SDDPG_COMPILER_PROGRAM_SUMMARY_H_

#include <string>

#include "sddpg/ir/program.h"

namespace sddpg::compiler {

// JSON text; `file` is recorded as "file" (the path it was read from, or a
// name for a program that has none).
std::string ProgramSummaryJson(const ir::Program& program, const std::string& file);

}  // namespace sddpg::compiler

#endif  // SDDPG_COMPILER_PROGRAM_SUMMARY_H_
