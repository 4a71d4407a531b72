// The DDPG loop of SDDPG.md 5: building the networks and the curriculum,
// one environment step (act, explore, move, store), one training update (the
// critic's TD target, the actor through dQ/da, the soft target update), the
// per-step seeds, the learning curve and the trained layers for the pickles.
#include "sddpg/trainer/trainer.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace sddpg::trainer {

std::uint64_t StepSeed(std::uint64_t seed, std::int64_t step, RandomStream stream) {
  // SplitMix64's finaliser over (seed, stream, step).
  std::uint64_t z = seed * 0x9e3779b97f4a7c15ull ^
                    (static_cast<std::uint64_t>(stream) * 0xd1b54a32d192ed03ull) ^
                    static_cast<std::uint64_t>(step) * 0x94d049bb133111ebull;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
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

}  // namespace sddpg::trainer
