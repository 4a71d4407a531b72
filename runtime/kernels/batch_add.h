// The batched engine's delivery kernel (batch_engine.h), once per
// instruction set, behind one selector like block_add.h.
//
// The accumulators are lane-minor: target j of lane b at qq[j * lanes + b].
// Row r (count of them, w + rows[r], len weights) is added to every
// lane whose entry in its lane mask (masks + mask_offset[r], lanes values,
// each 0 or 0xFFFFFFFF) is set: one weight, broadcast, serves all lanes.
// Adds are modulo 2^32, as the single-stream kernels' are, so the order of
// the rows cannot change a sum and every kernel gives identical results.
// `lanes` is a multiple of kBatchLaneQuantum.
#ifndef SDDPG_RUNTIME_KERNELS_BATCH_ADD_H_
#define SDDPG_RUNTIME_KERNELS_BATCH_ADD_H_

#include <cstddef>
#include <cstdint>

#include "kernels/block_add.h"

namespace sddpg::runtime::kernels {

inline constexpr std::uint32_t kBatchLaneQuantum = 32;

// w: the dense rows widened to int32 (so a weight broadcasts straight from
// memory). masks: lane masks, 0 or 0xFFFFFFFF per lane. bits: scratch of
// count x lanes / 16 words for a kernel that wants the masks as bits.
using BatchAddFn = void (*)(const std::int32_t* __restrict w, const std::uint32_t* rows,
                            const std::uint32_t* mask_offset, const std::uint32_t* masks,
                            std::uint16_t* bits, std::size_t count, std::uint32_t len,
                            std::uint32_t lanes, std::uint32_t* __restrict qq);

void BatchAddPortable(const std::int32_t* __restrict w, const std::uint32_t* rows,
                      const std::uint32_t* mask_offset, const std::uint32_t* masks,
                      std::uint16_t* bits, std::size_t count, std::uint32_t len,
                      std::uint32_t lanes, std::uint32_t* __restrict qq);
#if SDDPG_X86_DISPATCH
void BatchAddAvx512(const std::int32_t* __restrict w, const std::uint32_t* rows,
                    const std::uint32_t* mask_offset, const std::uint32_t* masks,
                    std::uint16_t* bits, std::size_t count, std::uint32_t len, std::uint32_t lanes,
                    std::uint32_t* __restrict qq);
#endif

// The same with 16-bit accumulators (nengo-loihi arithmetic only: its
// update wraps (q << 6) to 22 bits, which depends on q modulo 2^16 alone,
// so summing modulo 2^16 gives the identical result with half the adds):
// w the plan's int16 rows as they are, bits scratch of count x lanes / 2
// words (the AVX-512 kernel keeps the masks as bits there, the AVX2 one as
// 16-bit masks), lanes a multiple of 32.
using BatchAdd16Fn = void (*)(const std::int16_t* __restrict w, const std::uint32_t* rows,
                              const std::uint32_t* mask_offset, const std::uint32_t* masks,
                              std::uint32_t* bits, std::size_t count, std::uint32_t len,
                              std::uint32_t lanes, std::uint16_t* __restrict qq);
void BatchAdd16Portable(const std::int16_t* __restrict w, const std::uint32_t* rows,
                        const std::uint32_t* mask_offset, const std::uint32_t* masks,
                        std::uint32_t* bits, std::size_t count, std::uint32_t len,
                        std::uint32_t lanes, std::uint16_t* __restrict qq);
#if SDDPG_X86_DISPATCH
void BatchAdd16Avx512(const std::int16_t* __restrict w, const std::uint32_t* rows,
                      const std::uint32_t* mask_offset, const std::uint32_t* masks,
                      std::uint32_t* bits, std::size_t count, std::uint32_t len,
                      std::uint32_t lanes, std::uint16_t* __restrict qq);
void BatchAdd16Avx2(const std::int16_t* __restrict w, const std::uint32_t* rows,
                    const std::uint32_t* mask_offset, const std::uint32_t* masks,
                    std::uint32_t* bits, std::size_t count, std::uint32_t len, std::uint32_t lanes,
                    std::uint16_t* __restrict qq);
#endif

// kAuto: the AVX-512 kernel when the CPU has AVX-512F (AVX-512BW for the
// 16-bit one). Otherwise, and for kAvx2: the 16-bit AVX2 kernel where the
// CPU has AVX2, and for 32 bits the portable one (its AVX2 clone). kPortable:
// the portable ones.
BatchAddFn SelectBatchAdd(SimdPath path);
BatchAdd16Fn SelectBatchAdd16(SimdPath path);

}  // namespace sddpg::runtime::kernels

#endif  // SDDPG_RUNTIME_KERNELS_BATCH_ADD_H_
