// sddpg-train: SDDPG co-learning of a spiking actor (or the DDPG baseline
// actor) with a deep critic on the navigation simulator's training world
// (SDDPG.md 5). See docs/TRAINING.md.
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "sddpg/base/file_util.h"
#include "sddpg/formats/pickle_writer.h"
#include "sddpg/sim/world.h"
#include "sddpg/trainer/trainer.h"

namespace {

using sddpg::Status;
using sddpg::StatusOr;
namespace trainer = sddpg::trainer;

std::atomic<bool> g_stop{false};
extern "C" void OnSignal(int) { g_stop.store(true); }

struct Args {
  std::string world;
  std::string out;
  std::string actor = "san";
  int timesteps = 5;
  std::vector<int> hidden = {256, 256, 256};
  int critic_hidden = 512;
  int batch = 256;
  int replay = 100000;
  int warmup = 0;  // 0 = batch
  float actor_lr = 1e-5f;
  float critic_lr = 1e-4f;
  float gamma = 0.99f;
  float tau = 0.01f;
  std::vector<int> episodes = {100, 200, 300, 400};
  std::vector<float> epsilon_start = {0.9f, 0.6f, 0.6f, 0.6f};
  std::vector<float> epsilon_decay = {0.999f, 0.9999f, 0.9999f, 0.9999f};
  float epsilon_end = 0.1f;
  std::vector<int> step_cap_start = {200, 300, 400, 500};
  std::vector<int> step_cap_increment = {1, 2, 3, 4};
  int step_cap_max = 1000;
  std::uint64_t seed = 1;
  int threads = 1;
  int checkpoint_every = 25;
  std::int64_t stop_after_steps = 0;
  bool resume = false;
  int benchmark_steps = 0;
  bool quiet = false;
  std::string command_line;
};

template <typename T>
Status CopyFour(const std::vector<T>& v, const char* flag, std::array<T, 4>* out) {
  if (v.size() != 4) {
    return sddpg::InvalidArgumentError(std::string(flag) + ": 4 values (env 1..4) expected, got " +
                                       std::to_string(v.size()));
  }
  std::copy(v.begin(), v.end(), out->begin());
  return sddpg::OkStatus();
}

StatusOr<trainer::TrainerConfig> ConfigFromArgs(const Args& a) {
  trainer::TrainerConfig c;
  ASSIGN_OR_RETURN(c.actor, trainer::ParseActorKind(a.actor));
  c.san.timesteps = a.timesteps;
  c.san.hidden = a.hidden;
  c.ddpg.hidden = a.hidden;
  c.critic.hidden = a.critic_hidden;
  c.batch = a.batch;
  c.replay_capacity = a.replay;
  c.warmup_transitions = a.warmup > 0 ? a.warmup : a.batch;
  c.actor_lr = a.actor_lr;
  c.critic_lr = a.critic_lr;
  c.gamma = a.gamma;
  c.tau = a.tau;
  RETURN_IF_ERROR(CopyFour(a.episodes, "--episodes", &c.episodes));
  RETURN_IF_ERROR(CopyFour(a.epsilon_start, "--epsilon-start", &c.epsilon_start));
  RETURN_IF_ERROR(CopyFour(a.epsilon_decay, "--epsilon-decay", &c.epsilon_decay));
  RETURN_IF_ERROR(CopyFour(a.step_cap_start, "--step-cap-start", &c.step_cap_start));
  RETURN_IF_ERROR(CopyFour(a.step_cap_increment, "--step-cap-increment", &c.step_cap_increment));
  c.epsilon_end = a.epsilon_end;
  c.step_cap_max = a.step_cap_max;
  c.seed = a.seed;
  RETURN_IF_ERROR(c.Validate());
  return c;
}

std::filesystem::path Path(const Args& a, const std::string& name) {
  return std::filesystem::path(a.out) / name;
}

Status WriteCheckpoint(const Args& args, const trainer::Trainer& t) {
  const std::vector<sddpg::ir::DenseLayer> actor = t.ActorLayers();
  RETURN_IF_ERROR(sddpg::formats::WriteSddpgCheckpoint(
      actor, Path(args, "actor_weights.p").string(), Path(args, "actor_bias.p").string()));
  const std::string snapshot = "snapshots/ep" + std::to_string(t.episode());
  RETURN_IF_ERROR(sddpg::formats::WriteSddpgCheckpoint(actor,
                                                       Path(args, snapshot + "_weights.p").string(),
                                                       Path(args, snapshot + "_bias.p").string()));
  RETURN_IF_ERROR(sddpg::formats::WriteSddpgCheckpoint(t.CriticLayers(),
                                                       Path(args, "critic_weights.p").string(),
                                                       Path(args, "critic_bias.p").string()));
  RETURN_IF_ERROR(sddpg::WriteFileAtomically(Path(args, "learning_curve.csv").string(),
                                             trainer::FormatCurveCsv(t.curve())));
  // The state last, so that a state file never refers to a newer curve.
  return sddpg::WriteFileAtomically(Path(args, "train_state.bin").string(), t.SerializeState());
}

void PrintEpisode(const trainer::Trainer& t, double steps_per_s) {
  const trainer::CurveRow& r = t.curve().back();
  int window = 0, success = 0;
  for (auto it = t.curve().rbegin(); it != t.curve().rend() && window < 50; ++it, ++window) {
    if (it->env != r.env) break;
    success += it->outcome == trainer::StepOutcome::kSuccess;
  }
  std::fprintf(stderr,
               "ep %d/%d env %d  %-9s steps %4d  total %lld  reward %8.2f  success(last %d in env) "
               "%.2f  eps %.3f  critic %.4g  actor %.4g  %.0f steps/s\n",
               r.episode + 1, t.total_episodes(), r.env,
               std::string(trainer::CurveOutcomeName(r.outcome)).c_str(), r.steps,
               static_cast<long long>(r.total_steps), r.reward, window,
               window > 0 ? static_cast<double>(success) / window : 0.0, r.epsilon, r.critic_loss,
               r.actor_loss, steps_per_s);
}

Status Benchmark(const Args& args, trainer::Trainer& t) {
  // Fill the buffer to the first update, then time whole training steps
  // (act + simulate + one minibatch update).
  while (t.replay().size() < t.config().warmup_transitions && !t.finished()) {
    RETURN_IF_ERROR(t.Step());
  }
  for (int i = 0; i < 3 && !t.finished(); ++i) RETURN_IF_ERROR(t.Step());
  const auto t0 = std::chrono::steady_clock::now();
  int steps = 0;
  for (; steps < args.benchmark_steps && !t.finished(); ++steps) RETURN_IF_ERROR(t.Step());
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const auto u0 = std::chrono::steady_clock::now();
  for (int i = 0; i < std::max(1, steps / 2); ++i) t.Update();
  const double us = std::chrono::duration<double>(std::chrono::steady_clock::now() - u0).count() /
                    std::max(1, steps / 2);
  std::printf(
      "benchmark: actor %s T %d hidden %s critic %d batch %d threads %d: %.2f ms per training "
      "step (%d steps), %.2f ms per update alone\n",
      args.actor.c_str(), t.config().san.timesteps,
      [&] {
        std::string h;
        for (int w : t.config().san.hidden) h += (h.empty() ? "" : ",") + std::to_string(w);
        return h;
      }()
          .c_str(),
      t.config().critic.hidden, t.config().batch, args.threads, 1e3 * s / std::max(1, steps), steps,
      1e3 * us);
  return sddpg::OkStatus();
}

Status Run(const Args& args) {
  if (args.threads < 1 || args.threads > 256) {
    return sddpg::InvalidArgumentError("--threads: expected 1..256");
  }
  Eigen::setNbThreads(args.threads);
  ASSIGN_OR_RETURN(const sddpg::sim::World world, sddpg::sim::ReadWorldFile(args.world));
  std::unique_ptr<trainer::Trainer> t;
  const std::string state_path = Path(args, "train_state.bin").string();
  if (args.resume) {
    ASSIGN_OR_RETURN(const std::vector<std::uint8_t> bytes, sddpg::ReadFileBytes(state_path));
    ASSIGN_OR_RETURN(t, trainer::Trainer::Restore(bytes, state_path, world));
    if (!args.quiet) {
      std::fprintf(stderr, "sddpg-train: resumed %s at step %lld, episode %d\n", state_path.c_str(),
                   static_cast<long long>(t->global_step()), t->episode());
    }
  } else {
    ASSIGN_OR_RETURN(const trainer::TrainerConfig config, ConfigFromArgs(args));
    ASSIGN_OR_RETURN(t, trainer::Trainer::Create(config, world));
  }
  if (args.benchmark_steps > 0) return Benchmark(args, *t);

  std::error_code ec;
  std::filesystem::create_directories(Path(args, "snapshots"), ec);
  if (ec) {
    return sddpg::InvalidArgumentError("--out " + args.out + ": cannot create directory (" +
                                       ec.message() + ")");
  }
  if (!args.resume) {
    nlohmann::ordered_json j;
    j["command"] = args.command_line;
    j["world"] = args.world;
    RETURN_IF_ERROR(
        sddpg::WriteFileAtomically(Path(args, "command.json").string(), j.dump(2) + "\n"));
  }
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  auto last = std::chrono::steady_clock::now();
  std::int64_t last_step = t->global_step();
  int since_checkpoint = 0;
  while (!t->finished()) {
    if (g_stop.load()) {
      RETURN_IF_ERROR(WriteCheckpoint(args, *t));
      std::fprintf(stderr,
                   "sddpg-train: interrupted at step %lld (episode %d); state saved to %s, "
                   "continue with --resume\n",
                   static_cast<long long>(t->global_step()), t->episode(), state_path.c_str());
      return sddpg::OkStatus();
    }
    if (args.stop_after_steps > 0 && t->global_step() >= args.stop_after_steps) {
      RETURN_IF_ERROR(WriteCheckpoint(args, *t));
      if (!args.quiet) {
        std::fprintf(stderr, "sddpg-train: stopped after step %lld as asked; state saved\n",
                     static_cast<long long>(t->global_step()));
      }
      return sddpg::OkStatus();
    }
    const int episode = t->episode();
    RETURN_IF_ERROR(t->Step());
    if (t->episode() != episode) {
      const auto now = std::chrono::steady_clock::now();
      const double dt = std::chrono::duration<double>(now - last).count();
      if (!args.quiet) PrintEpisode(*t, dt > 0 ? (t->global_step() - last_step) / dt : 0);
      last = now;
      last_step = t->global_step();
      if (++since_checkpoint >= args.checkpoint_every) {
        RETURN_IF_ERROR(WriteCheckpoint(args, *t));
        since_checkpoint = 0;
      }
    }
  }
  RETURN_IF_ERROR(WriteCheckpoint(args, *t));
  if (!args.quiet) {
    std::fprintf(stderr, "sddpg-train: finished %d episodes, %lld steps; actor in %s\n",
                 t->total_episodes(), static_cast<long long>(t->global_step()),
                 Path(args, "actor_weights.p").string().c_str());
  }
  return sddpg::OkStatus();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "sddpg-train: trains the spiking actor network (SAN) of SDDPG, or the plain DDPG actor, "
      "with\n"
      "a deep critic (DDPG co-learning, extended STBP for the SAN) on the 2-D simulator of the\n"
      "SDDPG training world, through the curriculum of its four environments. Writes the actor\n"
      "as SDDPG pickles (actor_weights.p, actor_bias.p), the learning curve, and a training-state\n"
      "file from which --resume continues exactly."};
  app.set_version_flag("--version", "sddpg-train 0.1.0");
  Args a;
  app.add_option("--world", a.world, "Gazebo SDF training world (training_worlds.world)")
      ->check(CLI::ExistingFile);
  app.add_option("--out", a.out, "Output directory")->required();
  app.add_option("--actor", a.actor, "san (spiking) or ddpg (ReLU/sigmoid baseline)")
      ->check(CLI::IsMember({"san", "ddpg"}))
      ->capture_default_str();
  app.add_option("--timesteps,-T", a.timesteps, "SAN timesteps per inference")
      ->capture_default_str();
  app.add_option("--hidden", a.hidden, "Actor hidden layer widths")
      ->delimiter(',')
      ->capture_default_str();
  app.add_option("--critic-hidden", a.critic_hidden, "Critic layer width")->capture_default_str();
  app.add_option("--batch", a.batch, "Minibatch size")->capture_default_str();
  app.add_option("--replay", a.replay, "Replay buffer capacity")->capture_default_str();
  app.add_option("--warmup", a.warmup, "Transitions before the first update (default: batch)");
  app.add_option("--actor-lr", a.actor_lr, "Adam learning rate of the actor")
      ->capture_default_str();
  app.add_option("--critic-lr", a.critic_lr, "Adam learning rate of the critic")
      ->capture_default_str();
  app.add_option("--gamma", a.gamma, "Discount")->capture_default_str();
  app.add_option("--tau", a.tau, "Soft target update rate (every step)")->capture_default_str();
  app.add_option("--episodes", a.episodes, "Curriculum: episodes in env 1,2,3,4")
      ->delimiter(',')
      ->capture_default_str();
  app.add_option("--epsilon-start", a.epsilon_start, "Exploration eps at the start of env 1..4")
      ->delimiter(',')
      ->capture_default_str();
  app.add_option("--epsilon-decay", a.epsilon_decay, "Per-step eps factor in env 1..4")
      ->delimiter(',')
      ->capture_default_str();
  app.add_option("--epsilon-end", a.epsilon_end, "Floor of eps")->capture_default_str();
  app.add_option("--step-cap-start", a.step_cap_start, "Episode step cap at the start of env 1..4")
      ->delimiter(',')
      ->capture_default_str();
  app.add_option("--step-cap-increment", a.step_cap_increment,
                 "Step cap growth per episode in env 1..4")
      ->delimiter(',')
      ->capture_default_str();
  app.add_option("--step-cap-max", a.step_cap_max, "Largest episode step cap")
      ->capture_default_str();
  app.add_option("--seed", a.seed, "Seed of the whole run")->capture_default_str();
  app.add_option("--threads", a.threads, "Threads for the matrix products")->capture_default_str();
  app.add_option("--checkpoint-every", a.checkpoint_every, "Episodes between checkpoints")
      ->check(CLI::Range(1, 1000000))
      ->capture_default_str();
  app.add_option("--stop-after-steps", a.stop_after_steps,
                 "Save the state and stop once this many steps are done (0 = run to the end)");
  app.add_flag("--resume", a.resume,
               "Continue from OUT/train_state.bin (its stored configuration is used)");
  app.add_option("--benchmark-steps", a.benchmark_steps,
                 "Time this many training steps after the warm-up and print ms per step; "
                 "writes nothing");
  app.add_flag("-q,--quiet", a.quiet, "Print nothing but errors");
  try {
    app.parse(argc, argv);
    if (a.world.empty()) throw CLI::RequiredError("--world");
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  std::ostringstream cmd;
  for (int i = 0; i < argc; ++i) cmd << (i ? " " : "") << argv[i];
  a.command_line = cmd.str();
  const Status status = Run(a);
  if (!status.ok()) {
    std::cerr << "sddpg-train: error: " << status.message() << "\n";
    return 1;
  }
  return 0;
}
