#include "lnet_inspect.h"

namespace sddpg::compiler {

// Replaced once the lnet reader lands (same session).
Status PrintProgram(const std::string& path, std::ostream&) {
  return UnimplementedError(path + ": lnet inspection not built yet");
}
StatusOr<nlohmann::ordered_json> InspectProgramJson(const std::string& path) {
  return UnimplementedError(path + ": lnet inspection not built yet");
}

}  // namespace sddpg::compiler
