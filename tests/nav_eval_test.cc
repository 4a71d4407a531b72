// End to end: the reference checkpoint, compiled here, drives the simulated
// robot through nav-eval on the emulator and on the float backend.
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "sddpg/base/file_util.h"
#include "sddpg/compiler/compile.h"
#include "sddpg/formats/lnet.h"
#include "sddpg/formats/sddpg_checkpoint.h"
#include "sddpg/formats/traces.h"
#include "sddpg/nav/nav_controller.h"
#include "sddpg/runtime/controller.h"
#include "test_util.h"

namespace {

namespace fs = std::filesystem;
using sddpg::testing::ReferencePath;

std::string Slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

int RunNavEval(const std::string& args, const std::string& log) {
  const std::string cmd = std::string(NAV_EVAL_PATH) + " " + args + " >" + log + " 2>&1";
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

class NavEvalTest : public ::testing::Test {
 protected:
  void SetUp() override {
    world_ = ReferencePath("training_worlds.world");
    weights_ = ReferencePath("sddpg_bw_5_weights.p");
    bias_ = ReferencePath("sddpg_bw_5_bias.p");
    for (const auto& p : {world_, weights_, bias_}) {
      SDDPG_REQUIRE_REFERENCE(p);
    }
    dir_ = sddpg::testing::TestTempDir();
    const auto model = sddpg::formats::ReadSddpgCheckpoint(weights_, bias_);
    ASSERT_TRUE(model.ok()) << model.status().ToString();
    const auto compiled = sddpg::compiler::Compile(*model, {});
    ASSERT_TRUE(compiled.ok()) << compiled.status().ToString();
    lnet_ = dir_ + "/net.lnet";
    ASSERT_TRUE(sddpg::formats::WriteProgramFile(lnet_, compiled->program).ok());
  }
  std::string world_, weights_, bias_, dir_, lnet_;
};

TEST_F(NavEvalTest, EmulatorAndFloatDriveToGoals) {
  const std::string episodes = dir_ + "/episodes.csv";
  ASSERT_EQ(
      RunNavEval("--world " + world_ + " --generate env1 --count 4 --seed 3 --episodes " + episodes,
                 dir_ + "/gen.log"),
      0)
      << Slurp(dir_ + "/gen.log");
  const std::string ep_text = Slurp(episodes);
  EXPECT_EQ(ep_text.rfind("start_x,start_y,start_yaw,goal_x,goal_y\n8,8,", 0), 0u) << ep_text;
  // Straight-line start-goal distances: no route can reach the 0.5 m success
  // radius on a shorter path.
  std::vector<double> straight_line_m;
  {
    std::istringstream rows(ep_text);
    std::string row;
    std::getline(rows, row);
    while (std::getline(rows, row)) {
      double v[5];
      std::istringstream fields(row);
      for (double& x : v) {
        std::string field;
        std::getline(fields, field, ',');
        x = std::stod(field);
      }
      straight_line_m.push_back(std::hypot(v[3] - v[0], v[4] - v[1]));
    }
  }
  ASSERT_EQ(straight_line_m.size(), 4u);
  // The other spelling gives the same file.
  ASSERT_EQ(RunNavEval("--world " + world_ + " --generate-episodes 4 --env 1 --seed 3 --episodes " +
                           dir_ + "/episodes2.csv",
                       dir_ + "/gen2.log"),
            0);
  EXPECT_EQ(Slurp(dir_ + "/episodes2.csv"), ep_text);

  const std::string out = dir_ + "/emu";
  const std::string states = dir_ + "/states.csv";
  ASSERT_EQ(RunNavEval("--world " + world_ + " --episodes " + episodes + " --model " + lnet_ +
                           " --out " + out + " --seed 5 --record-states " + states,
                       dir_ + "/emu.log"),
            0)
      << Slurp(dir_ + "/emu.log");
  for (const char* f : {"episodes.csv", "summary.json", "routes.svg", "heatmap.svg"}) {
    EXPECT_TRUE(fs::exists(out + "/" + f)) << f;
  }
  // episodes.csv: header plus one well-formed row per episode.
  std::istringstream csv(Slurp(out + "/episodes.csv"));
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "episode,outcome,steps,path_m,time_s,energy_uj");
  int rows = 0, successes = 0;
  long total_steps = 0;
  while (std::getline(csv, line)) {
    std::istringstream fields(line);
    std::string episode, outcome, steps, path, time, energy;
    std::getline(fields, episode, ',');
    std::getline(fields, outcome, ',');
    std::getline(fields, steps, ',');
    std::getline(fields, path, ',');
    std::getline(fields, time, ',');
    std::getline(fields, energy, ',');
    EXPECT_EQ(std::stoi(episode), rows);
    EXPECT_TRUE(outcome == "success" || outcome == "collision" || outcome == "timeout") << line;
    EXPECT_GT(std::stoi(steps), 0);
    EXPECT_NEAR(std::stod(time), std::stoi(steps) * 0.1, 1e-9);
    EXPECT_GT(std::stod(path), 0);
    if (outcome == "success") {
      EXPECT_GE(std::stod(path), straight_line_m[rows] - 0.5) << line;
      // Nothing stands between start and goal in this room: a route longer
      // than 1.5 times the straight line is a detour, not driving to goal
      // (these four measure 0.89 to 1.02 times it).
      EXPECT_LE(std::stod(path), 1.5 * straight_line_m[rows]) << line;
    }
    EXPECT_GT(std::stod(energy), 0);  // modelled chip energy
    successes += outcome == "success";
    total_steps += std::stoi(steps);
    ++rows;
  }
  EXPECT_EQ(rows, 4);
  // docs/NAVIGATION.md: the published SAN on the emulator reached all 200
  // generated goals (50 in this environment), so any miss is a regression.
  EXPECT_EQ(successes, 4) << "the published SAN reaches every goal in the empty room";

  const auto summary = nlohmann::json::parse(Slurp(out + "/summary.json"));
  EXPECT_EQ(summary["success"].get<int>(), successes);
  EXPECT_EQ(summary["success"].get<int>() + summary["collision"].get<int>() +
                summary["timeout"].get<int>(),
            4);
  EXPECT_DOUBLE_EQ(summary["success_rate"].get<double>(), successes / 4.0);
  EXPECT_GT(summary["mean_path_m_success"].get<double>(), 0.4);
  EXPECT_GT(summary["energy_uj_per_inference"].get<double>(), 0);
  EXPECT_EQ(summary["inferences"].get<long>(), total_steps);
  EXPECT_NE(Slurp(out + "/routes.svg").find("<polyline"), std::string::npos);

  // Every inference's 24 probabilities, readable by loihi-emu's reader.
  const auto trace = sddpg::formats::ReadStatesCsv(states, 24);
  ASSERT_TRUE(trace.ok()) << trace.status().ToString();
  EXPECT_EQ(trace->num_rows(), total_steps);

  // Same seed, identical episodes.csv.
  ASSERT_EQ(RunNavEval("--world " + world_ + " --episodes " + episodes + " --model " + lnet_ +
                           " --out " + dir_ + "/emu2 --seed 5 -q",
                       dir_ + "/emu2.log"),
            0);
  EXPECT_EQ(Slurp(dir_ + "/emu2/episodes.csv"), Slurp(out + "/episodes.csv"));

  // The float model on the same episodes.
  ASSERT_EQ(RunNavEval("--world " + world_ + " --episodes " + episodes +
                           " --backend float --checkpoint " + weights_ + " " + bias_ + " --out " +
                           dir_ + "/float --seed 5",
                       dir_ + "/float.log"),
            0)
      << Slurp(dir_ + "/float.log");
  const auto fsum = nlohmann::json::parse(Slurp(dir_ + "/float/summary.json"));
  EXPECT_EQ(fsum["success"].get<int>(), 4);  // 200 of 200 documented
  EXPECT_TRUE(fsum["energy_uj_per_inference"].is_null());
  EXPECT_EQ(fsum["backend"], "float");

  // The deep DDPG actors on the same episodes: the paper's baseline in the
  // same closed loop (22-value state form, and 24 Poisson rates).
  for (const char* actor : {"ddpg.pt", "ddpg_poisson.pt"}) {
    const std::string ddpg_out = dir_ + "/" + actor;
    ASSERT_EQ(RunNavEval("--world " + world_ + " --episodes " + episodes +
                             " --backend ddpg --checkpoint " + ReferencePath(actor) + " --out " +
                             ddpg_out + " --seed 5",
                         dir_ + "/ddpg.log"),
              0)
        << Slurp(dir_ + "/ddpg.log");
    const auto dsum = nlohmann::json::parse(Slurp(ddpg_out + "/summary.json"));
    EXPECT_EQ(dsum["success"].get<int>(), 4) << actor;  // 200 of 200 documented
    EXPECT_EQ(dsum["backend"], "ddpg");
    EXPECT_TRUE(dsum["energy_uj_per_inference"].is_null());
  }
  // A spiking checkpoint is refused by the ddpg backend, and vice versa.
  EXPECT_EQ(
      RunNavEval("--world " + world_ + " --episodes " + episodes + " --backend ddpg --checkpoint " +
                     weights_ + " " + bias_ + " --out " + dir_ + "/wrong",
                 dir_ + "/wrong.log"),
      1);
  EXPECT_NE(Slurp(dir_ + "/wrong.log").find("holds a spiking actor"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir_ + "/wrong/summary.json"));
}

// nav-eval's energy is what loihi-emu reports as the total: the modelled
// chip energy plus the calibrated host's (docs/CONVERSION.md, README), here
// checked against a Controller of the same program, seeds and profile.
TEST(NavEnergyTest, EmulatorEnergyIsChipPlusCalibratedHost) {
  // 24 inputs (the observation) -> 2 outputs, output j reading input j.
  sddpg::ir::SanModel model;
  model.num_inputs = 24;
  sddpg::ir::SanLayer layer;
  std::vector<float> w(2 * 24, 0.0f);
  w[0] = 1.0f;
  w[24 + 1] = 1.0f;
  layer.dense = {"out", 24, 2, w, {0.0f, 0.0f}};
  model.layers = {layer};
  auto compiled = sddpg::compiler::Compile(model, {});
  ASSERT_TRUE(compiled.ok()) << compiled.status().ToString();
  sddpg::nav::BackendOptions options;  // davies2018, functional timing
  auto backend = sddpg::nav::MakeEmulatorBackend(compiled->program, options);
  ASSERT_TRUE(backend.ok()) << backend.status().ToString();
  ASSERT_TRUE((*backend)->Reseed(3).ok());
  sddpg::runtime::ControllerConfig config;
  config.seed = 3;
  config.noise_seed = 3 ^ 0x5eed5eed5eedull;
  config.decoder.action_noise = options.action_noise;
  config.timing = options.timing;
  ASSERT_EQ(config.energy_profile, options.energy_profile);
  auto controller = sddpg::runtime::Controller::Create(compiled->program, config);
  ASSERT_TRUE(controller.ok());
  std::vector<float> p(24, 0.1f);
  p[0] = 0.7f;
  for (int n = 0; n < 3; ++n) {
    sddpg::x86_host::WheelCommand command;
    double energy = 0;
    ASSERT_TRUE((*backend)->Act(p, &command, &energy).ok());
    sddpg::runtime::ActResult result;
    ASSERT_EQ(controller->Act(p, &result), sddpg::runtime::ControllerStatus::kOk);
    EXPECT_GT(result.host_energy_uj, 0.0);  // davies2018's host: 0.22 uJ per step
    EXPECT_DOUBLE_EQ(energy, result.chip_energy_uj + result.host_energy_uj) << n;
  }
}

TEST_F(NavEvalTest, BadInputsWriteNothing) {
  const std::string bad = dir_ + "/bad.csv";
  ASSERT_TRUE(sddpg::WriteFileAtomically(bad, std::string("start_x,start_y\n1,2\n")).ok());
  const std::string out = dir_ + "/out";
  EXPECT_NE(
      RunNavEval("--world " + world_ + " --episodes " + bad + " --model " + lnet_ + " --out " + out,
                 dir_ + "/bad.log"),
      0);
  const std::string log = Slurp(dir_ + "/bad.log");
  EXPECT_NE(log.find("nav-eval: error: " + bad + ":1: expected the header"), std::string::npos)
      << log;
  EXPECT_FALSE(fs::exists(out));
  // Float backend without a checkpoint.
  const std::string good = dir_ + "/good.csv";
  ASSERT_TRUE(sddpg::WriteFileAtomically(
                  good, std::string("start_x,start_y,start_yaw,goal_x,goal_y\n8,8,0,9,9\n"))
                  .ok());
  EXPECT_NE(
      RunNavEval("--world " + world_ + " --episodes " + good + " --backend float --out " + out,
                 dir_ + "/bad2.log"),
      0);
  EXPECT_NE(Slurp(dir_ + "/bad2.log").find("--checkpoint"), std::string::npos);
  EXPECT_FALSE(fs::exists(out));
  // A model file that is not a program.
  EXPECT_NE(
      RunNavEval("--world " + world_ + " --episodes " + good + " --model " + good + " --out " + out,
                 dir_ + "/bad3.log"),
      0);
  EXPECT_NE(Slurp(dir_ + "/bad3.log").find("nav-eval: error: " + good), std::string::npos)
      << Slurp(dir_ + "/bad3.log");
  EXPECT_FALSE(fs::exists(out));
  // An unknown environment.
  EXPECT_NE(RunNavEval("--world " + world_ + " --generate env9", dir_ + "/bad4.log"), 0);
  EXPECT_NE(Slurp(dir_ + "/bad4.log").find("unknown environment \"env9\""), std::string::npos);
}

}  // namespace

namespace {

// --velocity-lag: the achieved speeds follow the command through a first-order
// lag (the arithmetic is tested in nav_robot_test). Through the CLI: the
// option reaches the simulator (other routes on the same episodes and seed,
// recorded in the summary), the SAN still reaches every goal of the empty room
// with a 0.3 s lag (three control steps), and a negative lag is refused.
TEST_F(NavEvalTest, VelocityLagChangesTheRoutesAndIsRecorded) {
  const std::string episodes = dir_ + "/episodes.csv";
  ASSERT_EQ(
      RunNavEval("--world " + world_ + " --generate env1 --count 4 --seed 3 --episodes " + episodes,
                 dir_ + "/gen.log"),
      0);
  const std::string run = "--world " + world_ + " --episodes " + episodes + " --model " + lnet_ +
                          " --seed 5 -q --out " + dir_;
  ASSERT_EQ(RunNavEval(run + "/none", dir_ + "/none.log"), 0) << Slurp(dir_ + "/none.log");
  ASSERT_EQ(RunNavEval(run + "/lag --velocity-lag 0.3", dir_ + "/lag.log"), 0)
      << Slurp(dir_ + "/lag.log");
  const auto none = nlohmann::json::parse(Slurp(dir_ + "/none/summary.json"));
  const auto lag = nlohmann::json::parse(Slurp(dir_ + "/lag/summary.json"));
  EXPECT_DOUBLE_EQ(none["velocity_lag_s"].get<double>(), 0.0);
  EXPECT_DOUBLE_EQ(lag["velocity_lag_s"].get<double>(), 0.3);
  EXPECT_NE(Slurp(dir_ + "/lag/episodes.csv"), Slurp(dir_ + "/none/episodes.csv"));
  EXPECT_EQ(lag["success"].get<int>(), 4);

  EXPECT_NE(RunNavEval(run + "/bad --velocity-lag -1", dir_ + "/bad.log"), 0);
  EXPECT_NE(Slurp(dir_ + "/bad.log").find("--velocity-lag"), std::string::npos)
      << Slurp(dir_ + "/bad.log");
  EXPECT_FALSE(fs::exists(dir_ + "/bad/summary.json"));
}

}  // namespace
