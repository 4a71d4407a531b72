#include "sddpg/fidelity/ann_executor.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "sddpg/formats/checkpoint.h"
#include "test_util.h"

namespace sddpg::runtime {
namespace {

// 2 -> 2 (ReLU) -> 1 (sigmoid), by hand:
//   h = relu([[1, -1], [0.5, 2]] x + [0, -1]); y = sigmoid([1, 1] h + 0.5)
//   x = (2, 1): h = relu(2 - 1, 1 + 2 - 1) = (1, 2), y = sigmoid(3.5) = 0.970688
//   x = (0, 0): h = relu(0, -1) = (0, 0), y = sigmoid(0.5) = 0.622459
ir::AnnModel Tiny() {
  ir::AnnModel model;
  model.num_inputs = 2;
  model.layers = {{{"fc1", 2, 2, {1, -1, 0.5f, 2}, {0, -1}}, ir::Activation::kRelu},
                  {{"fc2", 2, 1, {1, 1}, {0.5f}}, ir::Activation::kSigmoid}};
  return model;
}

TEST(AnnExecutorTest, HandWorkedForwardPass) {
  auto ann = fidelity::AnnExecutor::Create(Tiny());
  ASSERT_TRUE(ann.ok()) << ann.status().ToString();
  float y = 0;
  ASSERT_TRUE(ann->Run(std::vector<float>{2, 1}, std::span(&y, 1)).ok());
  EXPECT_NEAR(y, 1.0 / (1.0 + std::exp(-3.5)), 1e-6);
  ASSERT_TRUE(ann->Run(std::vector<float>{0, 0}, std::span(&y, 1)).ok());
  EXPECT_NEAR(y, 1.0 / (1.0 + std::exp(-0.5)), 1e-6);
}

TEST(AnnExecutorTest, BatchEqualsOneAtATime) {
  auto ann = fidelity::AnnExecutor::Create(Tiny());
  ASSERT_TRUE(ann.ok());
  const std::vector<float> inputs = {2, 1, 0, 0, -1, 3, 0.5f, 0.25f};
  std::vector<float> batch(4);
  ASSERT_TRUE(ann->RunBatch(inputs, 4, batch).ok());
  for (int i = 0; i < 4; ++i) {
    float y = 0;
    ASSERT_TRUE(ann->Run(std::span(inputs).subspan(2 * i, 2), std::span(&y, 1)).ok());
    EXPECT_FLOAT_EQ(batch[i], y) << i;
  }
  EXPECT_EQ(ann->Run(std::vector<float>{1}, batch).code(), StatusCode::kInvalidArgument);
}

TEST(AnnExecutorTest, DdpgActorGivesActionsInZeroOne) {
  const std::string path = testing::ReferencePath("ddpg.pt");
  SDDPG_REQUIRE_REFERENCE(path);
  auto model = formats::LoadActorCheckpoint({path});
  ASSERT_TRUE(model.ok());
  auto ann = fidelity::AnnExecutor::Create(std::get<ir::AnnModel>(*model));
  ASSERT_TRUE(ann.ok());
  EXPECT_EQ(ann->num_inputs(), 22);
  EXPECT_EQ(ann->num_outputs(), 2);
  // The sigmoid keeps actions in [0, 1]; different states give different ones.
  std::vector<float> a(2), b(2);
  std::vector<float> state(22, 0.3f);
  ASSERT_TRUE(ann->Run(state, a).ok());
  state[0] = -1.0f;  // goal to the other side
  state[4] = 0.9f;
  ASSERT_TRUE(ann->Run(state, b).ok());
  for (float x : {a[0], a[1], b[0], b[1]}) {
    EXPECT_TRUE(std::isfinite(x));
    EXPECT_GE(x, 0.0f);
    EXPECT_LE(x, 1.0f);
  }
  EXPECT_NE(a, b);
}

}  // namespace
}  // namespace sddpg::runtime
