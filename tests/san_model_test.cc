#include "sddpg/ir/san_model.h"

#include <cmath>

#include <gtest/gtest.h>

namespace sddpg::formats {
namespace {

ir::SanModel TinyModel() {
  ir::SanModel model;
  model.num_inputs = 2;
  ir::SanLayer hidden;
  hidden.dense = {"layer0", 2, 3, {1, 2, 3, 4, 5, 6}, {0.1f, 0.2f, 0.3f}};
  ir::SanLayer out;
  out.dense = {"layer1", 3, 1, {1, -1, 0.5f}, {0}};
  model.layers = {hidden, out};
  return model;
}

TEST(SanModelTest, DefaultsFollowTheSpec) {
  const ir::LifParams n;
  EXPECT_EQ(n.threshold, 0.5f);
  EXPECT_EQ(n.current_decay, 0.5f);
  EXPECT_EQ(n.voltage_decay, 0.75f);
  const ir::OutputDecoding d;
  EXPECT_EQ(d.wheel_speed_min_mps, 0.05f);
  EXPECT_EQ(d.wheel_speed_max_mps, 0.5f);
  EXPECT_EQ(ir::SanModel().timesteps, 5);
}

TEST(SanModelTest, ValidChain) {
  const ir::SanModel model = TinyModel();
  EXPECT_TRUE(model.Validate().ok()) << model.Validate().ToString();
  EXPECT_EQ(model.ShapeString(), "2-3-1");
  EXPECT_EQ(model.num_outputs(), 1);
  EXPECT_EQ(model.layers[0].dense.Weight(1, 0), 3.0f);  // row-major (out, in)
  EXPECT_EQ(model.layers[1].dense.MaxAbsWeight(), 1.0f);
  EXPECT_FLOAT_EQ(model.layers[0].dense.MaxAbsBias(), 0.3f);
}

TEST(SanModelTest, WrongWeightCountNamesTheLayer) {
  ir::SanModel model = TinyModel();
  model.layers[1].dense.weights.pop_back();
  const Status s = model.Validate();
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("layer 1 (layer1): has 2 weights, expected 1 x 3 = 3"),
            std::string::npos)
      << s.message();
}

TEST(SanModelTest, InfiniteBiasNamesTheIndex) {
  ir::SanModel model = TinyModel();
  model.layers[0].dense.bias[2] = INFINITY;
  const Status s = model.Validate();
  EXPECT_NE(s.message().find("bias [2] is not finite"), std::string::npos) << s.message();
}

TEST(SanModelTest, BadNeuronParametersAreRefused) {
  ir::SanModel model = TinyModel();
  model.layers[1].neuron.voltage_decay = 1.5f;
  EXPECT_NE(model.Validate().message().find("layer 1: voltage decay factor"), std::string::npos);
  model = TinyModel();
  model.layers[0].neuron.threshold = 0.0f;
  EXPECT_NE(model.Validate().message().find("threshold"), std::string::npos);
  model = TinyModel();
  model.timesteps = 0;
  EXPECT_NE(model.Validate().message().find("timesteps T = 0"), std::string::npos);
}

TEST(SanModelTest, EmptyModelIsRefused) {
  ir::SanModel model;
  model.num_inputs = 4;
  EXPECT_EQ(model.Validate().message(), "model has no layers");
}

TEST(AnnModelTest, ValidatesTheSameChain) {
  ir::AnnModel model;
  model.num_inputs = 2;
  model.layers = {{{"fc1", 2, 2, {1, 2, 3, 4}, {0, 0}}, ir::Activation::kRelu},
                  {{"fc2", 3, 1, {1, 2, 3}, {0}}, ir::Activation::kSigmoid}};
  const Status s = model.Validate();
  EXPECT_NE(s.message().find("takes 3 inputs but the previous stage gives 2"), std::string::npos)
      << s.message();
  EXPECT_EQ(ir::ActivationName(ir::Activation::kSigmoid), "sigmoid");
}

}  // namespace
}  // namespace sddpg::formats
