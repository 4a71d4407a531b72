#include "sddpg/trainer/trainer.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include <nlohmann/json.hpp>

namespace sddpg::trainer {
namespace {

constexpr char kStateMagic[8] = {'S', 'D', 'D', 'P', 'G', 'T', 'R', 'S'};
constexpr std::uint32_t kStateVersion = 1;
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

std::uint64_t Fnv1a(std::span<const std::uint8_t> bytes) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (std::uint8_t b : bytes) {
    h ^= b;
    h *= 0x100000001b3ull;
  }
  return h;
}

class StateWriter {
 public:
  template <typename T>
  void Put(T value) {
    static_assert(std::is_trivially_copyable_v<T>);
    const auto* p = reinterpret_cast<const std::uint8_t*>(&value);
    out_.insert(out_.end(), p, p + sizeof(T));
  }
  void PutBytes(const void* data, std::size_t n) {
    const auto* p = static_cast<const std::uint8_t*>(data);
    out_.insert(out_.end(), p, p + n);
  }
  void PutFloats(std::span<const float> v) {
    Put<std::uint64_t>(v.size());
    PutBytes(v.data(), v.size() * sizeof(float));
  }
  std::vector<std::uint8_t>& bytes() { return out_; }

 private:
  std::vector<std::uint8_t> out_;
};

class StateReader {
 public:
  StateReader(std::span<const std::uint8_t> bytes, const std::string& source)
      : bytes_(bytes), source_(source) {}
  template <typename T>
  Status Get(const char* field, T* value) {
    if (bytes_.size() - pos_ < sizeof(T)) return Truncated(field);
    std::memcpy(value, bytes_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return OkStatus();
  }
  // A float vector whose length must be `expected`.
  Status GetFloats(const char* field, std::size_t expected, std::vector<float>* out) {
    std::uint64_t n = 0;
    RETURN_IF_ERROR(Get(field, &n));
    if (n != expected) {
      return DataLossError(source_ + ": " + field + ": " + std::to_string(n) +
                           " values, expected " + std::to_string(expected));
    }
    if ((bytes_.size() - pos_) / sizeof(float) < n) return Truncated(field);
    out->resize(n);
    if (n > 0) std::memcpy(out->data(), bytes_.data() + pos_, n * sizeof(float));
    pos_ += n * sizeof(float);
    return OkStatus();
  }
  Status GetString(const char* field, std::size_t max, std::string* out) {
    std::uint64_t n = 0;
    RETURN_IF_ERROR(Get(field, &n));
    if (n > max || bytes_.size() - pos_ < n) return Truncated(field);
    out->assign(reinterpret_cast<const char*>(bytes_.data() + pos_), n);
    pos_ += n;
    return OkStatus();
  }
  std::size_t position() const { return pos_; }

 private:
  Status Truncated(const char* field) const {
    return DataLossError(source_ + ": truncated at byte " + std::to_string(pos_) + " reading " +
                         field);
  }
  std::span<const std::uint8_t> bytes_;
  std::string source_;
  std::size_t pos_ = 0;
};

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

std::string_view ActorKindName(ActorKind kind) { return kind == ActorKind::kSan ? "san" : "ddpg"; }

StatusOr<ActorKind> ParseActorKind(std::string_view name) {
  if (name == "san") return ActorKind::kSan;
  if (name == "ddpg") return ActorKind::kDdpg;
  return InvalidArgumentError("actor: unknown kind \"" + std::string(name) +
                              "\" (expected san or ddpg)");
}

std::uint64_t StepSeed(std::uint64_t seed, std::int64_t step, RandomStream stream) {
  // SplitMix64's finaliser over (seed, stream, step).
  std::uint64_t z = seed * 0x9e3779b97f4a7c15ull ^
                    (static_cast<std::uint64_t>(stream) * 0xd1b54a32d192ed03ull) ^
                    static_cast<std::uint64_t>(step) * 0x94d049bb133111ebull;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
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

std::string_view CurveOutcomeName(StepOutcome outcome) {
  switch (outcome) {
    case StepOutcome::kSuccess:
      return "success";
    case StepOutcome::kCollision:
      return "collision";
    case StepOutcome::kRunning:
      return "timeout";
  }
  return "unknown";
}

std::string FormatCurveCsv(const std::vector<CurveRow>& rows) {
  std::string out = "episode,env,steps,total_steps,reward,outcome,actor_loss,critic_loss,epsilon\n";
  char buf[256];
  for (const CurveRow& r : rows) {
    std::snprintf(buf, sizeof buf, "%d,%d,%d,%lld,%.4f,%s,%.6g,%.6g,%.4f\n", r.episode, r.env,
                  r.steps, static_cast<long long>(r.total_steps), r.reward,
                  std::string(CurveOutcomeName(r.outcome)).c_str(), r.actor_loss, r.critic_loss,
                  r.epsilon);
    out += buf;
  }
  return out;
}

// ---------------------------------------------------------------- ReplayBuffer

ReplayBuffer::ReplayBuffer(int capacity) : capacity_(capacity) {
  const std::size_t n = static_cast<std::size_t>(capacity);
  state_.resize(n * kCriticStateDim);
  probabilities_.resize(n * sim::kNetworkInputs);
  action_.resize(n * kActionDim);
  reward_.resize(n);
  next_state_.resize(n * kCriticStateDim);
  next_probabilities_.resize(n * sim::kNetworkInputs);
  terminal_.resize(n);
}

void ReplayBuffer::Add(const std::array<float, kCriticStateDim>& state,
                       const std::array<float, sim::kNetworkInputs>& probabilities,
                       const std::array<float, kActionDim>& action, float reward,
                       const std::array<float, kCriticStateDim>& next_state,
                       const std::array<float, sim::kNetworkInputs>& next_probabilities,
                       bool terminal) {
  const std::size_t i = static_cast<std::size_t>(head_);
  std::copy(state.begin(), state.end(), state_.begin() + i * kCriticStateDim);
  std::copy(probabilities.begin(), probabilities.end(),
            probabilities_.begin() + i * sim::kNetworkInputs);
  std::copy(action.begin(), action.end(), action_.begin() + i * kActionDim);
  reward_[i] = reward;
  std::copy(next_state.begin(), next_state.end(), next_state_.begin() + i * kCriticStateDim);
  std::copy(next_probabilities.begin(), next_probabilities.end(),
            next_probabilities_.begin() + i * sim::kNetworkInputs);
  terminal_[i] = terminal ? 1.0f : 0.0f;
  head_ = (head_ + 1) % capacity_;
  size_ = std::min(size_ + 1, capacity_);
}

// ---------------------------------------------------------------- Trainer

namespace {
SanConfig SanWithIo(SanConfig c) {
  c.inputs = sim::kNetworkInputs;
  c.outputs = kActionDim;
  return c;
}
DdpgActorConfig DdpgWithIo(DdpgActorConfig c) {
  c.inputs = kCriticStateDim;
  c.outputs = kActionDim;
  return c;
}
CriticConfig CriticWithIo(CriticConfig c) {
  c.state_dim = kCriticStateDim;
  c.action_dim = kActionDim;
  return c;
}
sim::SimConfig SimWithNoise(double noise) {
  sim::SimConfig s;
  s.lidar.noise_sd_m = noise;
  return s;
}
}  // namespace

Trainer::Trainer(const TrainerConfig& config, const sim::World& world)
    : config_(config),
      env_(world, SimWithNoise(config.lidar_noise_sd_m), config.reward),
      replay_(config.replay_capacity),
      critic_(CriticWithIo(config.critic)),
      target_critic_(CriticWithIo(config.critic)),
      actor_adam_({config.actor_lr}, 0),
      critic_adam_({config.critic_lr}, critic_.params().size()) {
  config_.san = SanWithIo(config.san);
  config_.ddpg = DdpgWithIo(config.ddpg);
  config_.critic = CriticWithIo(config.critic);
  if (config_.actor == ActorKind::kSan) {
    san_ = std::make_unique<SanActor>(config_.san);
    target_san_ = std::make_unique<SanActor>(config_.san);
    acting_san_ = std::make_unique<SanActor>(config_.san);
  } else {
    ddpg_ = std::make_unique<DdpgActor>(config_.ddpg);
    target_ddpg_ = std::make_unique<DdpgActor>(config_.ddpg);
    acting_ddpg_ = std::make_unique<DdpgActor>(config_.ddpg);
  }
  actor_adam_ = Adam({config.actor_lr}, actor_params().size());
}

std::span<const float> Trainer::actor_params() const {
  return san_ ? std::span<const float>(san_->params()) : std::span<const float>(ddpg_->params());
}
std::vector<float>& Trainer::actor_params_mut() { return san_ ? san_->params() : ddpg_->params(); }
std::vector<float>& Trainer::target_actor_params() {
  return target_san_ ? target_san_->params() : target_ddpg_->params();
}

StatusOr<std::unique_ptr<Trainer>> Trainer::Create(const TrainerConfig& config,
                                                   const sim::World& world) {
  RETURN_IF_ERROR(config.Validate());
  std::unique_ptr<Trainer> t(new Trainer(config, world));
  Xoshiro256 init(sim::EpisodeSeed(config.seed, 0x1417));
  const ParameterLayout& actor_layout = t->san_ ? t->san_->layout() : t->ddpg_->layout();
  InitializeLikeTorchLinear(actor_layout, t->actor_params_mut(), init);
  InitializeLikeTorchLinear(t->critic_.layout(), t->critic_.params(), init);
  t->target_actor_params() = t->actor_params_mut();
  t->target_critic_.params() = t->critic_.params();
  for (int e = 0; e < kEnvironments; ++e) {
    if (config.episodes[e] == 0) continue;
    ASSIGN_OR_RETURN(const sim::TrainingEnv env, sim::GetTrainingEnv(e + 1));
    ASSIGN_OR_RETURN(t->episodes_[e],
                     sim::GenerateEpisodes(t->env_.simulator().index(), env, config.episodes[e],
                                           sim::EpisodeSeed(config.seed ^ 0x7a11ull, e + 1)));
  }
  return t;
}

int Trainer::total_episodes() const {
  int n = 0;
  for (int e : config_.episodes) n += e;
  return n;
}

bool Trainer::finished() const { return episode_ >= total_episodes(); }

int Trainer::EnvOfEpisode(int episode) const {
  int end = 0;
  for (int e = 0; e < kEnvironments; ++e) {
    end += config_.episodes[e];
    if (episode < end) return e;
  }
  return kEnvironments - 1;
}

int Trainer::EpisodeInEnv(int episode) const {
  const int env = EnvOfEpisode(episode);
  int start = 0;
  for (int e = 0; e < env; ++e) start += config_.episodes[e];
  return episode - start;
}

int Trainer::current_env() const { return EnvOfEpisode(episode_) + 1; }

void Trainer::BeginEpisode() {
  const int env = EnvOfEpisode(episode_);
  if (env != epsilon_env_ || episode_ == 0) {
    epsilon_ = config_.epsilon_start[env];
    epsilon_env_ = env;
  }
  env_.Reset(episodes_[env][EpisodeInEnv(episode_)],
             StepSeed(config_.seed, global_step_, RandomStream::kLidar));
  episode_active_ = true;
  episode_steps_ = 0;
  episode_reward_ = 0;
  episode_actor_loss_ = episode_critic_loss_ = 0;
  episode_updates_ = 0;
}

void Trainer::EndEpisode(StepOutcome outcome) {
  CurveRow row;
  row.episode = episode_;
  row.env = EnvOfEpisode(episode_) + 1;
  row.steps = episode_steps_;
  row.total_steps = global_step_;
  row.reward = episode_reward_;
  row.outcome = outcome;
  if (episode_updates_ > 0) {
    row.actor_loss = episode_actor_loss_ / episode_updates_;
    row.critic_loss = episode_critic_loss_ / episode_updates_;
  }
  row.epsilon = epsilon_;
  curve_.push_back(row);
  ++episode_;
  episode_active_ = false;
}

void Trainer::SampleSpikes(const Matrix& probabilities, int timesteps, Xoshiro256& rng,
                           Matrix* spikes) const {
  // Bernoulli(p) per input and timestep (the spec's Poisson encoding) at full
  // precision: 24-bit uniforms from the seeded generator, two per draw.
  const Eigen::Index rows = probabilities.rows(), batch = probabilities.cols();
  spikes->resize(rows, timesteps * batch);
  constexpr float kScale = 1.0f / 16777216.0f;
  for (int t = 0; t < timesteps; ++t) {
    for (Eigen::Index b = 0; b < batch; ++b) {
      for (Eigen::Index i = 0; i < rows; i += 2) {
        const std::uint64_t r = rng.Next();
        const float u0 = static_cast<float>(r >> 40) * kScale;
        (*spikes)(i, t * batch + b) = u0 < probabilities(i, b) ? 1.0f : 0.0f;
        if (i + 1 < rows) {
          const float u1 = static_cast<float>((r >> 16) & 0xffffff) * kScale;
          (*spikes)(i + 1, t * batch + b) = u1 < probabilities(i + 1, b) ? 1.0f : 0.0f;
        }
      }
    }
  }
}

Status Trainer::Step() {
  if (finished()) {
    return OutOfRangeError("training: all " + std::to_string(total_episodes()) +
                           " curriculum episodes are done");
  }
  if (!episode_active_) BeginEpisode();
  const int env = EnvOfEpisode(episode_);
  const NavEnvState before = env_.state();
  // Act with the current policy on this step's input spikes.
  // (A separate network instance, so the batch workspaces keep their size.)
  Matrix& action = act_action_;
  {
    Xoshiro256 rng(StepSeed(config_.seed, global_step_, RandomStream::kActing));
    if (san_) {
      std::copy(san_->params().begin(), san_->params().end(), acting_san_->params().begin());
      act_input_ =
          Eigen::Map<const Eigen::VectorXf>(before.probabilities.data(), sim::kNetworkInputs);
      SampleSpikes(act_input_, config_.san.timesteps, rng, &act_spikes_);
      acting_san_->Forward(act_spikes_, 1, &action);
    } else {
      std::copy(ddpg_->params().begin(), ddpg_->params().end(), acting_ddpg_->params().begin());
      act_input_ = Eigen::Map<const Eigen::VectorXf>(before.critic_state.data(), kCriticStateDim);
      acting_ddpg_->Forward(act_input_, &action);
    }
  }
  std::array<float, kActionDim> a{};
  {
    Xoshiro256 noise(StepSeed(config_.seed, global_step_, RandomStream::kExploration));
    for (int j = 0; j < kActionDim; ++j) {
      const double explored = (1 - epsilon_) * action(j, 0) + epsilon_ * noise.NextGaussian();
      a[j] = static_cast<float>(std::clamp(explored, 0.0, 1.0));
    }
  }
  epsilon_ = std::max<double>(config_.epsilon_end, epsilon_ * config_.epsilon_decay[env]);
  double reward = 0;
  const StepOutcome outcome = env_.Step(
      a[0], a[1], StepSeed(config_.seed, global_step_ + 1, RandomStream::kLidar), &reward);
  const NavEnvState& after = env_.state();
  const bool terminal = outcome != StepOutcome::kRunning;
  replay_.Add(before.critic_state, before.probabilities, a, static_cast<float>(reward),
              after.critic_state, after.probabilities, terminal);
  episode_reward_ += reward;
  ++episode_steps_;
  if (replay_.size() >= config_.warmup_transitions) Update();
  ++global_step_;
  const int episode_in_env = EpisodeInEnv(episode_);
  const int cap = static_cast<int>(std::min<std::int64_t>(
      config_.step_cap_max,
      static_cast<std::int64_t>(config_.step_cap_start[env]) +
          static_cast<std::int64_t>(config_.step_cap_increment[env]) * episode_in_env));
  if (terminal || episode_steps_ >= cap) EndEpisode(outcome);
  return OkStatus();
}

void Trainer::Update() {
  const int batch = config_.batch;
  const std::int64_t step = global_step_;
  Xoshiro256 pick(StepSeed(config_.seed, step, RandomStream::kMinibatch));
  Xoshiro256 spikes_rng(StepSeed(config_.seed, step, RandomStream::kSpikes));
  indices_.resize(batch);
  for (int& i : indices_)
    i = static_cast<int>(pick.Next() % static_cast<std::uint64_t>(replay_.size()));
  states_.resize(kCriticStateDim, batch);
  next_states_.resize(kCriticStateDim, batch);
  probabilities_.resize(sim::kNetworkInputs, batch);
  next_probabilities_.resize(sim::kNetworkInputs, batch);
  actions_.resize(kActionDim, batch);
  rewards_.resize(1, batch);
  terminal_.resize(1, batch);
  for (int b = 0; b < batch; ++b) {
    const std::size_t i = static_cast<std::size_t>(indices_[b]);
    for (int k = 0; k < kCriticStateDim; ++k) {
      states_(k, b) = replay_.state_[i * kCriticStateDim + k];
      next_states_(k, b) = replay_.next_state_[i * kCriticStateDim + k];
    }
    for (int k = 0; k < sim::kNetworkInputs; ++k) {
      probabilities_(k, b) = replay_.probabilities_[i * sim::kNetworkInputs + k];
      next_probabilities_(k, b) = replay_.next_probabilities_[i * sim::kNetworkInputs + k];
    }
    for (int k = 0; k < kActionDim; ++k) actions_(k, b) = replay_.action_[i * kActionDim + k];
    rewards_(0, b) = replay_.reward_[i];
    terminal_(0, b) = replay_.terminal_[i];
  }

  // Critic: MSE to r + gamma (1 - done) Q'(s', actor'(s')).
  if (san_) {
    SampleSpikes(next_probabilities_, config_.san.timesteps, spikes_rng, &spikes_);
    target_san_->Forward(spikes_, batch, &next_actions_);
  } else {
    target_ddpg_->Forward(next_states_, &next_actions_);
  }
  target_critic_.Forward(next_states_, next_actions_, &q_next_);
  critic_.ZeroGradients();
  critic_.Forward(states_, actions_, &q_);
  dq_ = q_ -
        (rewards_.array() + config_.gamma * (1.0f - terminal_.array()) * q_next_.array()).matrix();
  const double critic_loss = dq_.squaredNorm() / batch;
  dq_ *= 2.0f / static_cast<float>(batch);
  critic_.Backward(dq_, true, nullptr);
  critic_adam_.Step(critic_.params(), critic_.grads());

  // Actor: minimise -Q(s, actor(s)); dQ/da flows into the actor.
  if (san_) {
    SampleSpikes(probabilities_, config_.san.timesteps, spikes_rng, &spikes_);
    san_->Forward(spikes_, batch, &policy_actions_);
  } else {
    ddpg_->Forward(states_, &policy_actions_);
  }
  critic_.Forward(states_, policy_actions_, &q_);
  const double actor_loss = -q_.mean();
  dq_.setConstant(1, batch, -1.0f / static_cast<float>(batch));
  critic_.Backward(dq_, false, &dactions_);
  if (san_) {
    san_->ZeroGradients();
    san_->Backward(dactions_);
    actor_adam_.Step(san_->params(), san_->grads());
  } else {
    ddpg_->ZeroGradients();
    ddpg_->Backward(dactions_);
    actor_adam_.Step(ddpg_->params(), ddpg_->grads());
  }
  SoftUpdate(actor_params(), config_.tau, target_actor_params());
  SoftUpdate(critic_.params(), config_.tau, target_critic_.params());
  episode_actor_loss_ += actor_loss;
  episode_critic_loss_ += critic_loss;
  ++episode_updates_;
}

namespace {
std::vector<ir::DenseLayer> LayersOf(const ParameterLayout& layout, std::span<const float> params) {
  std::vector<ir::DenseLayer> out;
  for (std::size_t k = 0; k < layout.layers().size(); ++k) {
    const LayerSlot& s = layout.layers()[k];
    ir::DenseLayer d;
    d.name = "fc" + std::to_string(k + 1);
    d.inputs = s.inputs;
    d.outputs = s.outputs;
    d.weights.assign(
        params.begin() + s.weight_offset,
        params.begin() + s.weight_offset + static_cast<std::size_t>(s.inputs) * s.outputs);
    d.bias.assign(params.begin() + s.bias_offset, params.begin() + s.bias_offset + s.outputs);
    out.push_back(std::move(d));
  }
  return out;
}
}  // namespace

std::vector<ir::DenseLayer> Trainer::ActorLayers() const {
  return LayersOf(san_ ? san_->layout() : ddpg_->layout(), actor_params());
}

std::vector<ir::DenseLayer> Trainer::CriticLayers() const {
  return LayersOf(critic_.layout(), critic_.params());
}

ir::SanModel Trainer::ActorSanModel() const {
  ir::SanModel model;
  model.timesteps = config_.san.timesteps;
  model.num_inputs = sim::kNetworkInputs;
  for (ir::DenseLayer& d : ActorLayers()) {
    ir::SanLayer layer;
    layer.dense = std::move(d);
    layer.neuron = config_.san.neuron;
    model.layers.push_back(std::move(layer));
  }
  model.provenance.format = "sddpg-train";
  return model;
}

std::vector<std::uint8_t> Trainer::SerializeState() const {
  StateWriter w;
  w.PutBytes(kStateMagic, sizeof kStateMagic);
  w.Put<std::uint32_t>(kStateVersion);
  const std::string config = ConfigToJson(config_).dump();
  w.Put<std::uint64_t>(config.size());
  w.PutBytes(config.data(), config.size());
  w.Put<std::int64_t>(global_step_);
  w.Put<std::int32_t>(episode_);
  w.Put<std::uint8_t>(episode_active_ ? 1 : 0);
  w.Put<std::int32_t>(episode_steps_);
  w.Put<double>(episode_reward_);
  w.Put<double>(episode_actor_loss_);
  w.Put<double>(episode_critic_loss_);
  w.Put<std::int32_t>(episode_updates_);
  w.Put<double>(epsilon_);
  w.Put<std::int32_t>(epsilon_env_);
  const NavEnvState& s = env_.state();
  for (double v : {s.pose.x, s.pose.y, s.pose.yaw, s.linear_mps, s.angular_radps, s.goal.x,
                   s.goal.y, s.goal_distance_m}) {
    w.Put<double>(v);
  }
  w.PutFloats(s.probabilities);
  w.PutFloats(s.critic_state);
  w.PutFloats(actor_params());
  w.PutFloats(san_ ? target_san_->params() : target_ddpg_->params());
  w.PutFloats(critic_.params());
  w.PutFloats(target_critic_.params());
  for (const Adam* adam : {&actor_adam_, &critic_adam_}) {
    w.PutFloats(adam->first_moment());
    w.PutFloats(adam->second_moment());
    w.Put<std::int64_t>(adam->steps());
  }
  w.Put<std::int32_t>(replay_.size_);
  w.Put<std::int32_t>(replay_.head_);
  const std::size_t n = static_cast<std::size_t>(replay_.size_);
  w.PutFloats(std::span(replay_.state_).first(n * kCriticStateDim));
  w.PutFloats(std::span(replay_.probabilities_).first(n * sim::kNetworkInputs));
  w.PutFloats(std::span(replay_.action_).first(n * kActionDim));
  w.PutFloats(std::span(replay_.reward_).first(n));
  w.PutFloats(std::span(replay_.next_state_).first(n * kCriticStateDim));
  w.PutFloats(std::span(replay_.next_probabilities_).first(n * sim::kNetworkInputs));
  w.PutFloats(std::span(replay_.terminal_).first(n));
  w.Put<std::uint32_t>(static_cast<std::uint32_t>(curve_.size()));
  for (const CurveRow& r : curve_) {
    w.Put<std::int32_t>(r.episode);
    w.Put<std::int32_t>(r.env);
    w.Put<std::int32_t>(r.steps);
    w.Put<std::int64_t>(r.total_steps);
    w.Put<double>(r.reward);
    w.Put<std::uint8_t>(static_cast<std::uint8_t>(r.outcome));
    w.Put<double>(r.actor_loss);
    w.Put<double>(r.critic_loss);
    w.Put<double>(r.epsilon);
  }
  w.Put<std::uint64_t>(Fnv1a(w.bytes()));
  return std::move(w.bytes());
}

StatusOr<std::unique_ptr<Trainer>> Trainer::Restore(std::span<const std::uint8_t> bytes,
                                                    const std::string& source,
                                                    const sim::World& world) {
  if (bytes.size() < sizeof kStateMagic + 12 ||
      std::memcmp(bytes.data(), kStateMagic, sizeof kStateMagic) != 0) {
    return DataLossError(source + ": not a training-state file (magic \"SDDPGTRS\" expected)");
  }
  const std::size_t body = bytes.size() - sizeof(std::uint64_t);
  std::uint64_t checksum = 0;
  std::memcpy(&checksum, bytes.data() + body, sizeof checksum);
  if (checksum != Fnv1a(bytes.first(body))) {
    return DataLossError(source + ": checksum mismatch (the file is damaged or truncated)");
  }
  StateReader r(bytes.first(body), source);
  char magic[8];
  RETURN_IF_ERROR(r.Get("magic", &magic));
  std::uint32_t version = 0;
  RETURN_IF_ERROR(r.Get("version", &version));
  if (version != kStateVersion) {
    return DataLossError(source + ": training-state version " + std::to_string(version) +
                         ", this build reads version " + std::to_string(kStateVersion));
  }
  std::string config_text;
  RETURN_IF_ERROR(r.GetString("configuration", 1 << 20, &config_text));
  ASSIGN_OR_RETURN(const TrainerConfig config, ConfigFromJson(config_text, source));
  ASSIGN_OR_RETURN(std::unique_ptr<Trainer> t, Create(config, world));
  std::uint8_t active = 0;
  RETURN_IF_ERROR(r.Get("global_step", &t->global_step_));
  RETURN_IF_ERROR(r.Get("episode", &t->episode_));
  RETURN_IF_ERROR(r.Get("episode_active", &active));
  t->episode_active_ = active != 0;
  RETURN_IF_ERROR(r.Get("episode_steps", &t->episode_steps_));
  RETURN_IF_ERROR(r.Get("episode_reward", &t->episode_reward_));
  RETURN_IF_ERROR(r.Get("episode_actor_loss", &t->episode_actor_loss_));
  RETURN_IF_ERROR(r.Get("episode_critic_loss", &t->episode_critic_loss_));
  RETURN_IF_ERROR(r.Get("episode_updates", &t->episode_updates_));
  RETURN_IF_ERROR(r.Get("epsilon", &t->epsilon_));
  RETURN_IF_ERROR(r.Get("epsilon_env", &t->epsilon_env_));
  if (t->global_step_ < 0 || t->episode_ < 0 || t->episode_ > t->total_episodes() ||
      t->episode_steps_ < 0 || t->epsilon_env_ < 0 || t->epsilon_env_ >= kEnvironments) {
    return DataLossError(source + ": counters out of range");
  }
  NavEnvState s;
  for (double* v : {&s.pose.x, &s.pose.y, &s.pose.yaw, &s.linear_mps, &s.angular_radps, &s.goal.x,
                    &s.goal.y, &s.goal_distance_m}) {
    RETURN_IF_ERROR(r.Get("robot state", v));
  }
  std::vector<float> v;
  RETURN_IF_ERROR(r.GetFloats("observation probabilities", sim::kNetworkInputs, &v));
  std::copy(v.begin(), v.end(), s.probabilities.begin());
  RETURN_IF_ERROR(r.GetFloats("observation critic state", kCriticStateDim, &v));
  std::copy(v.begin(), v.end(), s.critic_state.begin());
  t->env_.set_state(s);
  const std::size_t actor_size = t->actor_params().size();
  RETURN_IF_ERROR(r.GetFloats("actor parameters", actor_size, &t->actor_params_mut()));
  RETURN_IF_ERROR(r.GetFloats("target actor parameters", actor_size, &t->target_actor_params()));
  const std::size_t critic_size = t->critic_.params().size();
  RETURN_IF_ERROR(r.GetFloats("critic parameters", critic_size, &t->critic_.params()));
  RETURN_IF_ERROR(
      r.GetFloats("target critic parameters", critic_size, &t->target_critic_.params()));
  for (Adam* adam : {&t->actor_adam_, &t->critic_adam_}) {
    const std::size_t n = adam->first_moment().size();
    RETURN_IF_ERROR(r.GetFloats("adam first moment", n, &adam->first_moment()));
    RETURN_IF_ERROR(r.GetFloats("adam second moment", n, &adam->second_moment()));
    std::int64_t steps = 0;
    RETURN_IF_ERROR(r.Get("adam steps", &steps));
    if (steps < 0) return DataLossError(source + ": negative adam step count");
    adam->set_steps(steps);
  }
  ReplayBuffer& rb = t->replay_;
  RETURN_IF_ERROR(r.Get("replay size", &rb.size_));
  RETURN_IF_ERROR(r.Get("replay head", &rb.head_));
  if (rb.size_ < 0 || rb.size_ > rb.capacity_ || rb.head_ < 0 || rb.head_ >= rb.capacity_ ||
      (rb.size_ < rb.capacity_ && rb.head_ != rb.size_)) {
    return DataLossError(source + ": replay size " + std::to_string(rb.size_) + " / head " +
                         std::to_string(rb.head_) + " inconsistent with capacity " +
                         std::to_string(rb.capacity_));
  }
  const std::size_t n = static_cast<std::size_t>(rb.size_);
  auto fill = [&](const char* field, std::size_t width, std::vector<float>* dst) -> Status {
    std::vector<float> tmp;
    RETURN_IF_ERROR(r.GetFloats(field, n * width, &tmp));
    std::copy(tmp.begin(), tmp.end(), dst->begin());
    return OkStatus();
  };
  RETURN_IF_ERROR(fill("replay states", kCriticStateDim, &rb.state_));
  RETURN_IF_ERROR(fill("replay probabilities", sim::kNetworkInputs, &rb.probabilities_));
  RETURN_IF_ERROR(fill("replay actions", kActionDim, &rb.action_));
  RETURN_IF_ERROR(fill("replay rewards", 1, &rb.reward_));
  RETURN_IF_ERROR(fill("replay next states", kCriticStateDim, &rb.next_state_));
  RETURN_IF_ERROR(fill("replay next probabilities", sim::kNetworkInputs, &rb.next_probabilities_));
  RETURN_IF_ERROR(fill("replay terminal flags", 1, &rb.terminal_));
  std::uint32_t rows = 0;
  RETURN_IF_ERROR(r.Get("curve rows", &rows));
  if (rows != static_cast<std::uint32_t>(t->episode_)) {
    return DataLossError(source + ": " + std::to_string(rows) + " learning-curve rows for " +
                         std::to_string(t->episode_) + " finished episodes");
  }
  for (std::uint32_t i = 0; i < rows; ++i) {
    CurveRow row;
    std::uint8_t outcome = 0;
    RETURN_IF_ERROR(r.Get("curve episode", &row.episode));
    RETURN_IF_ERROR(r.Get("curve env", &row.env));
    RETURN_IF_ERROR(r.Get("curve steps", &row.steps));
    RETURN_IF_ERROR(r.Get("curve total steps", &row.total_steps));
    RETURN_IF_ERROR(r.Get("curve reward", &row.reward));
    RETURN_IF_ERROR(r.Get("curve outcome", &outcome));
    RETURN_IF_ERROR(r.Get("curve actor loss", &row.actor_loss));
    RETURN_IF_ERROR(r.Get("curve critic loss", &row.critic_loss));
    RETURN_IF_ERROR(r.Get("curve epsilon", &row.epsilon));
    if (outcome > 2) return DataLossError(source + ": curve outcome " + std::to_string(outcome));
    row.outcome = static_cast<StepOutcome>(outcome);
    t->curve_.push_back(row);
  }
  if (r.position() != body) {
    return DataLossError(source + ": " + std::to_string(body - r.position()) +
                         " unexpected bytes after the learning curve");
  }
  return t;
}

}  // namespace sddpg::trainer
