// The batched engine's delivery kernels (batch_engine.h), written once with
// Highway (kernels/delivery_hwy.cc) behind selectors like block_add.h's.
//
// The accumulators are lane-minor: target j of lane b at qq[j * lanes + b].
// Row r (count of them, w + rows[r], len weights) is added to every
// lane whose byte in its lane mask (masks + mask_offset[r], lanes bytes,
// each 0 or 0xFF: the engine's spike bytes as they are) is set: one weight,
// broadcast, serves all lanes. Adds are modulo 2^32 (2^16), as the
// single-stream kernels' are, so the order of the rows cannot change a sum
// and every target gives identical results. `lanes` is a multiple of
// kBatchLaneQuantum. `scratch` holds count x lanes words (the masks in the
// form the target adds under, made once per call).
//
// How the targets differ (one source, `if constexpr` on the target): with
// AVX-512 (Highway's AVX3) the lane masks are packed to bits once per call
// and the adds are merge-masked adds under mask registers; elsewhere (AVX2,
// SSE4, NEON, SVE, scalar) they are widened once to 0 / ~0 lane vectors and
// the adds are an AND and an add. The 16-bit kernel keeps two targets per
// vector where per-block interleaves exist (x86, NEON: one 32-bit broadcast
// of two adjacent weights serves both). Register tiles (targets x vectors
// of lanes kept in registers while the rows stream past) are sized for 32
// vector registers (AVX-512, NEON, SVE) or 16 (AVX2, SSE4).
#ifndef SDDPG_RUNTIME_KERNELS_BATCH_ADD_H_
#define SDDPG_RUNTIME_KERNELS_BATCH_ADD_H_

#include <cstddef>
#include <cstdint>

#include "kernels/block_add.h"

namespace sddpg::runtime::kernels {

inline constexpr std::uint32_t kBatchLaneQuantum = 32;

// w: the dense rows widened to int32 (so a weight broadcasts straight from
// memory).
using BatchAddFn = void (*)(const std::int32_t* __restrict w, const std::uint32_t* rows,
                            const std::uint32_t* mask_offset, const std::uint8_t* masks,
                            std::uint32_t* scratch, std::size_t count, std::uint32_t len,
                            std::uint32_t lanes, std::uint32_t* __restrict qq);

// The same with 16-bit accumulators (nengo-loihi arithmetic only: its
// update wraps (q << 6) to 22 bits, which depends on q modulo 2^16 alone,
// so summing modulo 2^16 gives the identical result with half the adds):
// w the plan's int16 rows as they are.
using BatchAdd16Fn = void (*)(const std::int16_t* __restrict w, const std::uint32_t* rows,
                              const std::uint32_t* mask_offset, const std::uint8_t* masks,
                              std::uint32_t* scratch, std::size_t count, std::uint32_t len,
                              std::uint32_t lanes, std::uint16_t* __restrict qq);

// The kernels of the target `path` selects (kernels/simd_targets.h).
BatchAddFn SelectBatchAdd(SimdPath path);
BatchAdd16Fn SelectBatchAdd16(SimdPath path);

}  // namespace sddpg::runtime::kernels

#endif  // SDDPG_RUNTIME_KERNELS_BATCH_ADD_H_
