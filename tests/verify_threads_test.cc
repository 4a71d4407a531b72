// sddpgc verify over threads and in the lanes of the batched engine: the
// report must be byte-identical to the serial one-at-a-time run (spikes
// drawn in order, results summed in order), across a chunk boundary (256
// inferences) and a partial last group of lanes, and reset none is refused
// on several threads. A program whose inferences do not end at rest must
// fall back to the one-at-a-time run (its state carries over).
#include <cstdint>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "sddpg/compiler/compile.h"
#include "sddpg/fidelity/verify.h"
#include "sddpg/formats/sddpg_checkpoint.h"
#include "test_util.h"

namespace sddpg::fidelity {
namespace {

TEST(VerifyThreadsTest, ThreadsGiveTheSerialReport) {
  const std::string weights = testing::ReferencePath("sddpg_bw_5_weights.p");
  const std::string bias = testing::ReferencePath("sddpg_bw_5_bias.p");
  if (!std::filesystem::exists(weights)) GTEST_SKIP() << "reference data not found";
  const auto model = formats::ReadSddpgCheckpoint(weights, bias);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  const auto compiled = compiler::Compile(*model, {});
  ASSERT_TRUE(compiled.ok()) << compiled.status().ToString();
  ir::StatesTrace states;
  states.num_inputs = 24;
  std::uint64_t x = 3;
  for (int n = 0; n < 300; ++n) {
    for (int i = 0; i < 24; ++i) {
      x = x * 6364136223846793005ull + 1442695040888963407ull;
      states.probabilities.push_back(static_cast<float>((x >> 40) % 101) / 100.0f);
    }
  }
  VerifyOptions options;
  options.batch = 1;
  const auto serial = Verify(compiled->program, *model, states, options);
  ASSERT_TRUE(serial.ok()) << serial.status().ToString();
  ASSERT_EQ(serial->inferences, 300);
  ASSERT_FALSE(serial->worst.empty());  // the comparison covers disagreeing inferences
  // Lanes: the default 64 (300 = 4 x 64 + 44), 7 (groups across the chunk
  // boundary at 256), more lanes than inferences; on 1 and 3 threads.
  for (const int threads : {1, 3}) {
    for (const int batch : {1, 64, 7, 512}) {
      if (threads == 1 && batch == 1) continue;
      options.threads = threads;
      options.batch = batch;
      const auto run = Verify(compiled->program, *model, states, options);
      ASSERT_TRUE(run.ok()) << run.status().ToString();
      EXPECT_EQ(VerifyReportJson(*run), VerifyReportJson(*serial))
          << threads << " threads, batch " << batch;
      EXPECT_EQ(FormatVerifyReport(*run), FormatVerifyReport(*serial))
          << threads << " threads, batch " << batch;
    }
  }
  options.threads = 3;
  options.batch = 64;

  options.reset = x86_host::ResetPolicy::kNone;
  const auto refused = Verify(compiled->program, *model, states, options);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("reset policy"), std::string::npos);
  options.batch = 0;
  options.reset = x86_host::ResetPolicy::kStaggered;
  const auto no_lanes = Verify(compiled->program, *model, states, options);
  ASSERT_FALSE(no_lanes.ok());
  EXPECT_NE(no_lanes.status().message().find("batch must be 1..4096"), std::string::npos);
}

// Without its reset plan the program's inferences leave state behind, so
// each depends on the one before: the batched verify must notice (lanes not
// at rest) and give the one-at-a-time report, which differs from the
// program's with resets.
TEST(VerifyThreadsTest, InferencesThatDoNotEndAtRestRunOneAtATime) {
  const std::string weights = testing::ReferencePath("sddpg_bw_5_weights.p");
  const std::string bias = testing::ReferencePath("sddpg_bw_5_bias.p");
  if (!std::filesystem::exists(weights)) GTEST_SKIP() << "reference data not found";
  const auto model = formats::ReadSddpgCheckpoint(weights, bias);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  auto compiled = compiler::Compile(*model, {});
  ASSERT_TRUE(compiled.ok()) << compiled.status().ToString();
  ir::StatesTrace states;
  states.num_inputs = 24;
  std::uint64_t x = 11;
  for (int n = 0; n < 150; ++n) {
    for (int i = 0; i < 24; ++i) {
      x = x * 6364136223846793005ull + 1442695040888963407ull;
      states.probabilities.push_back(static_cast<float>((x >> 40) % 101) / 100.0f);
    }
  }
  VerifyOptions options;
  const auto with_resets = Verify(compiled->program, *model, states, options);
  ASSERT_TRUE(with_resets.ok()) << with_resets.status().ToString();
  compiled->program.schedule->resets.clear();
  options.batch = 1;
  const auto serial = Verify(compiled->program, *model, states, options);
  ASSERT_TRUE(serial.ok()) << serial.status().ToString();
  ASSERT_NE(VerifyReportJson(*serial), VerifyReportJson(*with_resets))
      << "the carried-over state should change some counts";
  options.batch = 64;
  const auto batched = Verify(compiled->program, *model, states, options);
  ASSERT_TRUE(batched.ok()) << batched.status().ToString();
  EXPECT_EQ(VerifyReportJson(*batched), VerifyReportJson(*serial));
  EXPECT_EQ(FormatVerifyReport(*batched), FormatVerifyReport(*serial));
}

}  // namespace
}  // namespace sddpg::fidelity
