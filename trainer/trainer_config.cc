// The trainer's configuration: validation of every field, the actor kind's
// names, and the JSON form a training-state file carries.
#include "sddpg/trainer/trainer_config.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "config_json.h"
#include "sddpg/sim/episodes.h"

namespace sddpg::trainer {
namespace {

constexpr int kMaxReplayCapacity = 10000000;
constexpr int kMaxLayerWidth = 8192;

template <typename T, std::size_t N>
nlohmann::json ArrayJson(const std::array<T, N>& a) {
  return nlohmann::json(std::vector<T>(a.begin(), a.end()));
}

nlohmann::json ConfigToJson(const TrainerConfig& c) {
  nlohmann::json j;
  j["actor"] = ActorKindName(c.actor);
  j["san_hidden"] = c.san.hidden;
  j["san_timesteps"] = c.san.timesteps;
  j["ddpg_hidden"] = c.ddpg.hidden;
  j["critic_hidden"] = c.critic.hidden;
  j["batch"] = c.batch;
  j["replay_capacity"] = c.replay_capacity;
  j["warmup_transitions"] = c.warmup_transitions;
  j["gamma"] = c.gamma;
  j["tau"] = c.tau;
  j["actor_lr"] = c.actor_lr;
  j["critic_lr"] = c.critic_lr;
  j["episodes"] = ArrayJson(c.episodes);
  j["step_cap_start"] = ArrayJson(c.step_cap_start);
  j["step_cap_increment"] = ArrayJson(c.step_cap_increment);
  j["step_cap_max"] = c.step_cap_max;
  j["epsilon_start"] = ArrayJson(c.epsilon_start);
  j["epsilon_decay"] = ArrayJson(c.epsilon_decay);
  j["epsilon_end"] = c.epsilon_end;
  j["seed"] = c.seed;
  j["lidar_noise_sd_m"] = c.lidar_noise_sd_m;
  j["reward"] = {{"goal_distance_m", c.reward.goal_distance_m},
                 {"obstacle_distance_m", c.reward.obstacle_distance_m},
                 {"goal_reward", c.reward.goal_reward},
                 {"collision_reward", c.reward.collision_reward},
                 {"progress_gain", c.reward.progress_gain}};
  return j;
}

template <typename T, std::size_t N>
void ReadArray(const nlohmann::json& j, std::array<T, N>* out) {
  const std::vector<T> v = j.get<std::vector<T>>();
  if (v.size() != N) throw nlohmann::json::other_error::create(501, "array length", nullptr);
  std::copy(v.begin(), v.end(), out->begin());
}

Status CheckLayers(const std::vector<int>& widths, const char* what) {
  if (widths.empty() || widths.size() > 8) {
    return InvalidArgumentError(std::string(what) + ": 1 to 8 hidden layers expected, got " +
                                std::to_string(widths.size()));
  }
  for (int w : widths) {
    if (w < 1 || w > kMaxLayerWidth) {
      return InvalidArgumentError(std::string(what) + ": layer width " + std::to_string(w) +
                                  " outside [1, " + std::to_string(kMaxLayerWidth) + "]");
    }
  }
  return OkStatus();
}

}  // namespace

std::string ConfigToJsonText(const TrainerConfig& c) { return ConfigToJson(c).dump(); }

StatusOr<TrainerConfig> ConfigFromJson(const std::string& text, const std::string& source) {
  TrainerConfig c;
  try {
    const nlohmann::json j = nlohmann::json::parse(text);
    ASSIGN_OR_RETURN(c.actor, ParseActorKind(j.at("actor").get<std::string>()));
    c.san.hidden = j.at("san_hidden").get<std::vector<int>>();
    c.san.timesteps = j.at("san_timesteps").get<int>();
    c.ddpg.hidden = j.at("ddpg_hidden").get<std::vector<int>>();
    c.critic.hidden = j.at("critic_hidden").get<int>();
    c.batch = j.at("batch").get<int>();
    c.replay_capacity = j.at("replay_capacity").get<int>();
    c.warmup_transitions = j.at("warmup_transitions").get<int>();
    c.gamma = j.at("gamma").get<float>();
    c.tau = j.at("tau").get<float>();
    c.actor_lr = j.at("actor_lr").get<float>();
    c.critic_lr = j.at("critic_lr").get<float>();
    ReadArray(j.at("episodes"), &c.episodes);
    ReadArray(j.at("step_cap_start"), &c.step_cap_start);
    ReadArray(j.at("step_cap_increment"), &c.step_cap_increment);
    c.step_cap_max = j.at("step_cap_max").get<int>();
    ReadArray(j.at("epsilon_start"), &c.epsilon_start);
    ReadArray(j.at("epsilon_decay"), &c.epsilon_decay);
    c.epsilon_end = j.at("epsilon_end").get<float>();
    c.seed = j.at("seed").get<std::uint64_t>();
    c.lidar_noise_sd_m = j.at("lidar_noise_sd_m").get<double>();
    const nlohmann::json& r = j.at("reward");
    c.reward.goal_distance_m = r.at("goal_distance_m").get<double>();
    c.reward.obstacle_distance_m = r.at("obstacle_distance_m").get<double>();
    c.reward.goal_reward = r.at("goal_reward").get<double>();
    c.reward.collision_reward = r.at("collision_reward").get<double>();
    c.reward.progress_gain = r.at("progress_gain").get<double>();
  } catch (const nlohmann::json::exception& e) {
    return DataLossError(source + ": training configuration: " + e.what());
  }
  RETURN_IF_ERROR(c.Validate().WithContext(source + ": training configuration"));
  return c;
}

std::string_view ActorKindName(ActorKind kind) { return kind == ActorKind::kSan ? "san" : "ddpg"; }

StatusOr<ActorKind> ParseActorKind(std::string_view name) {
  if (name == "san") return ActorKind::kSan;
  if (name == "ddpg") return ActorKind::kDdpg;
  return InvalidArgumentError("actor: unknown kind \"" + std::string(name) +
                              "\" (expected san or ddpg)");
}

Status TrainerConfig::Validate() const {
  RETURN_IF_ERROR(CheckLayers(san.hidden, "san hidden layers"));
  RETURN_IF_ERROR(CheckLayers(ddpg.hidden, "ddpg hidden layers"));
  if (san.timesteps < 1 || san.timesteps > 1000) {
    return InvalidArgumentError("timesteps: " + std::to_string(san.timesteps) +
                                " outside [1, 1000]");
  }
  if (critic.hidden < 1 || critic.hidden > kMaxLayerWidth) {
    return InvalidArgumentError("critic hidden: " + std::to_string(critic.hidden) +
                                " outside [1, 8192]");
  }
  if (replay_capacity < 1 || replay_capacity > kMaxReplayCapacity) {
    return InvalidArgumentError("replay capacity: " + std::to_string(replay_capacity) +
                                " outside [1, 10000000]");
  }
  if (batch < 1 || batch > replay_capacity) {
    return InvalidArgumentError("batch: " + std::to_string(batch) +
                                " outside [1, replay capacity]");
  }
  if (warmup_transitions < batch || warmup_transitions > replay_capacity) {
    return InvalidArgumentError("warmup transitions: " + std::to_string(warmup_transitions) +
                                " outside [batch, replay capacity]");
  }
  auto in = [](double v, double lo, double hi) { return std::isfinite(v) && v >= lo && v <= hi; };
  if (!in(gamma, 0, 1)) return InvalidArgumentError("gamma: expected a value in [0, 1]");
  if (!in(tau, 0, 1)) return InvalidArgumentError("tau: expected a value in [0, 1]");
  if (!in(actor_lr, 0, 1) || !in(critic_lr, 0, 1)) {
    return InvalidArgumentError("learning rates: expected values in [0, 1]");
  }
  int total = 0;
  for (int e = 0; e < kEnvironments; ++e) {
    const std::string env = "env " + std::to_string(e + 1);
    if (episodes[e] < 0 || episodes[e] > sim::kMaxEpisodes) {
      return InvalidArgumentError("episodes of " + env + ": " + std::to_string(episodes[e]) +
                                  " outside [0, " + std::to_string(sim::kMaxEpisodes) + "]");
    }
    total += episodes[e];
    if (step_cap_start[e] < 1 || step_cap_increment[e] < 0 || step_cap_start[e] > 1000000) {
      return InvalidArgumentError("step cap of " + env + ": start must be >= 1, increment >= 0");
    }
    if (!in(epsilon_start[e], 0, 1) || !in(epsilon_decay[e], 0, 1)) {
      return InvalidArgumentError("epsilon of " + env + ": start and decay must be in [0, 1]");
    }
  }
  if (total < 1) return InvalidArgumentError("episodes: the curriculum has no episodes");
  if (total > sim::kMaxEpisodes) return InvalidArgumentError("episodes: more than 1000000");
  if (step_cap_max < 1 || step_cap_max > 1000000) {
    return InvalidArgumentError("step cap max: expected 1..1000000");
  }
  if (!in(epsilon_end, 0, 1)) return InvalidArgumentError("epsilon end: expected [0, 1]");
  if (!in(lidar_noise_sd_m, 0, 1)) return InvalidArgumentError("lidar noise: expected [0, 1] m");
  return OkStatus();
}

}  // namespace sddpg::trainer
