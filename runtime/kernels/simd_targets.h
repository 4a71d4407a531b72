// The SIMD targets the delivery kernels are compiled for and how SimdPath
// picks one (internal to the runtime library; tests use it to run every
// target). The kernels are written once with Highway
// (kernels/delivery_hwy.cc) and compiled per target by foreach_target.h:
//
//   x86-64:  AVX3 (AVX-512 F/BW/DQ/VL), AVX2, SSE4, SCALAR
//   aarch64: SVE2_128, SVE_256 (SVE with 128 / 256-bit vectors), SVE2, SVE
//            (any vector length), NEON, SCALAR
//
// At run time hwy::SupportedTargets() (libhwy: CPUID on x86, getauxval
// HWCAP and the SVE vector length on Arm) says which of them the CPU runs;
// SimdPath chooses among those:
//   kAuto:     the best (AVX3 on an AVX-512 machine, SVE2_128 on Arm
//              Neoverse N2, NEON on a Cortex-A72 ...);
//   kAvx2:     the best with fixed-width vectors of at most 256 bits: AVX2
//              on x86 (as on a machine without AVX-512), NEON on Arm (as
//              on one without SVE);
//   kPortable: HWY_SCALAR, plain C++ one lane at a time.
// Every target gives identical sums (the adds are modulo 2^32 or 2^16).
#ifndef SDDPG_RUNTIME_KERNELS_SIMD_TARGETS_H_
#define SDDPG_RUNTIME_KERNELS_SIMD_TARGETS_H_

#include <cstdint>
#include <span>

#include "kernels/batch_add.h"
#include "kernels/block_add.h"

namespace sddpg::runtime::kernels {

struct KernelTarget {
  std::int64_t target;  // the Highway target bit (HWY_AVX2, HWY_NEON, ...)
  BlockAddFn block_add;
  BlockAddFn block_add16;
  BlockAdd8Fn block_add8;
  BatchAddFn batch_add;
  BatchAdd16Fn batch_add16;
};

// The compiled targets this CPU runs, best first; the last one is the
// portable fallback and always there.
std::span<const KernelTarget> AvailableKernelTargets();

// The target `path` selects (see above).
const KernelTarget& SelectKernelTarget(SimdPath path);

// Highway's name of the target: "AVX3", "AVX2", "NEON", "SVE2_128", "SCALAR".
const char* KernelTargetName(const KernelTarget& target);

}  // namespace sddpg::runtime::kernels

#endif  // SDDPG_RUNTIME_KERNELS_SIMD_TARGETS_H_
