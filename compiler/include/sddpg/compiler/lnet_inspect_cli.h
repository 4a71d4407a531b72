// `sddpgc inspect NET.lnet`: layers, quantization, cores and their resources,
// the epoch schedule.
#ifndef SDDPG_COMPILER_LNET_INSPECT_H_
#define SDDPG_COMPILER_LNET_INSPECT_H_

#include <ostream>
#include <string>

#include <nlohmann/json.hpp>

#include "sddpg/base/status.h"

namespace sddpg::compiler {

Status PrintProgram(const std::string& path, std::ostream& out);
StatusOr<nlohmann::ordered_json> InspectProgramJson(const std::string& path);

}  // namespace sddpg::compiler

#endif  // SDDPG_COMPILER_LNET_INSPECT_H_
