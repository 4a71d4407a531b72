// Synapse-memory accounting against chunk costs worked out by hand from
// nengo-loihi's bits_per_axon: per chunk of <= 64 entries,
// n * (wgtBits + dlyBits + tagBits [+ idxBits if sparse]) + 4 + 6, rounded up
// to a multiple of 64.
#include "sddpg/loihi_model/synapse_memory.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <numeric>
#include <vector>

namespace sddpg::loihi {
namespace {

static_assert(ChunkBits(64, 8) == 576);  // 64 * 8 + 10 = 522 -> 576

std::int64_t Bits(std::int64_t n, int wbits, SynapseEncoding enc, int max_index, int delay_bits = 0,
                  int tag_bits = 0) {
  const StatusOr<std::int64_t> r = SynapseListBits(n, wbits, enc, max_index, delay_bits, tag_bits);
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  return r.ok() ? *r : -1;
}

TEST(IndexBitsTest, SmallestMapEntryCoveringTheIndex) {
  // ceil(log2(max + 1)) rounded up to {0, 6, 7, ..., 12}.
  EXPECT_EQ(*IndexBits(0), 0);
  EXPECT_EQ(*IndexBits(1), 6);
  EXPECT_EQ(*IndexBits(63), 6);
  EXPECT_EQ(*IndexBits(64), 7);
  EXPECT_EQ(*IndexBits(127), 7);
  EXPECT_EQ(*IndexBits(128), 8);
  EXPECT_EQ(*IndexBits(255), 8);
  EXPECT_EQ(*IndexBits(256), 9);
  EXPECT_EQ(*IndexBits(1023), 10);
  EXPECT_EQ(*IndexBits(2048), 12);
  EXPECT_EQ(*IndexBits(4095), 12);
}

TEST(IndexBitsTest, OutsideTheEncodableRange) {
  const StatusOr<int> big = IndexBits(4096);
  ASSERT_FALSE(big.ok());
  EXPECT_EQ(big.status().code(), StatusCode::kOutOfRange);
  EXPECT_NE(big.status().message().find("synapse index 4096"), std::string::npos);
  const StatusOr<int> neg = IndexBits(-1);
  ASSERT_FALSE(neg.ok());
  EXPECT_EQ(neg.status().code(), StatusCode::kInvalidArgument);
}

TEST(SynapseListBitsTest, DenseHandWorked) {
  using E = SynapseEncoding;
  // 256 dense 8-bit: 4 chunks of 64 -> 4 * 576 = 2304.
  EXPECT_EQ(Bits(256, 8, E::kDense, 0), 2304);
  EXPECT_EQ(Bits(64, 8, E::kDense, 0), 576);
  // 65: 576 + (1 * 8 + 10 = 18 -> 64) = 640.
  EXPECT_EQ(Bits(65, 8, E::kDense, 0), 640);
  // 24 (the SDDPG input layer): 24 * 8 + 10 = 202 -> 256.
  EXPECT_EQ(Bits(24, 8, E::kDense, 0), 256);
  // 2: 16 + 10 = 26 -> 64.
  EXPECT_EQ(Bits(2, 8, E::kDense, 0), 64);
  // 6 entries of 9 bits = 54, +10 = 64 exactly: no rounding.
  EXPECT_EQ(Bits(6, 6, E::kDense, 0, /*delay_bits=*/3), 64);
  // 64 with 3 delay bits: 64 * 11 + 10 = 714 -> 768.
  EXPECT_EQ(Bits(64, 8, E::kDense, 0, 3), 768);
  EXPECT_EQ(Bits(0, 8, E::kDense, 0), 0);
  // Dense ignores max_index.
  EXPECT_EQ(Bits(24, 8, E::kDense, 4000), 256);
}

TEST(SynapseListBitsTest, SparseHandWorked) {
  using E = SynapseEncoding;
  // 10 entries, max index 100 -> 7 idx bits: 10 * 15 + 10 = 160 -> 192.
  EXPECT_EQ(Bits(10, 8, E::kSparse, 100), 192);
  // 256 entries, max index 255 -> 8 idx bits: chunk 64 * 16 + 10 = 1034 -> 1088; x4 = 4352.
  EXPECT_EQ(Bits(256, 8, E::kSparse, 255), 4352);
  // Max index 0 costs no idx bits: same as dense.
  EXPECT_EQ(Bits(5, 8, E::kSparse, 0), Bits(5, 8, E::kDense, 0));
  // 4-bit weights, 2 tag bits, idx 1023 -> 10: 3 * 16 + 10 = 58 -> 64.
  EXPECT_EQ(Bits(3, 4, E::kSparse, 1023, 0, 2), 64);
}

TEST(SynapseListBitsTest, RejectsBadArguments) {
  struct Case {
    StatusOr<std::int64_t> result;
    StatusCode code;
    const char* substring;
  };
  const Case cases[] = {
      {SynapseListBits(10, 7, SynapseEncoding::kDense, 0), StatusCode::kInvalidArgument,
       "weight bits 7"},
      {SynapseListBits(-1, 8, SynapseEncoding::kDense, 0), StatusCode::kInvalidArgument,
       "synapse count -1"},
      {SynapseListBits(10, 8, SynapseEncoding::kSparse, 4096), StatusCode::kOutOfRange,
       "synapse index 4096"},
      {SynapseListBits(10, 8, static_cast<SynapseEncoding>(9), 0), StatusCode::kInvalidArgument,
       "synapse encoding 9"},
      {SynapseListBits(10, 8, SynapseEncoding::kDense, 0, 16, 0), StatusCode::kInvalidArgument,
       "delay bits 16"},
  };
  for (const Case& c : cases) {
    ASSERT_FALSE(c.result.ok()) << c.substring;
    EXPECT_EQ(c.result.status().code(), c.code) << c.substring;
    EXPECT_NE(c.result.status().message().find(c.substring), std::string::npos)
        << c.result.status().message();
  }
}

TEST(ChooseEncodingTest, ConsecutiveTargetsGoDense) {
  const std::vector<std::int32_t> t = {5, 6, 7, 8};
  const StatusOr<EncodingChoice> c = ChooseSynapseEncoding(t, 8);
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  EXPECT_EQ(c->encoding, SynapseEncoding::kDense);
  EXPECT_EQ(c->bits, 64);  // 4 * 8 + 10 = 42 -> 64
  ASSERT_TRUE(c->dense_bits.has_value());
  EXPECT_EQ(*c->dense_bits, 64);
  EXPECT_EQ(c->sparse_bits, 128);  // span 3 -> 6 idx bits: 4 * 14 + 10 = 66 -> 128
  EXPECT_EQ(c->base, 5);
}

TEST(ChooseEncodingTest, FullLayerFanOut) {
  std::vector<std::int32_t> t(256);
  std::iota(t.begin(), t.end(), 0);
  const StatusOr<EncodingChoice> c = ChooseSynapseEncoding(t, 8);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->encoding, SynapseEncoding::kDense);
  EXPECT_EQ(c->bits, 2304);
  EXPECT_EQ(c->sparse_bits, 4352);
}

TEST(ChooseEncodingTest, GapsOrDisorderForceSparse) {
  const std::vector<std::int32_t> gaps = {10, 12, 14};
  const StatusOr<EncodingChoice> g = ChooseSynapseEncoding(gaps, 8);
  ASSERT_TRUE(g.ok());
  EXPECT_EQ(g->encoding, SynapseEncoding::kSparse);
  EXPECT_FALSE(g->dense_bits.has_value());
  EXPECT_EQ(g->bits, 64);  // span 4 -> 6 idx bits: 3 * 14 + 10 = 52 -> 64
  EXPECT_EQ(g->base, 10);
  const std::vector<std::int32_t> desc = {7, 6, 5};
  const StatusOr<EncodingChoice> d = ChooseSynapseEncoding(desc, 8);
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d->encoding, SynapseEncoding::kSparse);
  EXPECT_EQ(d->base, 5);
}

TEST(ChooseEncodingTest, EmptyAndInvalidLists) {
  const StatusOr<EncodingChoice> e = ChooseSynapseEncoding({}, 8);
  ASSERT_TRUE(e.ok());
  EXPECT_EQ(e->bits, 0);
  EXPECT_EQ(e->encoding, SynapseEncoding::kDense);

  const std::vector<std::int32_t> neg = {3, -1};
  const StatusOr<EncodingChoice> n = ChooseSynapseEncoding(neg, 8);
  ASSERT_FALSE(n.ok());
  EXPECT_EQ(n.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(n.status().message().find("entry 1"), std::string::npos);

  const std::vector<std::int32_t> wide = {0, 5000};
  const StatusOr<EncodingChoice> w = ChooseSynapseEncoding(wide, 8);
  ASSERT_FALSE(w.ok());
  EXPECT_EQ(w.status().code(), StatusCode::kOutOfRange);

  const std::vector<std::int32_t> ok = {1, 2};
  const StatusOr<EncodingChoice> b = ChooseSynapseEncoding(ok, 7);
  ASSERT_FALSE(b.ok());
  EXPECT_EQ(b.status().code(), StatusCode::kInvalidArgument);
  EXPECT_FALSE(ChooseSynapseEncoding({}, 7).ok());
}

}  // namespace
}  // namespace sddpg::loihi
