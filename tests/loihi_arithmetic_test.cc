// Compartment arithmetic against hand-worked values and edge cases. Every
// expected number below is computed in the comment next to it from the
// LOIHI.md formulas, not taken from the code under test.
#include "sddpg/loihi_model/arithmetic.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cfenv>
#include <cmath>
#include <cstdint>
#include <limits>

namespace sddpg::loihi {
namespace {

// The hot functions are constexpr: check a few at compile time as well.
static_assert(DecayCurrent(-3, 2047) == -1);
static_assert(WrapQ(kQMax + std::int64_t{1}) == kQMin);
static_assert(SynapticInput(100, 0) == 6400);
static_assert(ComputeVoltageLimits(0, 0, ArithmeticMode::kNengoLoihi) == VoltageLimits{0, 511});

TEST(WrapTest, RangesAreTwosComplement) {
  EXPECT_EQ(kQMin, -2097152);  // -2^21
  EXPECT_EQ(kQMax, 2097151);   // 2^21 - 1
  EXPECT_EQ(kUMin, -8388608);  // -2^23
  EXPECT_EQ(kUMax, 8388607);   // 2^23 - 1
}

TEST(WrapTest, QWrapsAt21BitsPlusSign) {
  EXPECT_EQ(WrapQ(0), 0);
  EXPECT_EQ(WrapQ(2097151), 2097151);    // 2^21 - 1 stays
  EXPECT_EQ(WrapQ(2097152), -2097152);   // 2^21 - 1 + 1 -> -2^21
  EXPECT_EQ(WrapQ(-2097152), -2097152);  // -2^21 stays
  EXPECT_EQ(WrapQ(-2097153), 2097151);   // -2^21 - 1 -> 2^21 - 1
  EXPECT_EQ(WrapQ(4194304 + 7), 7);      // 2^22 + 7 -> 7 (modulo 2^22)
  EXPECT_EQ(WrapQ(-1), -1);
}

TEST(WrapTest, UWrapsAt23BitsPlusSign) {
  EXPECT_EQ(WrapU(8388607), 8388607);
  EXPECT_EQ(WrapU(8388608), -8388608);  // 2^23 -> -2^23
  EXPECT_EQ(WrapU(-8388609), 8388607);
  EXPECT_EQ(WrapU(16777216 + 5), 5);  // 2^24 + 5
  // A 64-bit sum far outside the range wraps like the sum of wrapped parts.
  const std::int64_t big = std::int64_t{3} * 16777216 * 1000 + 12345;
  EXPECT_EQ(WrapU(big), 12345);
}

TEST(DecayTest, CurrentHasImplicitPlusOne) {
  // dU = 2047 retains 4096 - 1 - 2047 = 2048: 3 * 2048 >> 12 = 1, sign restored.
  EXPECT_EQ(DecayCurrent(-3, 2047), -1);
  EXPECT_EQ(DecayCurrent(3, 2047), 1);
  // dU = 4095 retains 0: clears u.
  EXPECT_EQ(DecayCurrent(8388607, 4095), 0);
  EXPECT_EQ(DecayCurrent(-8388608, 4095), 0);
  // dU = 0 retains 4095/4096: 4096 -> 4095; 1 -> 4095 >> 12 = 0.
  EXPECT_EQ(DecayCurrent(4096, 0), 4095);
  EXPECT_EQ(DecayCurrent(-4096, 0), -4095);
  EXPECT_EQ(DecayCurrent(1, 0), 0);
  // Toward zero, not floor: floor(-4095 / 4096) would be -1.
  EXPECT_EQ(DecayCurrent(-1, 0), 0);
  // 8388607 * 4095 = 34351345665; / 4096 = 8386559.0002 -> 8386559.
  EXPECT_EQ(DecayCurrent(8388607, 0), 8386559);
  // The reference's dU = 2048 retains 2047: 6400 * 2047 = 13100800; / 4096 = 3198.4 -> 3198.
  EXPECT_EQ(DecayCurrent(6400, 2048), 3198);
  EXPECT_EQ(DecayCurrent(0, 1234), 0);
}

TEST(DecayTest, VoltageHasNoOffset) {
  EXPECT_EQ(DecayVoltage(12345, 0), 12345);  // dV = 0 keeps v
  EXPECT_EQ(DecayVoltage(-12345, 0), -12345);
  // dV = 1024 retains 3072: 7 * 3072 = 21504 >> 12 = 5 (5.25); floor would give -6.
  EXPECT_EQ(DecayVoltage(-7, 1024), -5);
  EXPECT_EQ(DecayVoltage(7, 1024), 5);
  // dV = 2048: 5 * 2048 = 10240 >> 12 = 2.
  EXPECT_EQ(DecayVoltage(-5, 2048), -2);
  // dV = 4095 retains 1/4096: 8191 -> 1, -8191 -> -1, 4095 -> 0.
  EXPECT_EQ(DecayVoltage(8191, 4095), 1);
  EXPECT_EQ(DecayVoltage(-8191, 4095), -1);
  EXPECT_EQ(DecayVoltage(4095, 4095), 0);
  // Extreme int32 inputs do not overflow the product.
  EXPECT_EQ(DecayVoltage(std::numeric_limits<std::int32_t>::min(), 0),
            std::numeric_limits<std::int32_t>::min());
}

TEST(DecayTest, EffectiveFactors) {
  EXPECT_DOUBLE_EQ(EffectiveCurrentDecay(2047), 0.5);
  EXPECT_DOUBLE_EQ(EffectiveCurrentDecay(2048), 2047.0 / 4096.0);
  EXPECT_DOUBLE_EQ(EffectiveCurrentDecay(4095), 0.0);
  EXPECT_DOUBLE_EQ(EffectiveCurrentDecay(0), 4095.0 / 4096.0);
  EXPECT_DOUBLE_EQ(EffectiveVoltageDecay(1024), 0.75);
  EXPECT_DOUBLE_EQ(EffectiveVoltageDecay(0), 1.0);
  EXPECT_DOUBLE_EQ(EffectiveVoltageDecay(4095), 1.0 / 4096.0);
}

TEST(DecayDesignTest, NearestSettings) {
  EXPECT_EQ(*DecayUFromFactor(0.5), 2047);              // 2048/4096 exact
  EXPECT_EQ(*DecayUFromFactor(2047.0 / 4096.0), 2048);  // the reference's setting
  EXPECT_EQ(*DecayUFromFactor(0.0), 4095);
  EXPECT_EQ(*DecayUFromFactor(1.0), 0);  // best is 4095/4096
  // 0.3 * 4096 = 1228.8 -> 1229 retained -> dU = 4095 - 1229 = 2866.
  EXPECT_EQ(*DecayUFromFactor(0.3), 2866);
  EXPECT_EQ(*DecayVFromFactor(0.75), 1024);  // 3072/4096 exact
  EXPECT_EQ(*DecayVFromFactor(1.0), 0);
  EXPECT_EQ(*DecayVFromFactor(0.0), 4095);  // best is 1/4096
  // 0.3 * 4096 = 1228.8 -> 1229 retained -> dV = 4096 - 1229 = 2867.
  EXPECT_EQ(*DecayVFromFactor(0.3), 2867);
}

TEST(DecayDesignTest, RejectsFactorsOutsideUnitInterval) {
  for (double bad : {-0.01, 1.01, std::nan(""), std::numeric_limits<double>::infinity()}) {
    const StatusOr<int> u = DecayUFromFactor(bad);
    ASSERT_FALSE(u.ok());
    EXPECT_EQ(u.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(u.status().message().find("current decay factor"), std::string::npos);
    EXPECT_NE(u.status().message().find("outside [0, 1]"), std::string::npos);
    const StatusOr<int> v = DecayVFromFactor(bad);
    ASSERT_FALSE(v.ok());
    EXPECT_EQ(v.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(v.status().message().find("voltage decay factor"), std::string::npos);
  }
}

TEST(ThresholdBiasTest, MantissaTimesPowerOfTwo) {
  EXPECT_EQ(VthFromMant(0), 0);
  EXPECT_EQ(VthFromMant(1), 64);
  EXPECT_EQ(VthFromMant(64), 4096);
  EXPECT_EQ(VthFromMant(131071), 8388544);  // (2^17 - 1) * 64
  EXPECT_EQ(BiasFromMantExp(-3, 2), -12);
  EXPECT_EQ(BiasFromMantExp(4095, 7), 524160);
  EXPECT_EQ(BiasFromMantExp(-4096, 7), -524288);
  EXPECT_EQ(BiasFromMantExp(25, 0), 25);
}

TEST(ThresholdBiasTest, BiasToMantExpPicksSmallestExponent) {
  EXPECT_EQ(*BiasToMantExp(0), (BiasMantExp{0, 0}));
  EXPECT_EQ(*BiasToMantExp(4095), (BiasMantExp{4095, 0}));
  EXPECT_EQ(*BiasToMantExp(-4095), (BiasMantExp{-4095, 0}));
  EXPECT_EQ(*BiasToMantExp(4096), (BiasMantExp{2048, 1}));  // 4096 > 4095 -> e = 1
  EXPECT_EQ(*BiasToMantExp(4097), (BiasMantExp{2048, 1}));  // 2048.5 -> even 2048
  EXPECT_EQ(*BiasToMantExp(4099), (BiasMantExp{2050, 1}));  // 2049.5 -> even 2050
  EXPECT_EQ(*BiasToMantExp(-4097), (BiasMantExp{-2048, 1}));
  EXPECT_EQ(*BiasToMantExp(8190), (BiasMantExp{4095, 1}));    // 4095 * 2
  EXPECT_EQ(*BiasToMantExp(8191), (BiasMantExp{2048, 2}));    // > 8190 -> e = 2; 2047.75 -> 2048
  EXPECT_EQ(*BiasToMantExp(524160), (BiasMantExp{4095, 7}));  // 4095 * 128
  EXPECT_EQ(*BiasToMantExp(-524160), (BiasMantExp{-4095, 7}));
}

TEST(ThresholdBiasTest, BiasTooLargeIsOutOfRange) {
  for (std::int64_t bad : {std::int64_t{524161}, std::int64_t{-524161}, std::int64_t{1} << 40}) {
    const auto r = BiasToMantExp(bad);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.status().code(), StatusCode::kOutOfRange);
    EXPECT_NE(r.status().message().find("524160"), std::string::npos);
  }
}

TEST(VoltageLimitTest, NengoLoihiAndLava) {
  using M = ArithmeticMode;
  EXPECT_EQ(ComputeVoltageLimits(0, 0, M::kNengoLoihi), (VoltageLimits{0, 511}));
  EXPECT_EQ(ComputeVoltageLimits(10, 3, M::kNengoLoihi), (VoltageLimits{-1023, 32767}));
  EXPECT_EQ(ComputeVoltageLimits(23, 7, M::kNengoLoihi), (VoltageLimits{-8388607, 8388607}));
  EXPECT_EQ(ComputeVoltageLimits(0, 0, M::kLava), (VoltageLimits{-8388607, 8388607}));
}

TEST(WeightFormatTest, BitsMapAndSteps) {
  EXPECT_EQ(RealWeightBits(0), 0);
  EXPECT_EQ(RealWeightBits(6), 6);
  EXPECT_EQ(RealWeightBits(7), 8);
  EXPECT_EQ(RealWeightBits(8), -1);
  EXPECT_EQ(RealWeightBits(-1), -1);
  EXPECT_EQ(WeightBitsCode(8), 7);
  EXPECT_EQ(WeightBitsCode(7), -1);
  EXPECT_FALSE(IsValidWeightBits(7));
  EXPECT_TRUE(IsValidWeightBits(0));
  // 2^(8 - bits + isMixed)
  EXPECT_EQ(WeightQuantStep(8, SignMode::kExcitatory), 1);
  EXPECT_EQ(WeightQuantStep(8, SignMode::kMixed), 2);
  EXPECT_EQ(WeightQuantStep(6, SignMode::kInhibitory), 4);
  EXPECT_EQ(WeightQuantStep(6, SignMode::kMixed), 8);
  EXPECT_EQ(WeightQuantStep(0, SignMode::kExcitatory), 256);
}

TEST(WeightFormatTest, RepresentableRanges) {
  EXPECT_EQ(RepresentableWeights(8, SignMode::kExcitatory), (WeightRange{0, 255}));
  EXPECT_EQ(RepresentableWeights(8, SignMode::kInhibitory), (WeightRange{-255, 0}));
  EXPECT_EQ(RepresentableWeights(8, SignMode::kMixed), (WeightRange{-254, 254}));  // 127 * 2
  EXPECT_EQ(RepresentableWeights(6, SignMode::kMixed), (WeightRange{-248, 248}));  // 31 * 8
  EXPECT_EQ(RepresentableWeights(1, SignMode::kExcitatory), (WeightRange{0, 128}));
  EXPECT_EQ(RepresentableWeights(1, SignMode::kMixed), (WeightRange{0, 0}));
  EXPECT_TRUE(IsRepresentableWeight(254, 8, SignMode::kMixed));
  EXPECT_FALSE(IsRepresentableWeight(253, 8, SignMode::kMixed));
  EXPECT_FALSE(IsRepresentableWeight(-1, 8, SignMode::kExcitatory));
  EXPECT_TRUE(IsRepresentableWeight(-255, 8, SignMode::kInhibitory));
}

TEST(WeightQuantizeTest, RoundingModes) {
  using R = WeightRounding;
  constexpr SignMode kExc = SignMode::kExcitatory;
  constexpr SignMode kMix = SignMode::kMixed;
  auto q = [](double w, SignMode mode, R r) { return QuantizeWeight(w, 8, mode, r); };
  EXPECT_EQ(q(100.4, kExc, R::kNearestEven), (QuantizedWeight{100, false}));
  EXPECT_EQ(q(100.5, kExc, R::kNearestEven), (QuantizedWeight{100, false}));  // tie -> even
  EXPECT_EQ(q(101.5, kExc, R::kNearestEven), (QuantizedWeight{102, false}));
  EXPECT_EQ(q(100.9, kExc, R::kTowardZero), (QuantizedWeight{100, false}));
  // Mixed 8-bit, step 2: 101 / 2 = 50.5 -> 50 -> 100; 103 / 2 = 51.5 -> 52 -> 104.
  EXPECT_EQ(q(101, kMix, R::kNearestEven).value, 100);
  EXPECT_EQ(q(103, kMix, R::kNearestEven).value, 104);
  EXPECT_EQ(q(-103, kMix, R::kNearestEven).value, -104);
  EXPECT_EQ(q(-103, kMix, R::kTowardZero).value, -102);  // -51.5 -> -51
  EXPECT_EQ(q(-103, kMix, R::kFloor).value, -104);       // -51.5 -> -52
  EXPECT_EQ(q(-101, kMix, R::kFloor).value, -102);       // -50.5 -> -51
  EXPECT_EQ(q(-0.4, SignMode::kInhibitory, R::kNearestEven), (QuantizedWeight{0, false}));
}

TEST(WeightQuantizeTest, ClipsToFormatAndSaysSo) {
  using R = WeightRounding;
  auto q = [](double w, int bits, SignMode mode, R r) { return QuantizeWeight(w, bits, mode, r); };
  EXPECT_EQ(q(300, 8, SignMode::kExcitatory, R::kNearestEven), (QuantizedWeight{255, true}));
  EXPECT_EQ(q(300, 8, SignMode::kMixed, R::kNearestEven), (QuantizedWeight{254, true}));
  EXPECT_EQ(q(-300, 8, SignMode::kMixed, R::kFloor), (QuantizedWeight{-254, true}));
  EXPECT_EQ(q(-300, 8, SignMode::kInhibitory, R::kTowardZero), (QuantizedWeight{-255, true}));
  EXPECT_EQ(q(-5, 8, SignMode::kExcitatory, R::kNearestEven), (QuantizedWeight{0, true}));  // sign
  EXPECT_EQ(q(5, 8, SignMode::kInhibitory, R::kNearestEven), (QuantizedWeight{0, true}));
  EXPECT_EQ(q(std::nan(""), 8, SignMode::kMixed, R::kNearestEven), (QuantizedWeight{0, false}));
  EXPECT_EQ(q(std::numeric_limits<double>::infinity(), 8, SignMode::kExcitatory, R::kNearestEven),
            (QuantizedWeight{255, true}));
  EXPECT_EQ(q(-1e300, 6, SignMode::kMixed, R::kNearestEven), (QuantizedWeight{-248, true}));
  // At the edge: 255.4 rounds to 255 (kept), 255.5 to 256 (clipped); mixed
  // 254.9 / 2 = 127.45 -> 127 (kept), 255 / 2 = 127.5 -> 128 (clipped).
  EXPECT_EQ(q(255.4, 8, SignMode::kExcitatory, R::kNearestEven), (QuantizedWeight{255, false}));
  EXPECT_EQ(q(255.5, 8, SignMode::kExcitatory, R::kNearestEven), (QuantizedWeight{255, true}));
  EXPECT_EQ(q(255.9, 8, SignMode::kExcitatory, R::kTowardZero), (QuantizedWeight{255, false}));
  EXPECT_EQ(q(254.9, 8, SignMode::kMixed, R::kNearestEven), (QuantizedWeight{254, false}));
  EXPECT_EQ(q(255, 8, SignMode::kMixed, R::kNearestEven), (QuantizedWeight{254, true}));
}

// The compiler's hoisted quantizer against libm's rounding (std::nearbyint
// in the default ties-to-even mode, std::trunc, std::floor) on a sweep that
// covers every tie, both signs, the clipping edges and every format.
TEST(WeightQuantizeTest, QuantizerMatchesLibmRoundingOnEveryFormat) {
  ASSERT_EQ(std::fegetround(), FE_TONEAREST);
  using R = WeightRounding;
  for (const int bits : {1, 2, 3, 4, 5, 6, 8}) {
    for (const SignMode mode : {SignMode::kExcitatory, SignMode::kInhibitory, SignMode::kMixed}) {
      const WeightRange range = RepresentableWeights(bits, mode);
      const double step = WeightQuantStep(bits, mode);
      for (const R rounding : {R::kNearestEven, R::kTowardZero, R::kFloor}) {
        const WeightQuantizer quantize(bits, mode, rounding);
        for (int i = -1200; i <= 1200; ++i) {
          const double w = i * 0.25;  // quarter steps of 1: every x.5 tie of step 1 and 2
          const double x = w / step;
          const double k = rounding == R::kNearestEven  ? std::nearbyint(x)
                           : rounding == R::kTowardZero ? std::trunc(x)
                                                        : std::floor(x);
          const double expected_unclipped = k * step;
          const std::int32_t expected = static_cast<std::int32_t>(
              std::clamp<double>(expected_unclipped, range.min, range.max));
          const QuantizedWeight got = quantize(w);
          ASSERT_EQ(got.value, expected) << "w " << w << " bits " << bits;
          ASSERT_EQ(got.clipped, expected_unclipped < range.min || expected_unclipped > range.max)
              << "w " << w << " bits " << bits;
          ASSERT_EQ(QuantizeWeight(w, bits, mode, rounding), got);
        }
      }
    }
  }
}

TEST(WeightQuantizeTest, MantissaRounding) {
  using R = WeightRounding;
  // The SDDPG reference's layer 1 threshold: 255 / 0.4228324 * 0.5 = 301.54.
  EXPECT_EQ(QuantizeMantissa(301.54, R::kNearestEven), 302);
  EXPECT_EQ(QuantizeMantissa(301.54, R::kTowardZero), 301);
  EXPECT_EQ(QuantizeMantissa(127.5, R::kNearestEven), 128);  // ties away from zero
  EXPECT_EQ(QuantizeMantissa(-1.5, R::kTowardZero), -1);
  EXPECT_EQ(QuantizeMantissa(-1.5, R::kFloor), -2);
  // Out-of-range reals stay defined and out of range (the caller refuses them).
  EXPECT_GT(QuantizeMantissa(1e300, R::kTowardZero), kVthMantMax);
  EXPECT_LT(QuantizeMantissa(-1e300, R::kNearestEven), 0);
  EXPECT_EQ(QuantizeMantissa(std::nan(""), R::kFloor), 0);
}

TEST(WeightQuantizeTest, LavaWeightPath) {
  // Examples of the golden README (8-bit mixed): 127 -> 126, -255 -> -256,
  // 1.5 -> 0, 3.5 -> 2; 1-bit mixed holds {-256, 0}.
  EXPECT_EQ(LavaQuantizeWeight(127, 8, SignMode::kMixed), 126);
  EXPECT_EQ(LavaQuantizeWeight(-255, 8, SignMode::kMixed), -256);
  EXPECT_EQ(LavaQuantizeWeight(1.5, 8, SignMode::kMixed), 0);
  EXPECT_EQ(LavaQuantizeWeight(3.5, 8, SignMode::kMixed), 2);
  EXPECT_EQ(LavaQuantizeWeight(-1, 1, SignMode::kMixed), -256);
  // Toward zero first, then floor: -2.5 -> -2 -> -2 (the real's floor is -4).
  EXPECT_EQ(LavaQuantizeWeight(-2.5, 8, SignMode::kMixed), -2);
  // Magnitudes: inhibitory -3 at 7 bits (step 2) -> -2; wrong signs clip to 0.
  EXPECT_EQ(LavaQuantizeWeight(-3, 7, SignMode::kInhibitory), -2);
  EXPECT_EQ(LavaQuantizeWeight(-300, 8, SignMode::kInhibitory), -255);
  EXPECT_EQ(LavaQuantizeWeight(-3, 8, SignMode::kExcitatory), 0);
  EXPECT_EQ(LavaQuantizeWeight(300, 8, SignMode::kExcitatory), 255);
  EXPECT_EQ(LavaQuantizeWeight(std::nan(""), 8, SignMode::kMixed), 0);
}

TEST(WeightQuantizeTest, RoundWeightForExponentAsNengoLoihiWritesIt) {
  // Golden README examples: 254 at e = -2 (8-bit mixed) gives 63 * 64 per
  // spike, i.e. the chip weight 252; -254 gives -64 * 64 (weight -256).
  EXPECT_EQ(RoundWeightForExponent(254, 8, SignMode::kMixed, -2), 252);
  EXPECT_EQ(SynapticInput(252, -2), 63 * 64);
  EXPECT_EQ(RoundWeightForExponent(-254, 8, SignMode::kMixed, -2), -256);
  EXPECT_EQ(SynapticInput(-256, -2), -64 * 64);
  // -2 at e = -7: the mantissa -1 rounds to 0 (half-even of -1/64), so
  // nengo-loihi sends 0 where the plain floor shift gives -64.
  EXPECT_EQ(RoundWeightForExponent(-2, 8, SignMode::kMixed, -7), 0);
  EXPECT_EQ(SynapticInput(-2, -7), -64);
  // 2;2 at e = -2: each 2 -> mantissa 1 -> 1/2 rounds (half-even) to 0.
  EXPECT_EQ(RoundWeightForExponent(2, 8, SignMode::kMixed, -2), 0);
  // Exponents whose shift the format's dropped bits absorb keep w: 8-bit
  // mixed drops one bit, so e = -1 keeps 254; e >= 0 always keeps it.
  EXPECT_EQ(RoundWeightForExponent(254, 8, SignMode::kMixed, -1), 254);
  EXPECT_EQ(RoundWeightForExponent(7, 8, SignMode::kExcitatory, 3), 7);
  // 8-bit excitatory, 100 at e = -3: 12.5 rounds to 12 (even) -> 96.
  EXPECT_EQ(RoundWeightForExponent(100, 8, SignMode::kExcitatory, -3), 96);
}

TEST(SynapticInputTest, ExponentShifts) {
  EXPECT_EQ(SynapticInput(100, 0), 6400);  // 100 * 2^6
  EXPECT_EQ(SynapticInput(-100, 0), -6400);
  EXPECT_EQ(SynapticInput(255, 7), 2088960);    // 255 * 2^13
  EXPECT_EQ(SynapticInput(-256, 7), -2097152);  // -2^21, exactly q's minimum
  EXPECT_EQ(SynapticInput(120, 1), 15360);      // 120 * 2^7
  // wgtExp < 0 floors each synapse: 5 >> 1 = 2; -5 >> 1 = -3; -1 >> 7 = -1.
  EXPECT_EQ(SynapticInput(5, -1), 128);
  EXPECT_EQ(SynapticInput(-5, -1), -192);
  EXPECT_EQ(SynapticInput(1, -7), 0);
  EXPECT_EQ(SynapticInput(-1, -7), -64);
}

TEST(SynapticInputTest, PerSynapseAndAccumulatedRoundingDiffer) {
  // Two synapses of weight 5, wgtExp -1. nengo-loihi: (2 + 2) * 64 = 256.
  // Lava: floor(10 / 2) * 64 = 320.
  EXPECT_EQ(SynapticInput(5, -1) + SynapticInput(5, -1), 256);
  EXPECT_EQ(ScaleAccumulatedInput(10, -1), 320);
  EXPECT_EQ(ScaleAccumulatedInput(-5, -1), -192);
  // For wgtExp >= 0 they agree.
  EXPECT_EQ(ScaleAccumulatedInput(5 + 7, 2), SynapticInput(5, 2) + SynapticInput(7, 2));
  EXPECT_DOUBLE_EQ(WeightScale(0), 64.0);
  EXPECT_DOUBLE_EQ(WeightScale(-7), 0.5);
  EXPECT_DOUBLE_EQ(WeightScale(7), 8192.0);
}

// Profile used by the single-rule tests: u and v cleared each step (dU = 4095,
// dV = 4095 keeps |v| >> 12, i.e. 0 for these small values), vth = 64.
CompartmentProfile ClearingProfile() {
  CompartmentProfile p;
  p.decay_u = 4095;
  p.decay_v = 4095;
  p.vth_mant = 1;
  p.neg_vm_limit = 23;
  p.pos_vm_limit = 7;
  return p;
}

StepParams Params(const CompartmentProfile& p, ArithmeticMode mode = ArithmeticMode::kNengoLoihi) {
  StatusOr<StepParams> s = MakeStepParams(p, mode);
  EXPECT_TRUE(s.ok()) << s.status().ToString();
  return s.ok() ? *s : StepParams{};
}

TEST(StepTest, ThresholdIsStrict) {
  const StepParams p = Params(ClearingProfile());
  CompartmentState at;
  EXPECT_FALSE(StepCompartment(at, 64, p));  // v == vth does not spike
  EXPECT_EQ(at.v, 64);
  CompartmentState above;
  EXPECT_TRUE(StepCompartment(above, 65, p));  // vth + 1 does
  EXPECT_EQ(above.v, 0);                       // v reset
  EXPECT_EQ(above.u, 65);                      // u kept
  EXPECT_EQ(above.refractory, 0);              // R = 1: no hold
}

TEST(StepTest, ZeroThresholdSpikesOnAnyPositiveVoltage) {
  CompartmentProfile prof = ClearingProfile();
  prof.vth_mant = 0;
  const StepParams p = Params(prof);
  CompartmentState s;
  EXPECT_FALSE(StepCompartment(s, 0, p));
  EXPECT_TRUE(StepCompartment(s, 1, p));
}

TEST(StepTest, QWrapsBeforeEnteringU) {
  const StepParams p = Params(ClearingProfile());
  CompartmentState s;
  // q_sum = 2^21 wraps to -2^21; u = -2097152, v = -2097152 (vmin is -2^23 + 1).
  EXPECT_FALSE(StepCompartment(s, 2097152, p));
  EXPECT_EQ(s.u, -2097152);
  EXPECT_EQ(s.v, -2097152);
}

TEST(StepTest, UWrapsAt23Bits) {
  CompartmentProfile prof = ClearingProfile();
  prof.decay_u = 0;  // retains 4095/4096
  prof.vth_mant = kVthMantMax;
  const StepParams p = Params(prof);
  // decay(8388607) = 8386559 (see DecayTest); + 2049 = 8388608 = 2^23 -> -2^23.
  CompartmentState s{.u = 8388607, .v = 0, .refractory = 0};
  EXPECT_FALSE(StepCompartment(s, 2049, p));
  EXPECT_EQ(s.u, -8388608);
  EXPECT_EQ(s.v, -8388607);  // clipped at vmin = -2^23 + 1
}

TEST(StepTest, VoltageClipsAtBothLimits) {
  CompartmentProfile prof = ClearingProfile();
  prof.neg_vm_limit = 0;  // vmin = 0
  prof.pos_vm_limit = 0;  // vmax = 511
  prof.vth_mant = 8;      // vth = 512 > vmax: can never fire
  const StepParams p = Params(prof);
  CompartmentState s;
  EXPECT_FALSE(StepCompartment(s, 100000, p));
  EXPECT_EQ(s.v, 511);
  EXPECT_EQ(s.u, 100000);
  CompartmentState n;
  EXPECT_FALSE(StepCompartment(n, -100000, p));
  EXPECT_EQ(n.v, 0);
  EXPECT_EQ(n.u, -100000);

  // Lava's limits ignore the exponents: +-(2^23 - 1).
  const StepParams lava = Params(prof, ArithmeticMode::kLava);
  EXPECT_EQ(lava.vmin, -8388607);
  EXPECT_EQ(lava.vmax, 8388607);
  CompartmentState l;
  EXPECT_FALSE(StepCompartment(l, -100000, lava));
  EXPECT_EQ(l.v, -100000);
}

TEST(StepTest, RefractoryHoldsVoltageForRMinusOneSteps) {
  CompartmentProfile prof = ClearingProfile();
  prof.refract_delay = 3;
  const StepParams p = Params(prof);
  EXPECT_EQ(p.refract_hold, 2);
  // Constant q = 100 > vth = 64: spikes at 1, held at 2 and 3, spikes at 4, ...
  CompartmentState s;
  const bool expected[] = {true, false, false, true, false, false, true};
  for (int t = 0; t < 7; ++t) {
    EXPECT_EQ(StepCompartment(s, 100, p), expected[t]) << "step " << t + 1;
    EXPECT_EQ(s.v, 0) << "step " << t + 1;
    EXPECT_EQ(s.u, 100) << "step " << t + 1;
  }
}

TEST(StepTest, CurrentKeepsIntegratingDuringRefractory) {
  CompartmentProfile prof = ClearingProfile();
  prof.decay_u = 2047;  // halves u
  prof.refract_delay = 3;
  const StepParams p = Params(prof);
  CompartmentState s;
  // t1: u = 1000, v = 1000 > 64 spike, hold 2.
  EXPECT_TRUE(StepCompartment(s, 1000, p));
  EXPECT_EQ(s.refractory, 2);
  // t2: u = 500, v held 0. t3: u = 250, v held 0.
  EXPECT_FALSE(StepCompartment(s, 0, p));
  EXPECT_EQ(s.u, 500);
  EXPECT_EQ(s.v, 0);
  EXPECT_EQ(s.refractory, 1);
  EXPECT_FALSE(StepCompartment(s, 0, p));
  EXPECT_EQ(s.u, 250);
  EXPECT_EQ(s.refractory, 0);
  // t4: u = 125, v = 0 + 125 > 64: spikes again.
  EXPECT_TRUE(StepCompartment(s, 0, p));
  EXPECT_EQ(s.u, 125);
}

TEST(StepTest, BiasEntersVoltageNotCurrent) {
  CompartmentProfile prof = ClearingProfile();
  prof.bias_mant = 25;
  prof.bias_exp = 2;  // bias = 100
  const StepParams p = Params(prof);
  EXPECT_EQ(p.bias, 100);
  CompartmentState s;
  EXPECT_TRUE(StepCompartment(s, 0, p));  // v = 0 + (0 + 100) > 64
  EXPECT_EQ(s.u, 0);
  prof.bias_mant = -3;  // bias = -12
  const StepParams neg = Params(prof);
  CompartmentState n;
  EXPECT_FALSE(StepCompartment(n, 50, neg));  // v = 50 - 12 = 38
  EXPECT_EQ(n.u, 50);
  EXPECT_EQ(n.v, 38);
}

TEST(StepTest, SddpgLikeWorkedExample) {
  // A hidden neuron of the reference deployment: dU = 2048 (retains 2047),
  // dV = 1024 (retains 3072), vth_mant = 64 (vth = 4096), one input of
  // weight 100 (q = 6400) spiking at steps 1 and 2, then silent.
  //  t  u                                         v (before reset)            spike
  //  1  0 + 6400 = 6400                           0 + 6400 = 6400             yes
  //  2  floor(6400*2047/4096)=3198 + 6400 = 9598  0 + 9598                    yes
  //  3  floor(9598*2047/4096) = 4796              0 + 4796                    yes
  //  4  floor(4796*2047/4096) = 2396              0 + 2396                    no
  //  5  floor(2396*2047/4096) = 1197              1797 + 1197 = 2994          no
  //  6  floor(1197*2047/4096) = 598               floor(2994*0.75)=2245 + 598 = 2843  no
  CompartmentProfile prof;
  prof.decay_u = 2048;
  prof.decay_v = 1024;
  prof.vth_mant = 64;
  prof.neg_vm_limit = 23;
  const StepParams p = Params(prof);
  const std::int32_t q = SynapticInput(100, 0);
  const std::int64_t inputs[] = {q, q, 0, 0, 0, 0};
  const std::int32_t want_u[] = {6400, 9598, 4796, 2396, 1197, 598};
  const std::int32_t want_v[] = {0, 0, 0, 2396, 2994, 2843};
  const bool want_spike[] = {true, true, true, false, false, false};
  std::int32_t u = 0;
  std::int32_t v = 0;
  std::uint8_t ref = 0;
  for (int t = 0; t < 6; ++t) {
    EXPECT_EQ(StepCompartment(inputs[t], p, u, v, ref), want_spike[t]) << "t=" << t + 1;
    EXPECT_EQ(u, want_u[t]) << "t=" << t + 1;
    EXPECT_EQ(v, want_v[t]) << "t=" << t + 1;
  }
}

TEST(StepTest, NegativeStatesDecayTowardZero) {
  // Inhibitory weight -50 at step 1 only, same decays as the SDDPG example:
  //  t  u                                  v
  //  1  -3200                              -3200
  //  2  -(3200*2047 >> 12 = 1599) = -1599  -(3200*3072 >> 12 = 2400) - 1599 = -3999
  //  3  -(1599*2047 >> 12 = 799) = -799    -(3999*3072 >> 12 = 2999) - 799 = -3798
  CompartmentProfile prof;
  prof.decay_u = 2048;
  prof.decay_v = 1024;
  prof.vth_mant = 64;
  prof.neg_vm_limit = 23;
  const StepParams p = Params(prof);
  CompartmentState s;
  EXPECT_FALSE(StepCompartment(s, SynapticInput(-50, 0), p));
  EXPECT_EQ(s, (CompartmentState{-3200, -3200, 0}));
  EXPECT_FALSE(StepCompartment(s, 0, p));
  EXPECT_EQ(s, (CompartmentState{-1599, -3999, 0}));
  EXPECT_FALSE(StepCompartment(s, 0, p));
  EXPECT_EQ(s, (CompartmentState{-799, -3798, 0}));
}

TEST(MakeStepParamsTest, DerivesFields) {
  CompartmentProfile prof;
  prof.decay_u = 2048;
  prof.decay_v = 1024;
  prof.vth_mant = 64;
  prof.bias_mant = -7;
  prof.bias_exp = 3;
  prof.refract_delay = 5;
  prof.neg_vm_limit = 10;
  prof.pos_vm_limit = 3;
  const StepParams p = Params(prof);
  EXPECT_EQ(p.u_retained, 2047);
  EXPECT_EQ(p.v_retained, 3072);
  EXPECT_EQ(p.vth, 4096);
  EXPECT_EQ(p.bias, -56);
  EXPECT_EQ(p.refract_hold, 4);
  EXPECT_EQ(p.vmin, -1023);
  EXPECT_EQ(p.vmax, 32767);
}

TEST(MakeStepParamsTest, RejectsOutOfRangeFields) {
  struct Case {
    const char* field;
    CompartmentProfile profile;
  };
  CompartmentProfile base;
  const auto with = [&](auto set) {
    CompartmentProfile p = base;
    set(p);
    return p;
  };
  const Case cases[] = {
      {"decay_u = 4096", with([](CompartmentProfile& p) { p.decay_u = 4096; })},
      {"decay_v = -1", with([](CompartmentProfile& p) { p.decay_v = -1; })},
      {"vth_mant = 131072", with([](CompartmentProfile& p) { p.vth_mant = 131072; })},
      {"bias_mant = -4097", with([](CompartmentProfile& p) { p.bias_mant = -4097; })},
      {"bias_exp = 8", with([](CompartmentProfile& p) { p.bias_exp = 8; })},
      {"refract_delay = 0", with([](CompartmentProfile& p) { p.refract_delay = 0; })},
      {"refract_delay = 64", with([](CompartmentProfile& p) { p.refract_delay = 64; })},
      {"neg_vm_limit = 32", with([](CompartmentProfile& p) { p.neg_vm_limit = 32; })},
      {"pos_vm_limit = 8", with([](CompartmentProfile& p) { p.pos_vm_limit = 8; })},
  };
  for (const Case& c : cases) {
    const StatusOr<StepParams> r = MakeStepParams(c.profile);
    ASSERT_FALSE(r.ok()) << c.field;
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument) << c.field;
    EXPECT_NE(r.status().message().find(c.field), std::string::npos) << r.status().message();
  }
}

TEST(MakeStepParamsTest, AcceptsEveryNegVmLimitTheRegisterHolds) {
  // The 5-bit field holds 0..31, which nengo-loihi accepts; vmin reaches
  // -(2^31) + 1, still an int32.
  CompartmentProfile p;
  p.neg_vm_limit = 31;
  const StatusOr<StepParams> r = MakeStepParams(p);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->vmin, -2147483647);
  p.neg_vm_limit = 24;
  EXPECT_EQ(MakeStepParams(p)->vmin, -16777215);
}

TEST(MakeStepParamsTest, LavaModeHasNoRefractoryPeriod) {
  CompartmentProfile p;
  p.refract_delay = 2;
  const StatusOr<StepParams> r = MakeStepParams(p, ArithmeticMode::kLava);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("refract_delay = 2"), std::string::npos);
  EXPECT_TRUE(MakeStepParams(p, ArithmeticMode::kNengoLoihi).ok());
}

// Lava's arithmetic on hand-worked values (dU = 4095 clears u, dV = 0 keeps v).
TEST(StepTest, LavaWrapsUOnceAndNeitherQNorU2) {
  CompartmentProfile prof;
  prof.decay_u = 4095;
  prof.decay_v = 4095;  // keeps 1/4096 of v: 0 for these magnitudes
  prof.vth_mant = kVthMantMax;
  const StepParams lava = MakeStepParams(prof, ArithmeticMode::kLava).value();
  const StepParams nengo = MakeStepParams(prof, ArithmeticMode::kNengoLoihi).value();
  // q = 2^21: nengo wraps it to -2^21; Lava keeps it.
  CompartmentState a, b;
  StepCompartment(a, std::int64_t{1} << 21, lava);
  StepCompartment(b, std::int64_t{1} << 21, nengo);
  EXPECT_EQ(a.u, 1 << 21);
  EXPECT_EQ(b.u, -(1 << 21));
  // u = +2^23 exactly: Lava keeps it (its range is (-2^23, 2^23]); nengo
  // wraps it to -2^23. -2^23 becomes +2^23 in Lava.
  CompartmentState c{}, d{};
  c.u = 0;
  StepCompartment(c, std::int64_t{1} << 23, lava);
  EXPECT_EQ(c.u, 1 << 23);
  StepCompartment(d, -(std::int64_t{1} << 23), lava);
  EXPECT_EQ(d.u, 1 << 23);
  // 2^23 + 1 wraps to -2^23 + 1 in both.
  CompartmentState e{};
  StepCompartment(e, (std::int64_t{1} << 23) + 1, lava);
  EXPECT_EQ(e.u, -(1 << 23) + 1);
  // u + bias past 2^23: Lava does not wrap it (v clips at 2^23 - 1).
  // bias = 4095 * 2^7 = 524160, u = 2^23 - 100. (The golden vectors cover
  // nengo-loihi's u2 wrap: u2_wrap_pos, u2_wrap_neg.)
  prof.bias_mant = 4095;
  prof.bias_exp = 7;
  const StepParams lava_b = MakeStepParams(prof, ArithmeticMode::kLava).value();
  const StepParams nengo_b = MakeStepParams(prof, ArithmeticMode::kNengoLoihi).value();
  CompartmentState f{}, g{};
  const StepOutcome lava_step =
      StepCompartmentWithVoltage((std::int64_t{1} << 23) - 100, lava_b, f.u, f.v, f.refractory);
  StepCompartment(g, (std::int64_t{1} << 23) - 100, nengo_b);
  EXPECT_EQ(lava_step.v_decided, (1 << 23) - 1);
  EXPECT_TRUE(lava_step.spiked);  // 2^23 - 1 > vth = 131071 * 64
  // nengo-loihi wraps that q to 21 bits first: 2^23 - 100 -> -100.
  EXPECT_EQ(g.u, -100);
  EXPECT_EQ(g.v, -100 + 524160);
}

TEST(StepTest, WithVoltageReportsTheValueTheThresholdSaw) {
  CompartmentProfile prof;
  prof.decay_u = 4095;
  prof.decay_v = 4095;
  prof.vth_mant = 1;  // vth = 64
  const StepParams p = MakeStepParams(prof).value();
  std::int32_t u = 0, v = 0;
  std::uint8_t r = 0;
  const StepOutcome below = StepCompartmentWithVoltage(50, p, u, v, r);
  EXPECT_FALSE(below.spiked);
  EXPECT_EQ(below.v_decided, 50);
  const StepOutcome above = StepCompartmentWithVoltage(100, p, u, v, r);
  EXPECT_TRUE(above.spiked);
  EXPECT_EQ(above.v_decided, 100);  // v itself is reset to 0
  EXPECT_EQ(v, 0);
}

}  // namespace
}  // namespace sddpg::loihi
