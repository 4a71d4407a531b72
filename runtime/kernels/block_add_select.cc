// Picks the delivery block kernel at run time (see block_add.h).
#include "kernels/block_add.h"

namespace sddpg::runtime::kernels {

BlockAddFn SelectBlockAdd(SimdPath path) {
#if SDDPG_X86_DISPATCH
  if (path == SimdPath::kAuto && __builtin_cpu_supports("avx512f")) return &BlockAddAvx512;
  if (path != SimdPath::kPortable && __builtin_cpu_supports("avx2")) return &BlockAddAvx2;
#endif
  (void)path;
  return &BlockAddPortable;
}

}  // namespace sddpg::runtime::kernels
