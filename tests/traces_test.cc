#include "sddpg/formats/traces.h"

#include <bit>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "sddpg/base/file_util.h"
#include "status_matchers.h"
#include "test_util.h"

namespace sddpg::formats {
namespace {

using ::sddpg::testing::HasSubstr;

// Asserts that a StatusOr failed with `want_code` and a message containing
// `want_substr`.
#define EXPECT_ERROR(expr, want_code, want_substr)                                \
  do {                                                                            \
    const auto& result_ = (expr);                                                 \
    ASSERT_FALSE(result_.ok()) << "expected an error";                            \
    EXPECT_EQ(result_.status().code(), want_code) << result_.status().ToString(); \
    EXPECT_TRUE(HasSubstr(result_.status().message(), want_substr));              \
  } while (false)

constexpr auto kInvalid = StatusCode::kInvalidArgument;

std::uint32_t Bits(float f) { return std::bit_cast<std::uint32_t>(f); }
std::uint64_t Bits(double d) { return std::bit_cast<std::uint64_t>(d); }

// ---------------------------------------------------------------------------
// STATES.csv

TEST(StatesCsvTest, ParsesRowsInOrder) {
  auto trace = ParseStatesCsv("p0,p1,p2\n0,0.5,1\n0.25,0.125,0.75\n", "states.csv");
  ASSERT_TRUE(trace.ok()) << trace.status().ToString();
  EXPECT_EQ(trace->num_inputs, 3);
  ASSERT_EQ(trace->num_rows(), 2);
  EXPECT_EQ(trace->At(0, 0), 0.0f);
  EXPECT_EQ(trace->At(0, 1), 0.5f);
  EXPECT_EQ(trace->At(0, 2), 1.0f);
  EXPECT_EQ(trace->At(1, 0), 0.25f);
  EXPECT_EQ(trace->At(1, 1), 0.125f);
  EXPECT_EQ(trace->At(1, 2), 0.75f);
  EXPECT_EQ(trace->Row(1)[2], 0.75f);
}

TEST(StatesCsvTest, DecimalValuesRoundToNearestFloat) {
  auto trace = ParseStatesCsv("p0,p1,p2\n0.1,1e-1,0.3333333333333333\n", "s");
  ASSERT_TRUE(trace.ok()) << trace.status().ToString();
  EXPECT_EQ(Bits(trace->At(0, 0)), 0x3dcccccdu);  // 0.1f
  EXPECT_EQ(Bits(trace->At(0, 1)), 0x3dcccccdu);
  EXPECT_EQ(Bits(trace->At(0, 2)), 0x3eaaaaabu);  // 1/3 rounded to float
}

TEST(StatesCsvTest, AcceptsBomCrlfBlankTrailingLinesAndNoFinalNewline) {
  auto a = ParseStatesCsv("\xEF\xBB\xBFp0,p1\r\n0.5,1\r\n\r\n\n", "s");
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  EXPECT_EQ(a->num_rows(), 1);
  EXPECT_EQ(a->At(0, 1), 1.0f);

  auto b = ParseStatesCsv("p0\n0.5\n0.25", "s");
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  ASSERT_EQ(b->num_rows(), 2);
  EXPECT_EQ(b->At(1, 0), 0.25f);
}

TEST(StatesCsvTest, HeaderOnlyIsZeroRows) {
  for (const char* text : {"p0,p1\n", "p0,p1", "p0,p1\r\n\r\n"}) {
    auto trace = ParseStatesCsv(text, "s");
    ASSERT_TRUE(trace.ok()) << trace.status().ToString();
    EXPECT_EQ(trace->num_inputs, 2);
    EXPECT_EQ(trace->num_rows(), 0);
  }
}

TEST(StatesCsvTest, EmptyFileIsOutOfRange) {
  for (const char* text : {"", "\xEF\xBB\xBF", "\n\n", "\r\n"}) {
    EXPECT_ERROR(ParseStatesCsv(text, "states.csv"), StatusCode::kOutOfRange,
                 "states.csv:1:1: the file is empty, expected the header 'p0,p1,...'");
  }
  EXPECT_ERROR(ParseStatesCsv("", "states.csv", 24), StatusCode::kOutOfRange,
               "expected the header 'p0..p23'");
}

TEST(StatesCsvTest, WrongHeaderNamesExpectedAndFoundColumn) {
  EXPECT_ERROR(ParseStatesCsv("p0,p2\n", "states.csv"), kInvalid,
               "states.csv:1:2: expected column 'p1' in the header, found 'p2'");
  EXPECT_ERROR(ParseStatesCsv("0.5,0.5\n", "states.csv"), kInvalid,
               "states.csv:1:1: expected column 'p0' in the header, found '0.5' (is the header "
               "line missing?)");
  EXPECT_ERROR(ParseStatesCsv("p0, p1\n", "states.csv"), kInvalid,
               "states.csv:1:2: expected column 'p1' in the header, found ' p1'");
  EXPECT_ERROR(ParseStatesCsv("p0,,p2\n", "states.csv"), kInvalid,
               "states.csv:1:2: expected column 'p1' in the header, found an empty field");
  EXPECT_ERROR(ParseStatesCsv("p00\n", "states.csv"), kInvalid, "found 'p00'");
}

TEST(StatesCsvTest, ExpectedInputsMismatchNamesBoth) {
  std::string header = "p0";
  for (int i = 1; i < 23; ++i) header += ",p" + std::to_string(i);
  EXPECT_ERROR(ParseStatesCsv(header + "\n", "states.csv", 24), kInvalid,
               "states.csv:1:24: expected 24 input columns (p0..p23), found 23 (p0..p22)");
  EXPECT_ERROR(ParseStatesCsv("p0,p1,p2\n", "states.csv", 2), kInvalid,
               "states.csv:1:3: expected 2 input columns (p0..p1), found 3 (p0..p2)");
  EXPECT_TRUE(ParseStatesCsv("p0,p1\n", "states.csv", 2).ok());
  EXPECT_ERROR(ParseStatesCsv("p0\n", "s", 0), kInvalid, "expected_inputs must be at least 1");
}

TEST(StatesCsvTest, OutOfRangeProbabilityNamesLineAndColumn) {
  const std::string text =
      "p0,p1,p2,p3,p4,p5,p6\n"
      "0,0,0,0,0,0,0\n"
      "0,0,0,0,0,0,0\n"
      "0,0,0,0,0,0,1.2\n";
  EXPECT_ERROR(ParseStatesCsv(text, "states.csv"), kInvalid,
               "states.csv:4:7: expected a probability in [0,1], got '1.2' (column p6)");
}

TEST(StatesCsvTest, RangeEdges) {
  auto zero = ParseStatesCsv("p0,p1,p2,p3\n-0.0,-0,1.0,1e-50\n", "s");
  ASSERT_TRUE(zero.ok()) << zero.status().ToString();
  EXPECT_TRUE(std::signbit(zero->At(0, 0)));
  EXPECT_EQ(zero->At(0, 0), 0.0f);
  EXPECT_TRUE(std::signbit(zero->At(0, 1)));
  EXPECT_EQ(zero->At(0, 2), 1.0f);
  EXPECT_EQ(zero->At(0, 3), 0.0f);  // below the smallest float denormal

  // 1.0000001 is the float just above 1; 1.00000001 rounds to 1.0f but is
  // itself above 1, and the range is a property of the written value.
  EXPECT_ERROR(ParseStatesCsv("p0\n1.0000001\n", "s"), kInvalid, "s:2:1: expected a probability");
  EXPECT_ERROR(ParseStatesCsv("p0\n1.00000001\n", "s"), kInvalid, "got '1.00000001'");
  EXPECT_ERROR(ParseStatesCsv("p0\n-0.001\n", "s"), kInvalid, "got '-0.001'");
  EXPECT_ERROR(ParseStatesCsv("p0\n-1e-300\n", "s"), kInvalid, "got '-1e-300'");
}

TEST(StatesCsvTest, RefusesNanAndInfinity) {
  for (const char* v : {"nan", "NaN", "-nan", "inf", "-inf", "infinity"}) {
    EXPECT_ERROR(ParseStatesCsv(std::string("p0,p1\n0,") + v + "\n", "s"), kInvalid,
                 std::string("s:2:2: expected a probability in [0,1], got '") + v + "'");
  }
}

TEST(StatesCsvTest, RefusesMalformedNumbers) {
  EXPECT_ERROR(ParseStatesCsv("p0,p1\n0.5x,0\n", "s"), kInvalid,
               "s:2:1: expected a probability in [0,1], got '0.5x'");
  EXPECT_ERROR(ParseStatesCsv("p0,p1\n+0.5,0\n", "s"), kInvalid, "s:2:1:");
  EXPECT_ERROR(ParseStatesCsv("p0,p1\n0x1p-1,0\n", "s"), kInvalid, "got '0x1p-1'");
  EXPECT_ERROR(ParseStatesCsv("p0,p1\n0,\"0.5\"\n", "s"), kInvalid, "s:2:2:");
  EXPECT_ERROR(ParseStatesCsv("p0,p1\n0,0,5\n", "s"), kInvalid,
               "s:2:3: expected 2 fields (p0..p1), found 3");
  EXPECT_ERROR(ParseStatesCsv("p0,p1\n0.5\n", "s"), kInvalid,
               "s:2:2: expected 2 fields (p0..p1), found 1");
  EXPECT_ERROR(ParseStatesCsv("p0,p1,p2\n0.5,,0.5\n", "s"), kInvalid,
               "s:2:2: expected a probability in [0,1], got an empty field");
  // A carriage return that does not end the line is part of the field.
  EXPECT_ERROR(ParseStatesCsv("p0,p1\n0.5\r,0\n", "s"), kInvalid, "got '0.5\\x0d'");
  EXPECT_ERROR(ParseStatesCsv(std::string("p0\n0\0", 5), "s"), kInvalid, "got '0\\x00'");
}

TEST(StatesCsvTest, RefusesSpacesAroundValues) {
  EXPECT_ERROR(ParseStatesCsv("p0,p1\n 0.5,0\n", "s"), kInvalid,
               "s:2:1: expected a probability in [0,1], got ' 0.5' (spaces around values are "
               "not allowed)");
  EXPECT_ERROR(ParseStatesCsv("p0,p1\n0,0.5\t\n", "s"), kInvalid,
               "s:2:2: expected a probability in [0,1], got '0.5\\x09' (spaces");
}

TEST(StatesCsvTest, RefusesOverlongField) {
  const std::string digits = "0." + std::string(200, '0') + "1";
  // The message shows the first 40 characters.
  EXPECT_ERROR(ParseStatesCsv("p0\n" + digits + "\n", "s"), kInvalid,
               "s:2:1: expected a probability in [0,1], got '0." + std::string(38, '0') +
                   "...' (longer than 128 characters)");
}

TEST(StatesCsvTest, BlankLineInTheMiddleIsAnError) {
  EXPECT_ERROR(ParseStatesCsv("p0\n0\n\n1\n", "s"), kInvalid,
               "s:3:1: expected a row of 1 fields, got a blank line");
  EXPECT_ERROR(ParseStatesCsv("p0\r\n0\r\n\r\n1\r\n", "s"), kInvalid, "s:3:1:");
  EXPECT_ERROR(ParseStatesCsv("\np0\n0\n", "s"), kInvalid, "s:1:1: expected the header");
  // A line holding only spaces is not blank: it is a malformed row.
  EXPECT_ERROR(ParseStatesCsv("p0\n0\n \n", "s"), kInvalid, "s:3:1: expected a probability");
}

TEST(StatesCsvTest, LineNumbersCountEveryLineAfterBomAndCrlf) {
  EXPECT_ERROR(ParseStatesCsv("\xEF\xBB\xBFp0,p1\r\n0,0\r\n1,0\r\n0,2\r\n", "s"), kInvalid,
               "s:4:2: expected a probability in [0,1], got '2'");
}

TEST(StatesCsvTest, FormatsShortestRoundTripText) {
  ir::StatesTrace trace{3, {0.1f, 0.5f, 1.0f, 0.0f, 0.25f, 1e-45f}};
  auto text = FormatStatesCsv(trace);
  ASSERT_TRUE(text.ok()) << text.status().ToString();
  EXPECT_EQ(*text, "p0,p1,p2\n0.1,0.5,1\n0,0.25,1e-45\n");
}

TEST(StatesCsvTest, WriteThenReadIsBitIdentical) {
  const std::vector<float> values = {0.1f,
                                     1.0f / 3.0f,
                                     std::nextafter(1.0f, 0.0f),
                                     std::numeric_limits<float>::denorm_min(),
                                     std::numeric_limits<float>::min(),
                                     0.0f,
                                     -0.0f,
                                     1.0f,
                                     0.7312f,
                                     2.0f / 7.0f,
                                     0.999f,
                                     1e-7f};
  ir::StatesTrace trace{4, values};
  const std::string path = sddpg::testing::TestTempDir() + "/states.csv";
  ASSERT_TRUE(WriteStatesCsv(path, trace).ok());
  auto back = ReadStatesCsv(path, 4);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->num_inputs, 4);
  ASSERT_EQ(back->probabilities.size(), values.size());
  for (std::size_t k = 0; k < values.size(); ++k) {
    EXPECT_EQ(Bits(back->probabilities[k]), Bits(values[k])) << "value " << k;
  }
}

TEST(StatesCsvTest, WriterRefusesWhatTheReaderRefusesAndLeavesNoFile) {
  const std::string path = sddpg::testing::TestTempDir() + "/states.csv";
  Status bad_value = WriteStatesCsv(path, ir::StatesTrace{2, {0.5f, 1.5f}});
  EXPECT_EQ(bad_value.code(), kInvalid);
  EXPECT_TRUE(HasSubstr(bad_value.message(),
                        "not written: StatesTrace: row 0, column p1: expected a probability in "
                        "[0,1], got 1.5"));
  EXPECT_FALSE(std::filesystem::exists(path));

  EXPECT_ERROR(FormatStatesCsv(ir::StatesTrace{2, {0.5f, std::nanf("")}}), kInvalid, "column p1");
  EXPECT_ERROR(FormatStatesCsv(ir::StatesTrace{2, {0.5f, 0.5f, 0.5f}}), kInvalid,
               "3 probabilities is not a whole number of rows of 2");
  EXPECT_ERROR(FormatStatesCsv(ir::StatesTrace{0, {}}), kInvalid, "num_inputs is 0");
}

TEST(StatesCsvTest, ReadReportsMissingFile) {
  const std::string path = sddpg::testing::TestTempDir() + "/absent.csv";
  auto trace = ReadStatesCsv(path);
  ASSERT_FALSE(trace.ok());
  EXPECT_EQ(trace.status().code(), StatusCode::kNotFound);
  EXPECT_TRUE(HasSubstr(trace.status().message(), "absent.csv"));
}

TEST(StatesCsvTest, ReadErrorsNameThePath) {
  const std::string path = sddpg::testing::TestTempDir() + "/bad.csv";
  ASSERT_TRUE(WriteFileAtomically(path, std::string("p0\n0.5x\n")).ok());
  EXPECT_ERROR(ReadStatesCsv(path), kInvalid, path + ":2:1: expected a probability");
}

// ---------------------------------------------------------------------------
// SPIKES.csv

TEST(SpikesCsvTest, ParsesInferencesAndTimesteps) {
  auto trace = ParseSpikesCsv(
      "inference,t,i0,i1,i2\n"
      "0,1,1,0,0\n"
      "0,2,0,1,0\n"
      "1,1,0,0,1\n"
      "1,2,1,1,1\n",
      "spikes.csv");
  ASSERT_TRUE(trace.ok()) << trace.status().ToString();
  EXPECT_EQ(trace->num_inputs, 3);
  EXPECT_EQ(trace->timesteps, 2);
  EXPECT_EQ(trace->num_inferences, 2);
  EXPECT_EQ(trace->spikes, (std::vector<std::uint8_t>{1, 0, 0, 0, 1, 0, 0, 0, 1, 1, 1, 1}));
  EXPECT_TRUE(trace->Spike(0, 1, 0));
  EXPECT_FALSE(trace->Spike(0, 1, 1));
  EXPECT_TRUE(trace->Spike(0, 2, 1));
  EXPECT_TRUE(trace->Spike(1, 1, 2));
  EXPECT_FALSE(trace->Spike(1, 1, 0));
  EXPECT_EQ(trace->Timestep(1, 2).size(), 3u);
  EXPECT_EQ(trace->Timestep(1, 2)[0], 1);
}

TEST(SpikesCsvTest, SingleInferenceDefinesT) {
  auto trace = ParseSpikesCsv("inference,t,i0\r\n0,1,1\r\n0,2,0\r\n0,3,1", "s");
  ASSERT_TRUE(trace.ok()) << trace.status().ToString();
  EXPECT_EQ(trace->timesteps, 3);
  EXPECT_EQ(trace->num_inferences, 1);
  EXPECT_EQ(trace->spikes, (std::vector<std::uint8_t>{1, 0, 1}));
}

TEST(SpikesCsvTest, HeaderOnlyIsZeroInferences) {
  auto trace = ParseSpikesCsv("inference,t,i0,i1\n", "s");
  ASSERT_TRUE(trace.ok()) << trace.status().ToString();
  EXPECT_EQ(trace->num_inputs, 2);
  EXPECT_EQ(trace->num_inferences, 0);
  EXPECT_EQ(trace->timesteps, 0);
  auto with_t = ParseSpikesCsv("inference,t,i0,i1\n", "s", 2, 5);
  ASSERT_TRUE(with_t.ok()) << with_t.status().ToString();
  EXPECT_EQ(with_t->timesteps, 5);
  EXPECT_ERROR(ParseSpikesCsv("", "spikes.csv"), StatusCode::kOutOfRange,
               "spikes.csv:1:1: the file is empty, expected the header 'inference,t,i0,i1,...'");
}

TEST(SpikesCsvTest, WrongHeader) {
  EXPECT_ERROR(ParseSpikesCsv("inf,t,i0\n", "s"), kInvalid,
               "s:1:1: expected column 'inference' in the header, found 'inf'");
  EXPECT_ERROR(ParseSpikesCsv("inference\n", "s"), kInvalid,
               "s:1:2: expected column 't' in the header, found the end of the header");
  EXPECT_ERROR(ParseSpikesCsv("inference,t\n", "s"), kInvalid, "s:1:3: expected column 'i0'");
  EXPECT_ERROR(ParseSpikesCsv("inference,t,i0,i2\n", "s"), kInvalid,
               "s:1:4: expected column 'i1' in the header, found 'i2'");
  EXPECT_ERROR(ParseSpikesCsv("inference,t,i0\n", "s", 24), kInvalid,
               "s:1:4: expected 24 input columns (i0..i23), found 1 (i0)");
}

TEST(SpikesCsvTest, RefusesSpikeValuesOtherThanZeroOrOne) {
  for (const char* v : {"2", "00", "01", "1.0", "-0", "-1", " 1", "1 ", "true", "x"}) {
    EXPECT_ERROR(ParseSpikesCsv(std::string("inference,t,i0,i1\n0,1,0,") + v + "\n", "s"), kInvalid,
                 std::string("s:2:4: expected a spike value 0 or 1, got '") + v);
  }
  EXPECT_ERROR(ParseSpikesCsv("inference,t,i0,i1\n0,1,,0\n", "s"), kInvalid,
               "s:2:3: expected a spike value 0 or 1, got an empty field (column i0)");
}

TEST(SpikesCsvTest, TimestepGapsAndOrder) {
  EXPECT_ERROR(ParseSpikesCsv("inference,t,i0\n0,1,0\n0,3,0\n", "s"), kInvalid,
               "s:3:2: expected t=2 (inference 0, t runs 1..T in order), got t=3");
  EXPECT_ERROR(ParseSpikesCsv("inference,t,i0\n0,2,0\n", "s"), kInvalid,
               "s:2:2: expected t=1 on the first row (t runs 1..T), got t=2");
  EXPECT_ERROR(ParseSpikesCsv("inference,t,i0\n0,0,0\n", "s"), kInvalid, "got t=0");
  EXPECT_ERROR(ParseSpikesCsv("inference,t,i0\n0,1,0\n0,1,0\n", "s"), kInvalid,
               "s:3:2: expected t=2");
  EXPECT_ERROR(ParseSpikesCsv("inference,t,i0\n0,1,0\n0,2,0\n1,2,0\n", "s"), kInvalid,
               "s:4:2: expected t=1 at the start of inference 1, got t=2");
  EXPECT_ERROR(ParseSpikesCsv("inference,t,i0\n0,1,0\n0,-1,0\n", "s"), kInvalid,
               "s:3:2: expected a timestep t (integer >= 1), got '-1'");
}

TEST(SpikesCsvTest, InferenceGapsAndOrder) {
  EXPECT_ERROR(ParseSpikesCsv("inference,t,i0\n0,1,0\n2,1,0\n", "s"), kInvalid,
               "s:3:1: expected inference 0 or 1 (ids are 0-based and consecutive), got 2");
  EXPECT_ERROR(ParseSpikesCsv("inference,t,i0\n1,1,0\n", "s"), kInvalid,
               "s:2:1: expected inference 0 on the first row (ids are 0-based and consecutive), "
               "got 1");
  EXPECT_ERROR(ParseSpikesCsv("inference,t,i0\n0,1,0\n1,1,0\n0,1,0\n", "s"), kInvalid,
               "s:4:1: expected inference 1 or 2");
  EXPECT_ERROR(ParseSpikesCsv("inference,t,i0\n99999999999999999999,1,0\n", "s"), kInvalid,
               "s:2:1: expected an inference id (integer >= 0), got '99999999999999999999' (out "
               "of range)");
  EXPECT_ERROR(ParseSpikesCsv("inference,t,i0\n3000000000,1,0\n", "s"), kInvalid,
               "(out of range, at most 2147483646)");
  EXPECT_ERROR(ParseSpikesCsv("inference,t,i0\n0x,1,0\n", "s"), kInvalid,
               "s:2:1: expected an inference id (integer >= 0), got '0x'");
}

TEST(SpikesCsvTest, EveryInferenceHasTheSameT) {
  // Inference 0 sets T=2; inference 1 stops after t=1.
  EXPECT_ERROR(ParseSpikesCsv("inference,t,i0\n0,1,0\n0,2,0\n1,1,0\n2,1,0\n", "s"), kInvalid,
               "s:5:1: inference 1 ended after t=1, expected T=2 timesteps (taken from "
               "inference 0)");
  // Inference 1 runs past T.
  EXPECT_ERROR(ParseSpikesCsv("inference,t,i0\n0,1,0\n0,2,0\n1,1,0\n1,2,0\n1,3,0\n", "s"), kInvalid,
               "s:6:1: expected inference 2 (inference 1 already has its T=2 timesteps, taken "
               "from inference 0), got inference 1 t=3");
  // The file ends inside the last inference.
  EXPECT_ERROR(ParseSpikesCsv("inference,t,i0\n0,1,0\n0,2,0\n1,1,0\n", "s"),
               StatusCode::kOutOfRange,
               "s:4:2: the file ended after t=1 of inference 1, expected T=2 timesteps (taken "
               "from inference 0)");
}

TEST(SpikesCsvTest, ExpectedTimestepsMismatchNamesBoth) {
  EXPECT_ERROR(ParseSpikesCsv("inference,t,i0\n0,1,0\n0,2,0\n1,1,0\n1,2,0\n", "s", -1, 3), kInvalid,
               "s:4:1: inference 0 ended after t=2, expected T=3 timesteps (expected by the "
               "caller)");
  EXPECT_ERROR(ParseSpikesCsv("inference,t,i0\n0,1,0\n0,2,0\n0,3,0\n", "s", -1, 2), kInvalid,
               "s:4:1: expected inference 1 (inference 0 already has its T=2 timesteps, expected "
               "by the caller), got inference 0 t=3");
  EXPECT_ERROR(ParseSpikesCsv("inference,t,i0\n0,1,0\n0,2,0\n", "s", -1, 5),
               StatusCode::kOutOfRange,
               "s:3:2: the file ended after t=2 of inference 0, expected T=5 timesteps (expected "
               "by the caller)");
  auto ok = ParseSpikesCsv("inference,t,i0\n0,1,0\n0,2,1\n", "s", 1, 2);
  ASSERT_TRUE(ok.ok()) << ok.status().ToString();
  EXPECT_EQ(ok->timesteps, 2);
  EXPECT_ERROR(ParseSpikesCsv("inference,t,i0\n", "s", -1, 0), kInvalid,
               "expected_timesteps must be at least 1");
}

TEST(SpikesCsvTest, FormatsExactText) {
  ir::SpikesTrace trace{2, 2, 1, {1, 0, 0, 1}};
  auto text = FormatSpikesCsv(trace);
  ASSERT_TRUE(text.ok()) << text.status().ToString();
  EXPECT_EQ(*text, "inference,t,i0,i1\n0,1,1,0\n0,2,0,1\n");
  auto empty = FormatSpikesCsv(ir::SpikesTrace{1, 0, 0, {}});
  ASSERT_TRUE(empty.ok()) << empty.status().ToString();
  EXPECT_EQ(*empty, "inference,t,i0\n");
}

TEST(SpikesCsvTest, WriteThenReadIsIdentical) {
  ir::SpikesTrace trace;
  trace.num_inputs = 24;
  trace.timesteps = 5;
  trace.num_inferences = 3;
  for (int k = 0; k < 3 * 5 * 24; ++k) trace.spikes.push_back((k * 7 + k / 13) % 3 == 0 ? 1 : 0);
  const std::string path = sddpg::testing::TestTempDir() + "/spikes.csv";
  ASSERT_TRUE(WriteSpikesCsv(path, trace).ok());
  auto back = ReadSpikesCsv(path, 24, 5);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->num_inputs, 24);
  EXPECT_EQ(back->timesteps, 5);
  EXPECT_EQ(back->num_inferences, 3);
  EXPECT_EQ(back->spikes, trace.spikes);
}

TEST(SpikesCsvTest, WriterValidates) {
  EXPECT_ERROR(FormatSpikesCsv(ir::SpikesTrace{2, 1, 1, {0, 2}}), kInvalid,
               "SpikesTrace: inference 0, t=1, column i1: expected a spike value 0 or 1, got 2");
  EXPECT_ERROR(FormatSpikesCsv(ir::SpikesTrace{2, 2, 1, {0, 1}}), kInvalid,
               "2 spike values, expected num_inferences x timesteps x num_inputs = 1 x 2 x 2");
  EXPECT_ERROR(FormatSpikesCsv(ir::SpikesTrace{2, 0, 1, {}}), kInvalid, "expected timesteps >= 1");
  const std::string path = sddpg::testing::TestTempDir() + "/spikes.csv";
  EXPECT_FALSE(WriteSpikesCsv(path, ir::SpikesTrace{2, 1, 1, {0, 2}}).ok());
  EXPECT_FALSE(std::filesystem::exists(path));
}

// ---------------------------------------------------------------------------
// ACTIONS.csv

TEST(ActionsCsvTest, ParsesTwoOutputs) {
  auto trace = ParseActionsCsv(
      "inference,count0,count1,left_mps,right_mps\n"
      "0,3,1,0.25,-0.5\n"
      "1,0,5,0.1,0\n",
      "actions.csv", 2, 0);
  ASSERT_TRUE(trace.ok()) << trace.status().ToString();
  EXPECT_EQ(trace->num_outputs, 2);
  EXPECT_EQ(trace->num_layers, 0);
  ASSERT_EQ(trace->rows.size(), 2u);
  EXPECT_EQ(trace->rows[0].inference, 0);
  EXPECT_EQ(trace->rows[0].counts, (std::vector<int>{3, 1}));
  EXPECT_EQ(trace->rows[0].left_mps, 0.25);
  EXPECT_EQ(trace->rows[0].right_mps, -0.5);
  EXPECT_TRUE(trace->rows[0].layer_spikes.empty());
  EXPECT_EQ(trace->rows[1].inference, 1);
  EXPECT_EQ(trace->rows[1].counts, (std::vector<int>{0, 5}));
  EXPECT_EQ(Bits(trace->rows[1].left_mps), 0x3fb999999999999aull);  // 0.1
}

TEST(ActionsCsvTest, ParsesThreeOutputsWithTwoLayerColumns) {
  auto trace = ParseActionsCsv(
      "inference,count0,count1,count2,left_mps,right_mps,layer0,layer1\n"
      "0,1,2,3,0.5,0.75,40,5\n"
      "1,0,0,4,-1,1e-3,12345678901,0\n",
      "actions.csv");
  ASSERT_TRUE(trace.ok()) << trace.status().ToString();
  EXPECT_EQ(trace->num_outputs, 3);
  EXPECT_EQ(trace->num_layers, 2);
  ASSERT_EQ(trace->rows.size(), 2u);
  EXPECT_EQ(trace->rows[0].counts, (std::vector<int>{1, 2, 3}));
  EXPECT_EQ(trace->rows[0].left_mps, 0.5);
  EXPECT_EQ(trace->rows[0].right_mps, 0.75);
  EXPECT_EQ(trace->rows[0].layer_spikes, (std::vector<std::int64_t>{40, 5}));
  EXPECT_EQ(trace->rows[1].counts, (std::vector<int>{0, 0, 4}));
  EXPECT_EQ(trace->rows[1].left_mps, -1.0);
  EXPECT_EQ(trace->rows[1].right_mps, 0.001);
  EXPECT_EQ(trace->rows[1].layer_spikes, (std::vector<std::int64_t>{12345678901, 0}));
}

TEST(ActionsCsvTest, HeaderOnlyAndEmpty) {
  auto trace = ParseActionsCsv("inference,count0,left_mps,right_mps\n", "a");
  ASSERT_TRUE(trace.ok()) << trace.status().ToString();
  EXPECT_EQ(trace->num_outputs, 1);
  EXPECT_TRUE(trace->rows.empty());
  EXPECT_ERROR(ParseActionsCsv("\xEF\xBB\xBF", "actions.csv"), StatusCode::kOutOfRange,
               "actions.csv:1:1: the file is empty, expected the header "
               "'inference,count0,count1,left_mps,right_mps[,layer0,...]'");
}

TEST(ActionsCsvTest, WrongHeader) {
  EXPECT_ERROR(ParseActionsCsv("inference,count0,count1,right_mps\n", "a"), kInvalid,
               "a:1:4: expected column 'count2' or 'left_mps' in the header, found 'right_mps'");
  EXPECT_ERROR(ParseActionsCsv("inference,left_mps,right_mps\n", "a"), kInvalid,
               "a:1:2: expected column 'count0' in the header, found 'left_mps'");
  EXPECT_ERROR(ParseActionsCsv("inference,count0,left_mps\n", "a"), kInvalid,
               "a:1:4: expected column 'right_mps' in the header, found the end of the header");
  EXPECT_ERROR(ParseActionsCsv("inference,count0,left_mps,right_mps,layer1\n", "a"), kInvalid,
               "a:1:5: expected column 'layer0' in the header, found 'layer1' (only "
               "layer0,layer1,... may follow right_mps)");
  EXPECT_ERROR(ParseActionsCsv("episode,count0,left_mps,right_mps\n", "a"), kInvalid,
               "a:1:1: expected column 'inference' in the header, found 'episode'");
}

TEST(ActionsCsvTest, ExpectedShapeMismatchNamesBoth) {
  const std::string k3 = "inference,count0,count1,count2,left_mps,right_mps,layer0,layer1\n";
  EXPECT_ERROR(ParseActionsCsv(k3, "a", 2), kInvalid,
               "a:1:4: expected 2 output count columns (count0..count1), found 3 "
               "(count0..count2)");
  EXPECT_ERROR(ParseActionsCsv(k3, "a", 3, 0), kInvalid,
               "a:1:7: expected 0 layer columns (no columns), found 2 (layer0..layer1)");
  EXPECT_ERROR(ParseActionsCsv(k3, "a", 3, 3), kInvalid,
               "a:1:9: expected 3 layer columns (layer0..layer2), found 2 (layer0..layer1)");
  EXPECT_TRUE(ParseActionsCsv(k3, "a", 3, 2).ok());
}

TEST(ActionsCsvTest, RowErrors) {
  const std::string h = "inference,count0,count1,left_mps,right_mps,layer0\n";
  EXPECT_ERROR(ParseActionsCsv(h + "1,0,0,0,0,0\n", "a"), kInvalid,
               "a:2:1: expected inference 0 (ids are 0-based and consecutive), got 1");
  EXPECT_ERROR(ParseActionsCsv(h + "0,0,0,0,0,0\n0,0,0,0,0,0\n", "a"), kInvalid,
               "a:3:1: expected inference 1");
  EXPECT_ERROR(ParseActionsCsv(h + "0,-1,0,0,0,0\n", "a"), kInvalid,
               "a:2:2: expected a spike count (integer >= 0), got '-1' (column count0)");
  EXPECT_ERROR(ParseActionsCsv(h + "0,0,1.5,0,0,0\n", "a"), kInvalid,
               "a:2:3: expected a spike count (integer >= 0), got '1.5' (column count1)");
  EXPECT_ERROR(ParseActionsCsv(h + "0,0,3000000000,0,0,0\n", "a"), kInvalid,
               "a:2:3: expected a spike count (integer >= 0), got '3000000000' (out of range, at "
               "most 2147483647) (column count1)");
  EXPECT_ERROR(ParseActionsCsv(h + "0,0,0,nan,0,0\n", "a"), kInvalid,
               "a:2:4: expected a finite wheel speed in m/s, got 'nan' (column left_mps)");
  EXPECT_ERROR(ParseActionsCsv(h + "0,0,0,0,-inf,0\n", "a"), kInvalid,
               "a:2:5: expected a finite wheel speed in m/s, got '-inf' (column right_mps)");
  EXPECT_ERROR(ParseActionsCsv(h + "0,0,0,0,1e999,0\n", "a"), kInvalid,
               "a:2:5: expected a finite wheel speed in m/s, got '1e999' (out of range)");
  EXPECT_ERROR(ParseActionsCsv(h + "0,0,0,0.1 ,0,0\n", "a"), kInvalid,
               "a:2:4: expected a finite wheel speed in m/s, got '0.1 ' (spaces around values");
  EXPECT_ERROR(ParseActionsCsv(h + "0,0,0,0,0,99999999999999999999\n", "a"), kInvalid,
               "a:2:6: expected a layer spike count (integer >= 0), got '99999999999999999999' "
               "(out of range) (column layer0)");
  EXPECT_ERROR(ParseActionsCsv(h + "0,0,0,0,0\n", "a"), kInvalid,
               "a:2:6: expected 6 fields (inference,count0..count1,left_mps,right_mps,layer0), "
               "found 5");
  EXPECT_ERROR(ParseActionsCsv(h + "0,0,0,0,0,0\n\n1,0,0,0,0,0\n", "a"), kInvalid,
               "a:3:1: expected a row of 6 fields, got a blank line");
}

TEST(ActionsCsvTest, FormatsExactText) {
  ir::ActionsTrace trace;
  trace.num_outputs = 2;
  trace.num_layers = 0;
  trace.rows.push_back(ir::ActionRow{0, {3, 1}, 0.1, -0.25, {}});
  auto text = FormatActionsCsv(trace);
  ASSERT_TRUE(text.ok()) << text.status().ToString();
  EXPECT_EQ(*text, "inference,count0,count1,left_mps,right_mps\n0,3,1,0.1,-0.25\n");

  trace.num_layers = 2;
  trace.rows[0].layer_spikes = {7, 0};
  text = FormatActionsCsv(trace);
  ASSERT_TRUE(text.ok()) << text.status().ToString();
  EXPECT_EQ(*text,
            "inference,count0,count1,left_mps,right_mps,layer0,layer1\n0,3,1,0.1,-0.25,7,0\n");
}

TEST(ActionsCsvTest, WriteThenReadIsBitIdentical) {
  ir::ActionsTrace trace;
  trace.num_outputs = 3;
  trace.num_layers = 2;
  trace.rows.push_back(ir::ActionRow{0, {0, 5, 2147483647}, 0.1, -1.0 / 3.0, {0, 9000000000}});
  trace.rows.push_back(ir::ActionRow{1, {1, 2, 3}, -0.0, 1e-300, {4, 5}});
  trace.rows.push_back(ir::ActionRow{2,
                                     {0, 0, 0},
                                     std::numeric_limits<double>::max(),
                                     std::numeric_limits<double>::denorm_min(),
                                     {0, 0}});
  const std::string path = sddpg::testing::TestTempDir() + "/actions.csv";
  ASSERT_TRUE(WriteActionsCsv(path, trace).ok());
  auto back = ReadActionsCsv(path, 3, 2);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ASSERT_EQ(back->rows.size(), 3u);
  for (std::size_t r = 0; r < 3; ++r) {
    EXPECT_EQ(back->rows[r].inference, trace.rows[r].inference);
    EXPECT_EQ(back->rows[r].counts, trace.rows[r].counts);
    EXPECT_EQ(Bits(back->rows[r].left_mps), Bits(trace.rows[r].left_mps)) << r;
    EXPECT_EQ(Bits(back->rows[r].right_mps), Bits(trace.rows[r].right_mps)) << r;
    EXPECT_EQ(back->rows[r].layer_spikes, trace.rows[r].layer_spikes);
  }
}

TEST(ActionsCsvTest, WriterValidates) {
  ir::ActionsTrace trace;
  trace.num_outputs = 2;
  trace.rows.push_back(ir::ActionRow{1, {0, 0}, 0, 0, {}});
  EXPECT_ERROR(FormatActionsCsv(trace), kInvalid,
               "ActionsTrace: row 0: inference is 1, expected 0");
  trace.rows[0] = ir::ActionRow{0, {0}, 0, 0, {}};
  EXPECT_ERROR(FormatActionsCsv(trace), kInvalid, "row 0: 1 counts, expected num_outputs = 2");
  trace.rows[0] = ir::ActionRow{0, {0, -3}, 0, 0, {}};
  EXPECT_ERROR(FormatActionsCsv(trace), kInvalid, "count1 is -3, expected >= 0");
  trace.rows[0] = ir::ActionRow{0, {0, 0}, std::nan(""), 0, {}};
  EXPECT_ERROR(FormatActionsCsv(trace), kInvalid, "expected finite values");
  trace.rows[0] = ir::ActionRow{0, {0, 0}, 0, 0, {1}};
  EXPECT_ERROR(FormatActionsCsv(trace), kInvalid, "1 layer spike counts, expected num_layers = 0");
  trace.num_outputs = 0;
  EXPECT_ERROR(FormatActionsCsv(trace), kInvalid, "expected num_outputs >= 1");
  const std::string path = sddpg::testing::TestTempDir() + "/actions.csv";
  EXPECT_FALSE(WriteActionsCsv(path, trace).ok());
  EXPECT_FALSE(std::filesystem::exists(path));
}

}  // namespace
}  // namespace sddpg::formats
