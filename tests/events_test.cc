// EVENTS.csv / .npy input and OUT / TRACE output of `loihi-emu run --events`
// (formats/events.h). The .npy bytes are written by hand from numpy's format
// description (magic, version, little-endian header length, dict, data).
#include "sddpg/formats/events.h"

#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "sddpg/base/file_util.h"
#include "status_matchers.h"
#include "test_util.h"

namespace sddpg {
namespace {

using ir::EventStreams;

// A version-1 .npy image with `dict` as the header (padded as numpy pads).
std::vector<std::uint8_t> Npy(const std::string& dict, const std::vector<std::uint8_t>& data) {
  std::string header = dict;
  while ((10 + header.size() + 1) % 64 != 0) header += ' ';
  header += '\n';
  std::vector<std::uint8_t> out;
  for (const char c : std::string("\x93NUMPY\x01")) out.push_back(static_cast<std::uint8_t>(c));
  out.push_back(0);
  out.push_back(static_cast<std::uint8_t>(header.size() & 0xff));
  out.push_back(static_cast<std::uint8_t>(header.size() >> 8));
  out.insert(out.end(), header.begin(), header.end());
  out.insert(out.end(), data.begin(), data.end());
  return out;
}

TEST(EventsTest, CsvWithTwoSamples) {
  ASSERT_OK_AND_ASSIGN(
      const auto e,
      formats::ParseEventsCsv("sample,t,i0,i1\n0,1,1,0\n0,2,0,1\n1,1,0,0\n1,2,1,1\n", "e.csv"));
  EXPECT_EQ(e.num_samples, 2);
  EXPECT_EQ(e.timesteps, 2);
  EXPECT_EQ(e.num_inputs, 2);
  EXPECT_EQ(e.spikes, (std::vector<std::uint8_t>{1, 0, 0, 1, 0, 0, 1, 1}));
}

TEST(EventsTest, CsvErrorsSpeakOfSamples) {
  EXPECT_STATUS(formats::ParseEventsCsv("inference,t,i0\n0,1,1\n", "e.csv").status(),
                StatusCode::kInvalidArgument, "e.csv:1:1: expected the header");
  EXPECT_STATUS(formats::ParseEventsCsv("sample,t,i0\n0,1,2\n", "e.csv").status(),
                StatusCode::kInvalidArgument, "e.csv:2:3: expected a spike value 0 or 1");
  EXPECT_STATUS(formats::ParseEventsCsv("sample,t,i0,i1\n0,1,1,0\n", "e.csv", 3).status(),
                StatusCode::kInvalidArgument, "expected 3 input columns");
}

TEST(EventsTest, NpyUint8AndFloatAndTwoDimensions) {
  // (2, 2, 3) uint8: sample 1, t = 2, input 2 is the last byte.
  ASSERT_OK_AND_ASSIGN(
      const auto e,
      formats::ParseEventsNpy(Npy("{'descr': '|u1', 'fortran_order': False, 'shape': (2, 2, 3), }",
                                  {1, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 1}),
                              "e.npy"));
  EXPECT_EQ(e.num_samples, 2);
  EXPECT_EQ(e.timesteps, 2);
  EXPECT_EQ(e.num_inputs, 3);
  EXPECT_EQ(e.Sample(1)[5], 1);
  // (2, 1) float32 little-endian 1.0f = 00 00 80 3f: one sample, T = 2.
  ASSERT_OK_AND_ASSIGN(
      const auto f,
      formats::ParseEventsNpy(Npy("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 1), }",
                                  {0, 0, 0x80, 0x3f, 0, 0, 0, 0}),
                              "f.npy"));
  EXPECT_EQ(f.num_samples, 1);
  EXPECT_EQ(f.spikes, (std::vector<std::uint8_t>{1, 0}));
}

TEST(EventsTest, MalformedNpyIsOneClearErrorNeverACrash) {
  const std::string ok = "{'descr': '|u1', 'fortran_order': False, 'shape': (1, 1, 2), }";
  const std::vector<std::pair<std::vector<std::uint8_t>, std::string>> cases = {
      {{0x93, 'N', 'U', 'M'}, "no \\x93NUMPY magic"},
      {Npy(ok, {1}), "but the file has 1 data bytes"},
      {Npy("{'descr': '|u1', 'fortran_order': True, 'shape': (1, 1, 2), }", {1, 0}),
       "fortran_order is True"},
      {Npy("{'descr': '<c16', 'fortran_order': False, 'shape': (1,), }", {}), "dtype"},
      {Npy("{'descr': '|u1', 'fortran_order': False, 'shape': (99999999999, 1, 1), }", {}),
       "exceeds the limit"},
      {Npy("{'descr': '|u1', 'fortran_order': False, 'shape': (1, 1, x), }", {}), "non-integer"},
      {Npy("{'descr': '|u1', 'shape': (1, 1, 2), }", {1, 0}), "lacks"},
      {Npy(ok, {1, 2}), "value 2.000000 at sample 0, t = 1, input 1"},
      {Npy("{'descr': '|u1', 'fortran_order': False, 'shape': (2,), }", {1, 0}),
       "1 dimensions, expected (samples, T, inputs)"},
  };
  for (const auto& [bytes, want] : cases) {
    EXPECT_STATUS(formats::ParseEventsNpy(bytes, "bad.npy").status(), StatusCode::kInvalidArgument,
                  want);
  }
  // A header length pointing past the end of the file.
  std::vector<std::uint8_t> truncated = Npy(ok, {1, 0});
  truncated.resize(20);
  EXPECT_STATUS(formats::ParseEventsNpy(truncated, "bad.npy").status(),
                StatusCode::kInvalidArgument, "does not fit the file");
}

TEST(EventsTest, WritersRoundTripAndOutputHeaders) {
  const std::string dir = testing::TestTempDir();
  EventStreams e;
  e.num_inputs = 2;
  e.timesteps = 3;
  e.num_samples = 2;
  e.spikes = {1, 0, 0, 1, 1, 1, 0, 0, 0, 1, 1, 0};
  for (const char* name : {"/e.csv", "/e.npy"}) {
    ASSERT_OK(formats::WriteEvents(dir + name, e));
    ASSERT_OK_AND_ASSIGN(const auto back, formats::ReadEvents(dir + name, 2));
    EXPECT_EQ(back.spikes, e.spikes) << name;
    EXPECT_EQ(back.timesteps, 3) << name;
  }
  ir::OutputCounts counts{3, 2, {1, 0, 7, 2, 2, 0}};
  ASSERT_OK(formats::WriteOutputCounts(dir + "/out.csv", counts));
  ASSERT_OK_AND_ASSIGN(const auto text, ReadFileBytes(dir + "/out.csv", 1 << 20));
  EXPECT_EQ(std::string(text.begin(), text.end()), "sample,o0,o1,o2\n0,1,0,7\n1,2,2,0\n");
  ir::OutputTrace trace{1, 1, 2, {0, 1}};
  ASSERT_OK(formats::WriteOutputTrace(dir + "/trace.csv", trace));
  ASSERT_OK_AND_ASSIGN(const auto trace_text, ReadFileBytes(dir + "/trace.csv", 1 << 20));
  EXPECT_EQ(std::string(trace_text.begin(), trace_text.end()), "sample,t,o0\n0,1,0\n0,2,1\n");
  ASSERT_OK(formats::WriteOutputCounts(dir + "/out.npy", counts));
  ASSERT_OK_AND_ASSIGN(const auto npy, ReadFileBytes(dir + "/out.npy", 1 << 20));
  ASSERT_OK_AND_ASSIGN(const auto parsed, formats::ParseNpy(npy, "out.npy", 100));
  EXPECT_EQ(parsed.shape, (std::vector<std::int64_t>{2, 3}));
  EXPECT_EQ(parsed.values, (std::vector<double>{1, 0, 7, 2, 2, 0}));
}

}  // namespace
}  // namespace sddpg
