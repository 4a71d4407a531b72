// `sddpgc inspect`: what a checkpoint or a compiled program holds.
#ifndef SDDPG_COMPILER_INSPECT_H_
#define SDDPG_COMPILER_INSPECT_H_

#include <ostream>
#include <string>
#include <vector>

#include "sddpg/base/status.h"
#include "sddpg/formats/nir.h"

namespace sddpg::compiler {

struct InspectOptions {
  bool json = false;
  int timesteps = 5;
  std::string format;             // "" = detect from content
  formats::NirImportOptions nir;  // for .nir files (timesteps from above)
};

// Groups the paths (a pickle pair counts as one checkpoint), then prints one
// block per checkpoint or program to `out`.
Status RunInspect(const std::vector<std::string>& paths, const InspectOptions& options,
                  std::ostream& out);

}  // namespace sddpg::compiler

#endif  // SDDPG_COMPILER_INSPECT_H_
