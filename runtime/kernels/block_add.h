// The delivery phase's block kernel (engine_step.cc calls it through the
// pointer SelectBlockAdd returns; internal to the runtime library).
//
// Consecutive messages whose dense lists cover the same compartments (the
// common case: one source layer's spikes into one target core) are summed as
// a block, column chunk by column chunk, so each chunk of q stays in
// registers over the whole block: one weight load and one add per vector of
// synaptic ops instead of a load, add and store of q per message. Adds are
// unsigned: q is summed modulo 2^32 and StepCompartment wraps it to 22 bits.
//
// Written once with Highway (kernels/delivery_hwy.cc) and compiled for every
// SIMD target of the architecture; SelectBlockAdd picks one at run time from
// what the CPU has, so one binary runs on any x86-64 or aarch64 and still
// uses the widest vectors there (kernels/simd_targets.h: the targets, and
// which one each SimdPath selects). Every target gives identical sums.
#ifndef SDDPG_RUNTIME_KERNELS_BLOCK_ADD_H_
#define SDDPG_RUNTIME_KERNELS_BLOCK_ADD_H_

#include <cstddef>
#include <cstdint>

#include "sddpg/runtime/engine.h"

// GCC function multi-versioning for x86-64 (the update phases'
// target_clones in engine_step.cc and batch_engine.cc; the delivery kernels
// dispatch through Highway instead).
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
#define SDDPG_X86_DISPATCH 1
#else
#define SDDPG_X86_DISPATCH 0
#endif

namespace sddpg::runtime::kernels {

// Adds rows[0..count) of len int16 weights each (w + rows[r]) into qq[0..len).
using BlockAddFn = void (*)(const std::int16_t* __restrict w, const std::uint32_t* rows,
                            std::size_t count, std::uint32_t len, std::uint32_t* __restrict qq);

// The kernel of the target `path` selects (kernels/simd_targets.h).
BlockAddFn SelectBlockAdd(SimdPath path);

// The same sums modulo 2^16 only: each column chunk of the block is summed
// in int16 lanes (twice the adds per vector, no widening per row) and each
// column's sum, sign-extended, is added to q once. q then holds the exact
// sum modulo 2^16 (and above that q + sext16(sum mod 2^16), the same on
// every target): only for nengo-loihi arithmetic, whose update wraps
// (q << 6) to 22 bits, a value of q modulo 2^16 alone (Lava's int32
// arithmetic reads all 32 bits).
BlockAddFn SelectBlockAdd16(SimdPath path);

// BlockAdd16's sums from rows of int8 mantissas, row value = mantissa <<
// shift (0 <= shift < 16, one shift for the whole block): each column's
// mantissas are summed modulo 2^16, shifted once, sign-extended and added
// to q, exactly what BlockAdd16 adds for the int16 values (a left shift
// distributes over addition modulo 2^16). Half the bytes per synaptic op:
// the delivery planner stores a group's rows this way when every value
// fits (engine_state.h, DeliveryGroup::narrow_shift).
using BlockAdd8Fn = void (*)(const std::int8_t* __restrict w, const std::uint32_t* rows,
                             std::size_t count, std::uint32_t len, int shift,
                             std::uint32_t* __restrict qq);
BlockAdd8Fn SelectBlockAdd8(SimdPath path);

}  // namespace sddpg::runtime::kernels

#endif  // SDDPG_RUNTIME_KERNELS_BLOCK_ADD_H_
