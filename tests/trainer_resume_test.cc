// The training loop: the environment's reward (SDDPG.md 5), determinism, and
// exact resume from a training-state file (train N steps in one go against
// N/2, save, restore, N/2 more: identical weights, optimiser state and curve).
#include <filesystem>
#include <vector>

#include <gtest/gtest.h>

#include "sddpg/sim/world.h"
#include "sddpg/trainer/nav_env.h"
#include "sddpg/trainer/trainer.h"
#include "status_matchers.h"
#include "test_util.h"

namespace sddpg::trainer {
namespace {

// An empty 10 m x 10 m room (walls at 0 and 10): env 1 of the curriculum
// samples inside [4, 12]^2 in the real world, so this test uses env 1's
// fixed start (8, 8) with a room that contains it.
constexpr char kRoomSdf[] = R"(<?xml version="1.0"?>
<sdf version="1.5"><world name="w">
<model name="walls"><static>1</static><pose>0 0 0 0 0 0</pose>
<link name="l"><collision name="c"><geometry><polyline>
<point>3 3</point><point>13 3</point><point>13 13</point><point>3 13</point>
<height>1</height></polyline></geometry></collision></link></model>
</world></sdf>)";

sim::World Room() {
  StatusOr<sim::World> w = sim::ParseWorldSdf(kRoomSdf, "room.world");
  EXPECT_TRUE(w.ok()) << w.status().ToString();
  return w.ok() ? std::move(w).value() : sim::World{};
}

TEST(NavTrainingEnvTest, ProgressRewardAndTerminals) {
  const sim::World world = Room();
  sim::SimConfig sim;
  sim.lidar.noise_sd_m = 0;
  NavTrainingEnv env(world, sim, RewardConfig{});
  // Facing the goal 2 m ahead; full speed on both wheels moves 0.05 m.
  env.Reset({{8, 8, 0}, {10, 8}}, 1);
  EXPECT_NEAR(env.state().goal_distance_m, 2.0, 1e-12);
  EXPECT_FLOAT_EQ(env.state().critic_state[0], 0.0f);   // goal straight ahead
  EXPECT_FLOAT_EQ(env.state().critic_state[1], 0.15f);  // 0.3 / 2
  double reward = 0;
  EXPECT_EQ(env.Step(1, 1, 2, &reward), StepOutcome::kRunning);
  EXPECT_NEAR(reward, 15 * 0.05, 1e-9);
  EXPECT_FLOAT_EQ(env.state().critic_state[2], 1.0f);  // |v| / 0.5 at 0.5 m/s
  // Left wheel at 0.05, right at 0.5: w = 0.45 / 0.25 = 1.8 rad/s -> w / 2 = 0.9.
  env.Step(0, 1, 3, &reward);
  EXPECT_FLOAT_EQ(env.state().critic_state[3], 0.9f);
  // A goal 0.52 m ahead is reached in one full-speed step: +30.
  env.Reset({{8, 8, 0}, {8.52, 8}}, 1);
  EXPECT_EQ(env.Step(1, 1, 2, &reward), StepOutcome::kSuccess);
  EXPECT_EQ(reward, 30);
  // 0.38 m from the east wall (x = 13), driving at it: within 0.35 m -> -20.
  env.Reset({{12.62, 8, 0}, {4, 4}}, 1);
  EXPECT_EQ(env.Step(1, 1, 2, &reward), StepOutcome::kCollision);
  EXPECT_EQ(reward, -20);
}

TrainerConfig TinyConfig() {
  TrainerConfig c;
  c.san.hidden = {16, 16};
  c.san.timesteps = 3;
  c.critic.hidden = 24;
  c.batch = 8;
  c.warmup_transitions = 8;
  c.replay_capacity = 40;  // wraps during the test
  c.episodes = {4, 0, 0, 0};
  c.step_cap_start = {15, 1, 1, 1};
  c.actor_lr = 1e-3f;
  c.critic_lr = 1e-3f;
  c.seed = 5;
  return c;
}

void RunSteps(Trainer& t, int steps) {
  for (int i = 0; i < steps && !t.finished(); ++i) ASSERT_OK(t.Step());
}

TEST(TrainerTest, ResumeIsExact) {
  const sim::World world = Room();
  const int n = 50;
  auto whole_or = Trainer::Create(TinyConfig(), world);
  ASSERT_OK(whole_or.status());
  Trainer& whole = *whole_or.value();
  RunSteps(whole, n);
  ASSERT_EQ(whole.global_step(), n);
  ASSERT_GE(whole.episode(), 1);  // an episode boundary lies inside the run

  auto first_or = Trainer::Create(TinyConfig(), world);
  ASSERT_OK(first_or.status());
  RunSteps(*first_or.value(), n / 2 + 3);  // mid-episode (caps are 15, 16, ...)
  const std::vector<std::uint8_t> state = first_or.value()->SerializeState();
  auto resumed_or = Trainer::Restore(state, "state.bin", world);
  ASSERT_OK(resumed_or.status());
  Trainer& resumed = *resumed_or.value();
  EXPECT_EQ(resumed.global_step(), n / 2 + 3);
  RunSteps(resumed, n - (n / 2 + 3));

  const std::vector<float> a(whole.actor_params().begin(), whole.actor_params().end());
  const std::vector<float> b(resumed.actor_params().begin(), resumed.actor_params().end());
  EXPECT_EQ(a, b);
  ASSERT_EQ(whole.CriticLayers().size(), resumed.CriticLayers().size());
  for (std::size_t k = 0; k < whole.CriticLayers().size(); ++k) {
    EXPECT_EQ(whole.CriticLayers()[k].weights, resumed.CriticLayers()[k].weights);
  }
  // Everything else (targets, Adam moments, replay, robot) is in the state.
  EXPECT_EQ(whole.SerializeState(), resumed.SerializeState());
  EXPECT_EQ(FormatCurveCsv(whole.curve()), FormatCurveCsv(resumed.curve()));
}

TEST(TrainerTest, TrainingChangesTheActorAndTheRunIsReproducible) {
  const sim::World world = Room();
  auto a_or = Trainer::Create(TinyConfig(), world);
  auto b_or = Trainer::Create(TinyConfig(), world);
  ASSERT_OK(a_or.status());
  ASSERT_OK(b_or.status());
  const std::vector<float> initial(a_or.value()->actor_params().begin(),
                                   a_or.value()->actor_params().end());
  RunSteps(*a_or.value(), 30);
  RunSteps(*b_or.value(), 30);
  const std::vector<float> after(a_or.value()->actor_params().begin(),
                                 a_or.value()->actor_params().end());
  EXPECT_NE(initial, after);
  EXPECT_EQ(a_or.value()->SerializeState(), b_or.value()->SerializeState());
}

TEST(TrainerTest, DdpgActorTrains) {
  const sim::World world = Room();
  TrainerConfig c = TinyConfig();
  c.actor = ActorKind::kDdpg;
  auto t_or = Trainer::Create(c, world);
  ASSERT_OK(t_or.status());
  RunSteps(*t_or.value(), 20);
  EXPECT_EQ(t_or.value()->ActorLayers().front().inputs, kCriticStateDim);
  EXPECT_EQ(t_or.value()->ActorLayers().back().outputs, kActionDim);
}

TEST(TrainerTest, DamagedStateIsDataLoss) {
  const sim::World world = Room();
  auto t_or = Trainer::Create(TinyConfig(), world);
  ASSERT_OK(t_or.status());
  RunSteps(*t_or.value(), 10);
  std::vector<std::uint8_t> state = t_or.value()->SerializeState();
  std::vector<std::uint8_t> flipped = state;
  flipped[flipped.size() / 2] ^= 0x40;
  EXPECT_STATUS(Trainer::Restore(flipped, "s.bin", world).status(), StatusCode::kDataLoss,
                "s.bin: checksum mismatch");
  const std::vector<std::uint8_t> cut(state.begin(), state.begin() + 20);
  EXPECT_STATUS(Trainer::Restore(cut, "s.bin", world).status(), StatusCode::kDataLoss, "s.bin");
  std::vector<std::uint8_t> junk(100, 0);
  EXPECT_STATUS(Trainer::Restore(junk, "s.bin", world).status(), StatusCode::kDataLoss,
                "not a training-state file");
}

TEST(TrainerConfigTest, RejectsBadFields) {
  TrainerConfig c = TinyConfig();
  c.batch = 100;  // above the replay capacity
  EXPECT_STATUS(c.Validate(), StatusCode::kInvalidArgument, "batch: 100");
  c = TinyConfig();
  c.episodes = {0, 0, 0, 0};
  EXPECT_STATUS(c.Validate(), StatusCode::kInvalidArgument, "no episodes");
  c = TinyConfig();
  c.san.hidden = {0};
  EXPECT_STATUS(c.Validate(), StatusCode::kInvalidArgument, "layer width 0");
}

}  // namespace
}  // namespace sddpg::trainer
