#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "sddpg/x86_host/channel.h"
#include "sddpg/x86_host/decoder.h"
#include "sddpg/x86_host/encoder.h"

namespace sddpg::x86_host {
namespace {

TEST(Xoshiro256Test, KnownFirstOutputsForSeedZero) {
  // xoshiro256** seeded by SplitMix64(0): the first two outputs, computed
  // with a separate Python transcription of the published reference
  // algorithms (prng.di.unimi.it), not with this code.
  Xoshiro256 rng(0);
  EXPECT_EQ(rng.Next(), 0x99ec5f36cb75f2b4ull);
  EXPECT_EQ(rng.Next(), 0xbf6e1f784956452aull);
}

TEST(Xoshiro256Test, SameSeedSameStream) {
  Xoshiro256 a(123), b(123), c(124);
  bool any_differs = false;
  for (int i = 0; i < 100; ++i) {
    const auto x = a.Next();
    EXPECT_EQ(x, b.Next());
    any_differs = any_differs || x != c.Next();
  }
  EXPECT_TRUE(any_differs);
}

TEST(PoissonEncoderTest, EmpiricalRateWithinThreeSigma) {
  for (const float p : {0.01f, 0.37f, 0.99f}) {
    PoissonEncoder encoder(2026, RateQuantization::kFullPrecision);
    constexpr int kDraws = 1000000;
    std::vector<float> probabilities(1, p);
    std::vector<std::uint8_t> spikes(1);
    long count = 0;
    for (int i = 0; i < kDraws; ++i) {
      encoder.Encode(probabilities, spikes);
      count += spikes[0];
    }
    const double rate = static_cast<double>(count) / kDraws;
    const double sigma = std::sqrt(double{p} * (1 - p) / kDraws);
    EXPECT_NEAR(rate, p, 3 * sigma) << "p = " << p;
  }
}

TEST(PoissonEncoderTest, ZeroNeverSpikesOneAlwaysDoes) {
  PoissonEncoder encoder(7);
  const std::vector<float> probabilities = {0.0f, 1.0f};
  std::vector<std::uint8_t> spikes(2);
  for (int i = 0; i < 100000; ++i) {
    encoder.Encode(probabilities, spikes);
    ASSERT_EQ(spikes[0], 0);
    ASSERT_EQ(spikes[1], 1);
  }
}

TEST(PoissonEncoderTest, QuantizesToHundredthsLikeTheReference) {
  const PoissonEncoder hundredths(1);
  EXPECT_DOUBLE_EQ(hundredths.EffectiveRate(0.374), 0.37);
  EXPECT_DOUBLE_EQ(hundredths.EffectiveRate(0.376), 0.38);
  EXPECT_DOUBLE_EQ(hundredths.EffectiveRate(0.004), 0.0);
  const PoissonEncoder full(1, RateQuantization::kFullPrecision);
  EXPECT_DOUBLE_EQ(full.EffectiveRate(0.374), 0.374);
}

TEST(PoissonEncoderTest, SameSeedSameSpikes) {
  PoissonEncoder a(99), b(99);
  const std::vector<float> p(24, 0.5f);
  std::vector<std::uint8_t> sa(24), sb(24);
  for (int t = 0; t < 50; ++t) {
    a.Encode(p, sa);
    b.Encode(p, sb);
    ASSERT_EQ(sa, sb);
  }
}

TEST(RateDecoderTest, CountsToWheelSpeedsByHand) {
  RateDecoder decoder({}, 1);
  const std::vector<int> counts = {5, 0};
  const WheelCommand c = decoder.Decode(counts, 5);
  // left: action 1 -> 1 * 0.45 + 0.05 = 0.5 m/s; right: 0 -> 0.05 m/s.
  EXPECT_DOUBLE_EQ(c.left_mps, 0.5);
  EXPECT_DOUBLE_EQ(c.right_mps, 0.05);
  EXPECT_DOUBLE_EQ(c.linear_mps, 0.275);
  EXPECT_DOUBLE_EQ(c.angular_radps, (0.05 - 0.5) / 0.25);  // -1.8 rad/s: turning right
  const WheelCommand half = decoder.Decode(std::vector<int>{2, 3}, 5);
  EXPECT_DOUBLE_EQ(half.left_action, 0.4);
  EXPECT_DOUBLE_EQ(half.right_mps, 0.6 * 0.45 + 0.05);
}

// A sigmoid pair goes through the same mapping: 0.25 -> 0.25 * 0.45 + 0.05.
TEST(RateDecoderTest, ActionsDecodeLikeCounts) {
  RateDecoder decoder({}, 1);
  const WheelCommand c = decoder.DecodeActions(0.25, 1.0);
  EXPECT_DOUBLE_EQ(c.left_mps, 0.1625);
  EXPECT_DOUBLE_EQ(c.right_mps, 0.5);
  EXPECT_DOUBLE_EQ(c.angular_radps, (0.5 - 0.1625) / 0.25);
  const WheelCommand same = decoder.Decode(std::vector<int>{2, 3}, 5);
  const WheelCommand direct = decoder.DecodeActions(0.4, 0.6);
  EXPECT_DOUBLE_EQ(same.left_mps, direct.left_mps);
  EXPECT_DOUBLE_EQ(same.right_mps, direct.right_mps);
  EXPECT_DOUBLE_EQ(decoder.DecodeActions(1.7, -0.2).left_action, 1.0);  // clipped
}

TEST(RateDecoderTest, NoiseIsSeededAndClipped) {
  DecoderConfig config;
  config.action_noise = 0.5;
  RateDecoder a(config, 3), b(config, 3);
  bool clipped_low = false, clipped_high = false;
  for (int i = 0; i < 1000; ++i) {
    const WheelCommand x = a.Decode(std::vector<int>{0, 5}, 5);
    const WheelCommand y = b.Decode(std::vector<int>{0, 5}, 5);
    ASSERT_EQ(x.left_action, y.left_action);
    ASSERT_GE(x.left_action, 0.0);
    ASSERT_LE(x.right_action, 1.0);
    clipped_low = clipped_low || x.left_action == 0.0;
    clipped_high = clipped_high || x.right_action == 1.0;
  }
  EXPECT_TRUE(clipped_low && clipped_high);
}

TEST(ChannelTest, PacksFourSevenBitFieldsPerWord) {
  // 0.01 -> 1, 0.5 -> 50, 1.0 -> 100, 0.37 -> 37; fifth input 0.02 -> 2.
  const std::vector<float> p = {0.01f, 0.5f, 1.0f, 0.37f, 0.02f};
  std::vector<std::uint32_t> words(PackedWords(5));
  ASSERT_EQ(words.size(), 2u);
  PackProbabilities(p, words);
  EXPECT_EQ(words[0], 1u | (50u << 7) | (100u << 14) | (37u << 21));
  EXPECT_EQ(words[1], 2u);
  std::vector<float> back(5);
  ASSERT_TRUE(UnpackProbabilities(words, back).ok());
  EXPECT_FLOAT_EQ(back[1], 0.5f);
  EXPECT_FLOAT_EQ(back[2], 1.0f);
  EXPECT_EQ(PackedWords(24), 6);
}

TEST(ChannelTest, CorruptWordsAreRefused) {
  std::vector<float> back(4);
  const std::vector<std::uint32_t> over = {101u};
  EXPECT_EQ(UnpackProbabilities(over, back).code(), StatusCode::kDataLoss);
  const std::vector<std::uint32_t> top = {1u << 30};
  EXPECT_EQ(UnpackProbabilities(top, back).code(), StatusCode::kDataLoss);
}

}  // namespace
}  // namespace sddpg::x86_host
