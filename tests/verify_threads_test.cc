// sddpgc verify over threads: the report must be byte-identical to the
// serial one (spikes drawn in order, results summed in order), across a
// chunk boundary (256 inferences), and reset none is refused.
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
  const auto serial = Verify(compiled->program, *model, states, options);
  ASSERT_TRUE(serial.ok()) << serial.status().ToString();
  ASSERT_EQ(serial->inferences, 300);
  ASSERT_FALSE(serial->worst.empty());  // the comparison covers disagreeing inferences
  options.threads = 3;
  const auto threaded = Verify(compiled->program, *model, states, options);
  ASSERT_TRUE(threaded.ok()) << threaded.status().ToString();
  EXPECT_EQ(VerifyReportJson(*threaded), VerifyReportJson(*serial));
  EXPECT_EQ(FormatVerifyReport(*threaded), FormatVerifyReport(*serial));

  options.reset = x86_host::ResetPolicy::kNone;
  const auto refused = Verify(compiled->program, *model, states, options);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("reset policy"), std::string::npos);
}

}  // namespace
}  // namespace sddpg::fidelity
