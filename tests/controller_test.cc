// runtime::Controller, the embedding API: no allocation per call, clamped
// inputs, determinism, and inferences independent of each other.
#include "sddpg/runtime/controller.h"

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <new>

#include <gtest/gtest.h>

#include "alloc_counter.h"
#include "sddpg/compiler/compile.h"
#include "sddpg/formats/sddpg_checkpoint.h"
#include "test_util.h"

namespace sddpg::runtime {
namespace {

// A 2-input, 2-output SAN small enough to reason about: output j reads input
// j with weight 1 (float), so an input that spikes at every step drives its
// wheel hard and a silent one leaves it at rest.
ir::Program TinyProgram() {
  ir::SanModel model;
  model.num_inputs = 2;
  ir::SanLayer layer;
  layer.dense = {"out", 2, 2, {1.0f, 0.0f, 0.0f, 1.0f}, {0.0f, 0.0f}};
  model.layers = {layer};
  auto compiled = compiler::Compile(model, {});
  EXPECT_TRUE(compiled.ok()) << compiled.status().ToString();
  return std::move(compiled->program);
}

TEST(ControllerTest, DrivesTheWheelOfTheActiveInput) {
  auto controller = Controller::Create(TinyProgram(), {});
  ASSERT_TRUE(controller.ok()) << controller.status().ToString();
  ActResult result;
  // Input 0 always spikes, input 1 never: with w = 1 and V_th 0.5, c = 1,
  // 1.5, 1.75, ... exceeds the threshold every step -> 5 spikes of T = 5.
  ASSERT_EQ(controller->Act(std::vector<float>{1.0f, 0.0f}, &result), ControllerStatus::kOk);
  EXPECT_EQ(result.counts[0], 5);
  EXPECT_EQ(result.counts[1], 0);
  EXPECT_DOUBLE_EQ(result.command.left_mps, 0.5);
  EXPECT_DOUBLE_EQ(result.command.right_mps, 0.05);
  EXPECT_GT(result.chip_energy_uj, 0.0);
  EXPECT_GT(result.chip_time_us, 0.0);  // cycle timing is the default
  EXPECT_EQ(result.inputs_clamped, 0);
}

TEST(ControllerTest, FunctionalTimingGivesTheSameSpikesAndNoChipTime) {
  ControllerConfig functional;
  functional.timing = TimingMode::kFunctional;
  auto a = Controller::Create(TinyProgram(), functional);
  auto b = Controller::Create(TinyProgram(), {});
  ASSERT_TRUE(a.ok() && b.ok());
  ActResult ra, rb;
  for (int i = 0; i < 20; ++i) {
    const std::vector<float> p = {0.45f, 0.55f};
    ASSERT_EQ(a->Act(p, &ra), ControllerStatus::kOk);
    ASSERT_EQ(b->Act(p, &rb), ControllerStatus::kOk);
    ASSERT_EQ(ra.counts[0], rb.counts[0]);
    ASSERT_EQ(ra.counts[1], rb.counts[1]);
    ASSERT_EQ(ra.chip_energy_uj, rb.chip_energy_uj);
    ASSERT_EQ(ra.chip_time_us, 0.0);
    ASSERT_FALSE(ra.chip_time_modelled);  // not a modelled 0
    ASSERT_GT(rb.chip_time_us, 0.0);
    ASSERT_TRUE(rb.chip_time_modelled);
  }
}

TEST(ControllerTest, BadObservationsAreClampedAndFlagged) {
  auto controller = Controller::Create(TinyProgram(), {});
  ASSERT_TRUE(controller.ok());
  ActResult result;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  ASSERT_EQ(controller->Act(std::vector<float>{nan, 7.0f}, &result), ControllerStatus::kOk);
  EXPECT_EQ(result.inputs_clamped, 2);
  EXPECT_EQ(result.counts[0], 0);  // NaN -> 0: never spikes
  EXPECT_EQ(result.counts[1], 5);  // 7 -> 1: spikes every step
  ASSERT_EQ(controller->Act(std::vector<float>{-INFINITY, 0.5f}, &result), ControllerStatus::kOk);
  EXPECT_EQ(result.inputs_clamped, 1);
  EXPECT_EQ(controller->Act(std::vector<float>{0.5f}, &result), ControllerStatus::kInvalidInput);
}

TEST(ControllerTest, SameSeedSameResults) {
  ControllerConfig config;
  config.seed = 42;
  auto a = Controller::Create(TinyProgram(), config);
  auto b = Controller::Create(TinyProgram(), config);
  ASSERT_TRUE(a.ok() && b.ok());
  ActResult ra, rb;
  for (int i = 0; i < 50; ++i) {
    const std::vector<float> p = {0.3f, 0.6f};
    ASSERT_EQ(a->Act(p, &ra), ControllerStatus::kOk);
    ASSERT_EQ(b->Act(p, &rb), ControllerStatus::kOk);
    ASSERT_EQ(ra.counts[0], rb.counts[0]);
    ASSERT_EQ(ra.counts[1], rb.counts[1]);
  }
}

TEST(ControllerTest, NoAllocationPerCall) {
  auto controller = Controller::Create(TinyProgram(), {});
  ASSERT_TRUE(controller.ok());
  ActResult result;
  const std::vector<float> p = {0.4f, 0.8f};
  ASSERT_EQ(controller->Act(p, &result), ControllerStatus::kOk);  // warm up
  testing::g_allocs = 0;
  testing::g_count_allocs = true;
  bool all_ok = true;
  for (int i = 0; i < 10000; ++i)
    all_ok = all_ok && controller->Act(p, &result) == ControllerStatus::kOk;
  testing::g_count_allocs = false;
  EXPECT_TRUE(all_ok);
  EXPECT_EQ(testing::g_allocs.load(), 0);
}

class ReferenceControllerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string weights = testing::ReferencePath("sddpg_bw_5_weights.p");
    SDDPG_REQUIRE_REFERENCE(weights);
    SDDPG_REQUIRE_REFERENCE(testing::ReferencePath("sddpg_bw_5_bias.p"));
    auto model = formats::ReadSddpgCheckpoint(weights, testing::ReferencePath("sddpg_bw_5_bias.p"));
    ASSERT_TRUE(model.ok());
    auto compiled = compiler::Compile(*model, {});
    ASSERT_TRUE(compiled.ok());
    program_ = std::move(compiled->program);
  }
  ir::Program program_;
};

// With the staggered resets every inference starts from zero, so a run of
// back-to-back inferences gives exactly what each gives alone.
TEST_F(ReferenceControllerTest, BackToBackEqualsIsolated) {
  auto running = Controller::Create(program_, {});
  ASSERT_TRUE(running.ok());
  std::vector<std::uint8_t> spikes(5 * 24);
  std::uint32_t x = 12345;
  for (int n = 0; n < 40; ++n) {
    for (auto& s : spikes) {
      x = x * 1103515245u + 12345u;
      s = (x >> 16) % 3 == 0;
    }
    ActResult together, alone;
    ASSERT_EQ(running->ActOnSpikes(spikes, &together), ControllerStatus::kOk);
    auto fresh = Controller::Create(program_, {});
    ASSERT_TRUE(fresh.ok());
    ASSERT_EQ(fresh->ActOnSpikes(spikes, &alone), ControllerStatus::kOk);
    ASSERT_EQ(together.counts[0], alone.counts[0]) << "inference " << n;
    ASSERT_EQ(together.counts[1], alone.counts[1]) << "inference " << n;
  }
}

}  // namespace
}  // namespace sddpg::runtime
