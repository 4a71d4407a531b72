// The delivery kernels (runtime/kernels/, Highway) on every SIMD target this
// CPU runs, against plain scalar sums written out here, on random rows: odd
// lengths, lane counts that are multiples of 32, random lane masks and
// accumulators near the wrap; and the target each SimdPath selects.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "kernels/simd_targets.h"
#include "sddpg/base/random.h"

#if defined(__aarch64__) && defined(__linux__)
#include <asm/hwcap.h>
#include <sys/auxv.h>
#endif

namespace sddpg::runtime::kernels {
namespace {

// Words written past the accumulators must stay as they were.
constexpr std::uint32_t kGuard = 0xA5A5A5A5u;
constexpr std::size_t kGuardWords = 64;

std::string Names(std::span<const KernelTarget> targets) {
  std::string names;
  for (const KernelTarget& t : targets) {
    if (!names.empty()) names += ",";
    names += KernelTargetName(t);
  }
  return names;
}

class Rng {
 public:
  explicit Rng(std::uint64_t seed) : random_(seed) {}
  std::uint32_t U32() { return static_cast<std::uint32_t>(random_.Next()); }
  std::uint32_t Below(std::uint32_t n) { return U32() % n; }
  // Weights with the extremes over-represented.
  std::int16_t Weight16() {
    switch (Below(8)) {
      case 0:
        return -32768;
      case 1:
        return 32767;
      case 2:
        return 0;
      default:
        return static_cast<std::int16_t>(U32());
    }
  }

 private:
  Xoshiro256 random_;
};

// count row offsets of len weights at arbitrary (unaligned, overlapping)
// places of an array of `weights`.
std::vector<std::uint32_t> RandomRows(Rng& rng, std::size_t count, std::size_t weights,
                                      std::uint32_t len) {
  std::vector<std::uint32_t> rows(count);
  for (auto& r : rows) r = rng.Below(static_cast<std::uint32_t>(weights - len + 1));
  return rows;
}

// len accumulators near 0 and near 2^32 (the sums wrap), then guard words.
std::vector<std::uint32_t> RandomAccumulators(Rng& rng, std::uint32_t len) {
  std::vector<std::uint32_t> q(len + kGuardWords, kGuard);
  for (std::uint32_t j = 0; j < len; ++j) q[j] = rng.Below(2) ? rng.U32() : rng.Below(64);
  return q;
}

TEST(SimdKernels, EveryTargetGivesTheScalarBlockSums32And16) {
  Rng rng(11);
  for (const KernelTarget& target : AvailableKernelTargets()) {
    SCOPED_TRACE(KernelTargetName(target));
    for (const std::uint32_t len :
         {1u, 3u, 7u, 8u, 15u, 17u, 31u, 33u, 63u, 64u, 65u, 100u, 129u, 257u, 1001u}) {
      for (const std::size_t count : {0u, 1u, 2u, 5u, 17u}) {
        // Rows at arbitrary (unaligned, overlapping) offsets of one array.
        std::vector<std::int16_t> w(len + 3 * count + 50);
        for (auto& x : w) x = rng.Weight16();
        const std::vector<std::uint32_t> rows = RandomRows(rng, count, w.size(), len);
        std::vector<std::uint32_t> q = RandomAccumulators(rng, len);
        std::vector<std::uint32_t> expected(q);
        for (std::uint32_t j = 0; j < len; ++j) {
          for (std::size_t r = 0; r < count; ++r) {
            expected[j] += static_cast<std::uint32_t>(static_cast<std::int32_t>(w[rows[r] + j]));
          }
        }
        // The 16-bit kernel: each column's sum modulo 2^16, sign-extended,
        // added once (block_add.h), on every target.
        std::vector<std::uint32_t> q16(q);
        std::vector<std::uint32_t> expected16(q);
        for (std::uint32_t j = 0; j < len; ++j) {
          std::uint32_t sum = 0;
          for (std::size_t r = 0; r < count; ++r) sum += static_cast<std::uint16_t>(w[rows[r] + j]);
          const std::int16_t wrapped = static_cast<std::int16_t>(static_cast<std::uint16_t>(sum));
          expected16[j] += static_cast<std::uint32_t>(std::int32_t{wrapped});
          ASSERT_EQ(expected16[j] & 0xFFFFu, expected[j] & 0xFFFFu);
        }
        target.block_add(w.data(), rows.data(), count, len, q.data());
        ASSERT_EQ(q, expected) << "len " << len << " count " << count;
        target.block_add16(w.data(), rows.data(), count, len, q16.data());
        ASSERT_EQ(q16, expected16) << "16-bit, len " << len << " count " << count;
      }
    }
  }
}

// The int8 block kernel: mantissas m with value m << shift; each column's
// values summed modulo 2^16, sign-extended, added once (block_add.h), so
// the same as BlockAdd16 on the int16 values m << shift, on every target.
TEST(SimdKernels, EveryTargetGivesTheScalarBlockSums8) {
  Rng rng(13);
  for (const KernelTarget& target : AvailableKernelTargets()) {
    SCOPED_TRACE(KernelTargetName(target));
    for (const std::uint32_t len : {1u, 7u, 16u, 17u, 33u, 64u, 65u, 129u, 257u, 1001u}) {
      for (const std::size_t count : {0u, 1u, 3u, 17u, 300u}) {
        for (const int shift : {0, 1, 7, 15}) {
          std::vector<std::int8_t> w(len + 3 * count + 50);
          for (auto& x : w) {
            const std::uint32_t pick = rng.Below(4);
            x = pick == 0   ? std::int8_t{-128}
                : pick == 1 ? std::int8_t{127}
                            : static_cast<std::int8_t>(rng.U32());
          }
          const std::vector<std::uint32_t> rows = RandomRows(rng, count, w.size(), len);
          std::vector<std::uint32_t> q = RandomAccumulators(rng, len);
          std::vector<std::uint32_t> expected(q);
          for (std::uint32_t j = 0; j < len; ++j) {
            std::int64_t sum = 0;  // exact, then wrapped as the hardware does
            for (std::size_t r = 0; r < count; ++r) sum += std::int64_t{w[rows[r] + j]} << shift;
            const auto wrapped =
                static_cast<std::int16_t>(static_cast<std::uint16_t>(sum & 0xFFFF));
            expected[j] += static_cast<std::uint32_t>(std::int32_t{wrapped});
          }
          target.block_add8(w.data(), rows.data(), count, len, shift, q.data());
          ASSERT_EQ(q, expected) << "len " << len << " count " << count << " shift " << shift;
        }
      }
    }
  }
}

// One random batched case: count rows of len weights into len x lanes
// lane-minor accumulators, each row under its own (or a shared) lane mask.
struct BatchCase {
  std::uint32_t len, lanes;
  std::size_t count;
  std::vector<std::uint32_t> rows, mask_offset;
  std::vector<std::uint8_t> masks;  // 0 / 0xFF per lane, as the engine's spike bytes
};

BatchCase MakeBatchCase(Rng& rng, std::uint32_t len, std::uint32_t lanes, std::size_t count,
                        std::size_t weights) {
  BatchCase c{len, lanes, count, {}, {}, {}};
  const std::size_t mask_rows = count / 2 + 1;  // rows share masks, as spikes of one step do
  c.masks.resize(mask_rows * lanes);
  for (std::size_t m = 0; m < mask_rows; ++m) {
    const std::uint32_t density = rng.Below(5);  // 0: none set, 4: all set
    for (std::uint32_t b = 0; b < lanes; ++b) {
      const bool on = density == 4 || (density > 0 && rng.Below(4) < density);
      c.masks[m * lanes + b] = on ? 0xFF : 0;
    }
  }
  for (std::size_t r = 0; r < count; ++r) {
    c.rows.push_back(rng.Below(static_cast<std::uint32_t>(weights - len + 1)));
    c.mask_offset.push_back(static_cast<std::uint32_t>(rng.Below(mask_rows) * lanes));
  }
  return c;
}

template <typename Q, typename W>
std::vector<Q> ScalarBatchSums(const BatchCase& c, const std::vector<W>& w, std::vector<Q> q) {
  for (std::size_t r = 0; r < c.count; ++r) {
    for (std::uint32_t j = 0; j < c.len; ++j) {
      for (std::uint32_t b = 0; b < c.lanes; ++b) {
        if (c.masks[c.mask_offset[r] + b] != 0) {
          q[std::size_t{j} * c.lanes + b] =
              static_cast<Q>(q[std::size_t{j} * c.lanes + b] + static_cast<Q>(w[c.rows[r] + j]));
        }
      }
    }
  }
  return q;
}

constexpr std::uint32_t kLens[] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 13, 17, 33};
constexpr std::uint32_t kLanes[] = {32, 64, 96, 128, 160, 192, 256};
constexpr std::size_t kCounts[] = {0, 1, 3, 10};

TEST(SimdKernels, EveryTargetGivesTheScalarBatchSums) {
  Rng rng(12);
  for (const KernelTarget& target : AvailableKernelTargets()) {
    SCOPED_TRACE(KernelTargetName(target));
    for (const std::uint32_t len : kLens) {
      for (const std::uint32_t lanes : kLanes) {
        for (const std::size_t count : kCounts) {
          std::vector<std::int32_t> w(len + 40);
          for (auto& x : w) x = static_cast<std::int32_t>(rng.U32());
          const BatchCase c = MakeBatchCase(rng, len, lanes, count, w.size());
          std::vector<std::uint32_t> q(std::size_t{len} * lanes + kGuardWords, kGuard);
          for (std::size_t i = 0; i < std::size_t{len} * lanes; ++i) q[i] = rng.U32();
          const std::vector<std::uint32_t> expected = ScalarBatchSums(c, w, q);
          // The scratch exactly as large as batch_add.h promises.
          std::vector<std::uint32_t> scratch(count * lanes);
          target.batch_add(w.data(), c.rows.data(), c.mask_offset.data(), c.masks.data(),
                           scratch.data(), count, len, lanes, q.data());
          ASSERT_EQ(q, expected) << "len " << len << " lanes " << lanes << " count " << count;
        }
      }
    }
  }
}

TEST(SimdKernels, EveryTargetGivesTheScalarBatch16Sums) {
  Rng rng(13);
  for (const KernelTarget& target : AvailableKernelTargets()) {
    SCOPED_TRACE(KernelTargetName(target));
    for (const std::uint32_t len : kLens) {
      for (const std::uint32_t lanes : kLanes) {
        for (const std::size_t count : kCounts) {
          std::vector<std::int16_t> w(len + 40);
          for (auto& x : w) x = rng.Weight16();
          const BatchCase c = MakeBatchCase(rng, len, lanes, count, w.size());
          std::vector<std::uint16_t> q(std::size_t{len} * lanes + kGuardWords, 0xA5A5);
          for (std::size_t i = 0; i < std::size_t{len} * lanes; ++i) {
            q[i] = static_cast<std::uint16_t>(rng.U32());
          }
          const std::vector<std::uint16_t> expected = ScalarBatchSums(c, w, q);
          std::vector<std::uint32_t> scratch(count * lanes);
          target.batch_add16(w.data(), c.rows.data(), c.mask_offset.data(), c.masks.data(),
                             scratch.data(), count, len, lanes, q.data());
          ASSERT_EQ(q, expected) << "len " << len << " lanes " << lanes << " count " << count;
        }
      }
    }
  }
}

// The dispatch: which targets count as available is what the CPU reports
// (checked here through the compiler's and the kernel's own interfaces, not
// Highway's), and each SimdPath picks as simd_targets.h says.
TEST(SimdKernels, AvailableTargetsFollowTheCpu) {
  const std::span<const KernelTarget> available = AvailableKernelTargets();
  const std::string names = Names(available);
  std::printf("SIMD targets available here, best first: %s\n", names.c_str());
  ASSERT_FALSE(available.empty());
  EXPECT_STREQ(KernelTargetName(available.back()), "SCALAR");
  for (std::size_t i = 1; i < available.size(); ++i) {
    EXPECT_LT(available[i - 1].target, available[i].target) << names << ": best first";
  }
  auto has = [&](const char* name) {
    return ("," + names + ",").find(std::string(",") + name + ",") != std::string::npos;
  };
#if defined(__x86_64__)
  // Highway's AVX2 target also needs FMA, BMI2 and F16C (every AVX2 CPU has them).
  EXPECT_EQ(has("AVX2"), __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") &&
                             __builtin_cpu_supports("bmi2"))
      << names;
  EXPECT_EQ(has("AVX3"), __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
                             __builtin_cpu_supports("avx512dq") &&
                             __builtin_cpu_supports("avx512vl"))
      << names;
  EXPECT_TRUE(!has("SSE4") || __builtin_cpu_supports("sse4.2")) << names;
#elif defined(__aarch64__) && defined(__linux__)
  const unsigned long hwcap = getauxval(AT_HWCAP);
  const unsigned long hwcap2 = getauxval(AT_HWCAP2);
  EXPECT_TRUE(has("NEON")) << names;
  EXPECT_EQ(has("SVE"), (hwcap & HWCAP_SVE) != 0) << names;
  EXPECT_EQ(has("SVE2"), (hwcap2 & HWCAP2_SVE2) != 0) << names;
#endif
  // Under qemu-user the emulated CPU decides; the arm64 build's ctest runs
  // this test once per CPU model with the list it must give.
  if (const char* expected = std::getenv("SDDPG_EXPECT_SIMD_TARGETS")) {
    EXPECT_EQ(names, expected);
  }
}

TEST(SimdKernels, SimdPathSelection) {
  const std::span<const KernelTarget> available = AvailableKernelTargets();
  EXPECT_EQ(SelectKernelTarget(SimdPath::kAuto).target, available.front().target);
  EXPECT_STREQ(KernelTargetName(SelectKernelTarget(SimdPath::kPortable)), "SCALAR");
  const std::string capped = KernelTargetName(SelectKernelTarget(SimdPath::kAvx2));
  const std::string names = Names(available);
  // kAvx2: the best fixed-width target of at most 256 bits.
  std::string expected_capped = "SCALAR";
  for (const char* name : {"AVX2", "SSE4", "NEON"}) {
    if (("," + names + ",").find(std::string(",") + name + ",") != std::string::npos) {
      expected_capped = name;
      break;
    }
  }
  EXPECT_EQ(capped, expected_capped) << names;
  EXPECT_EQ(SelectBlockAdd(SimdPath::kAvx2), SelectKernelTarget(SimdPath::kAvx2).block_add);
  EXPECT_EQ(SelectBlockAdd16(SimdPath::kAuto), available.front().block_add16);
  EXPECT_EQ(SelectBlockAdd8(SimdPath::kAuto), available.front().block_add8);
  EXPECT_EQ(SelectBlockAdd8(SimdPath::kPortable), available.back().block_add8);
  EXPECT_EQ(SelectBatchAdd(SimdPath::kAuto), available.front().batch_add);
  EXPECT_EQ(SelectBatchAdd16(SimdPath::kPortable), available.back().batch_add16);
}

}  // namespace
}  // namespace sddpg::runtime::kernels
