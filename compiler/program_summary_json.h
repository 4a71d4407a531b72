// The JSON object behind ProgramSummaryJson, for the inspect subcommand that
// embeds it in a larger document, and the names it prints (compiler-internal:
// the public header stays free of nlohmann).
#ifndef SDDPG_COMPILER_PROGRAM_SUMMARY_JSON_H_
#define SDDPG_COMPILER_PROGRAM_SUMMARY_JSON_H_

#include <string>

#include <nlohmann/json.hpp>

#include "sddpg/ir/program.h"

namespace sddpg::compiler {

nlohmann::ordered_json ProgramSummary(const ir::Program& program, const std::string& file);
const char* RoundingName(lnet::WeightRounding rounding);
const char* ScalingName(lnet::ScalingMode scaling);

}  // namespace sddpg::compiler

#endif  // SDDPG_COMPILER_PROGRAM_SUMMARY_JSON_H_
