// The training-state file (Trainer::SerializeState / Trainer::Restore): a
// versioned, checksummed binary snapshot of everything a run needs to
// continue exactly. Layout: magic "SDDPGTRS", version, the configuration as
// JSON, the counters, the robot's state, the networks and their targets, both
// Adam states, the filled part of the replay buffer, the learning curve, and
// an FNV-1a checksum of all that precedes it.
#include <cstring>
#include <span>
#include <string>
#include <vector>

#include "config_json.h"
#include "sddpg/trainer/trainer.h"

namespace sddpg::trainer {
namespace {

constexpr char kStateMagic[8] = {'S', 'D', 'D', 'P', 'G', 'T', 'R', 'S'};
constexpr std::uint32_t kStateVersion = 1;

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

}  // namespace

std::vector<std::uint8_t> Trainer::SerializeState() const {
  StateWriter w;
  w.PutBytes(kStateMagic, sizeof kStateMagic);
  w.Put<std::uint32_t>(kStateVersion);
  const std::string config = ConfigToJsonText(config_);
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
