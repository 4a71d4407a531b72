#include "sddpg/trainer/networks.h"

#include <algorithm>
#include <cmath>

namespace sddpg::trainer {

void ParameterLayout::AddLayer(int inputs, int outputs) {
  LayerSlot slot;
  slot.inputs = inputs;
  slot.outputs = outputs;
  slot.weight_offset = size_;
  slot.bias_offset = size_ + static_cast<std::size_t>(inputs) * outputs;
  size_ = slot.bias_offset + outputs;
  layers_.push_back(slot);
}

Eigen::Map<RowMatrix> ParameterLayout::Weights(std::span<float> values, int layer) const {
  const LayerSlot& s = layers_[layer];
  return Eigen::Map<RowMatrix>(values.data() + s.weight_offset, s.outputs, s.inputs);
}

Eigen::Map<const RowMatrix> ParameterLayout::Weights(std::span<const float> values,
                                                     int layer) const {
  const LayerSlot& s = layers_[layer];
  return Eigen::Map<const RowMatrix>(values.data() + s.weight_offset, s.outputs, s.inputs);
}

Eigen::Map<Eigen::VectorXf> ParameterLayout::Bias(std::span<float> values, int layer) const {
  const LayerSlot& s = layers_[layer];
  return Eigen::Map<Eigen::VectorXf>(values.data() + s.bias_offset, s.outputs);
}

Eigen::Map<const Eigen::VectorXf> ParameterLayout::Bias(std::span<const float> values,
                                                        int layer) const {
  const LayerSlot& s = layers_[layer];
  return Eigen::Map<const Eigen::VectorXf>(values.data() + s.bias_offset, s.outputs);
}

void InitializeLikeTorchLinear(const ParameterLayout& layout, std::span<float> values,
                               Xoshiro256& rng) {
  for (const LayerSlot& s : layout.layers()) {
    const double bound = 1.0 / std::sqrt(static_cast<double>(s.inputs));
    const std::size_t end = s.bias_offset + s.outputs;
    for (std::size_t i = s.weight_offset; i < end; ++i) {
      values[i] = static_cast<float>((2 * rng.NextUniform() - 1) * bound);
    }
  }
}

namespace {

// Element-wise ReLU derivative mask as floats.
auto Positive(const Matrix& m) { return (m.array() > 0.0f).cast<float>(); }

}  // namespace

// ---------------------------------------------------------------- Critic

Critic::Critic(const CriticConfig& config) : config_(config) {
  layout_.AddLayer(config.state_dim, config.hidden);
  layout_.AddLayer(config.hidden + config.action_dim, config.hidden);
  layout_.AddLayer(config.hidden, config.hidden);
  layout_.AddLayer(config.hidden, 1);
  params_.assign(layout_.size(), 0.0f);
  grads_.assign(layout_.size(), 0.0f);
}

void Critic::ZeroGradients() { std::fill(grads_.begin(), grads_.end(), 0.0f); }

void Critic::Forward(const Matrix& states, const Matrix& actions, Matrix* q) {
  const std::span<const float> p(params_);
  const int batch = static_cast<int>(states.cols());
  states_ = states;
  h1_.noalias() = layout_.Weights(p, 0) * states;
  h1_.colwise() += layout_.Bias(p, 0);
  h1_ = h1_.cwiseMax(0.0f);
  in2_.resize(config_.hidden + config_.action_dim, batch);
  in2_.topRows(config_.hidden) = h1_;
  in2_.bottomRows(config_.action_dim) = actions;
  h2_.noalias() = layout_.Weights(p, 1) * in2_;
  h2_.colwise() += layout_.Bias(p, 1);
  h2_ = h2_.cwiseMax(0.0f);
  h3_.noalias() = layout_.Weights(p, 2) * h2_;
  h3_.colwise() += layout_.Bias(p, 2);
  h3_ = h3_.cwiseMax(0.0f);
  q->noalias() = layout_.Weights(p, 3) * h3_;
  q->colwise() += layout_.Bias(p, 3);
}

void Critic::Backward(const Matrix& dq, bool accumulate, Matrix* dactions) {
  const std::span<const float> p(params_);
  const std::span<float> g(grads_);
  if (accumulate) {
    layout_.Weights(g, 3).noalias() += dq * h3_.transpose();
    layout_.Bias(g, 3) += dq.rowwise().sum();
  }
  d3_.noalias() = layout_.Weights(p, 3).transpose() * dq;
  d3_.array() *= Positive(h3_);
  if (accumulate) {
    layout_.Weights(g, 2).noalias() += d3_ * h2_.transpose();
    layout_.Bias(g, 2) += d3_.rowwise().sum();
  }
  d2_.noalias() = layout_.Weights(p, 2).transpose() * d3_;
  d2_.array() *= Positive(h2_);
  if (accumulate) {
    layout_.Weights(g, 1).noalias() += d2_ * in2_.transpose();
    layout_.Bias(g, 1) += d2_.rowwise().sum();
  }
  din2_.noalias() = layout_.Weights(p, 1).transpose() * d2_;
  if (dactions != nullptr) *dactions = din2_.bottomRows(config_.action_dim);
  if (accumulate) {
    d1_ = din2_.topRows(config_.hidden);
    d1_.array() *= Positive(h1_);
    layout_.Weights(g, 0).noalias() += d1_ * states_.transpose();
    layout_.Bias(g, 0) += d1_.rowwise().sum();
  }
}

// ---------------------------------------------------------------- SanActor

SanActor::SanActor(const SanConfig& config) : config_(config) {
  int below = config.inputs;
  for (int h : config.hidden) {
    layout_.AddLayer(below, h);
    below = h;
  }
  layout_.AddLayer(below, config.outputs);
  params_.assign(layout_.size(), 0.0f);
  grads_.assign(layout_.size(), 0.0f);
  const std::size_t n = layout_.layers().size();
  volts_.resize(n);
  spikes_.resize(n);
  drive_.resize(n);
}

void SanActor::ZeroGradients() { std::fill(grads_.begin(), grads_.end(), 0.0f); }

void SanActor::Forward(const Matrix& input_spikes, int batch, Matrix* actions) {
  const std::span<const float> p(params_);
  const int steps = config_.timesteps;
  const float dc = config_.neuron.current_decay;
  const float dv = config_.neuron.voltage_decay;
  const float vth = config_.neuron.threshold;
  batch_ = batch;
  input_spikes_ = &input_spikes;
  // Layer by layer over all timesteps at once: a layer's input at step t is
  // the layer below's spikes at the same step, so one matrix product per
  // layer covers every timestep, and only the neuron recurrence is serial.
  const Matrix* below = &input_spikes;
  for (std::size_t k = 0; k < layout_.layers().size(); ++k) {
    const int outputs = layout_.layers()[k].outputs;
    Matrix& drive = drive_[k];
    Matrix& volt = volts_[k];
    Matrix& spike = spikes_[k];
    drive.noalias() = layout_.Weights(p, static_cast<int>(k)) * (*below);
    drive.colwise() += layout_.Bias(p, static_cast<int>(k));
    volt.resize(outputs, static_cast<Eigen::Index>(steps) * batch);
    spike.resize(outputs, static_cast<Eigen::Index>(steps) * batch);
    current_.setZero(outputs, batch);
    for (int t = 0; t < steps; ++t) {
      const Eigen::Index col = static_cast<Eigen::Index>(t) * batch;
      current_ = dc * current_ + drive.middleCols(col, batch);
      if (t == 0) {
        volt.middleCols(col, batch) = current_;
      } else {
        volt.middleCols(col, batch) = (dv * volt.middleCols(col - batch, batch).array() *
                                       (1.0f - spike.middleCols(col - batch, batch).array()))
                                          .matrix() +
                                      current_;
      }
      spike.middleCols(col, batch) =
          (volt.middleCols(col, batch).array() > vth).cast<float>().matrix();
    }
    below = &spike;
  }
  const Matrix& out = spikes_.back();
  actions->setZero(out.rows(), batch);
  for (int t = 0; t < steps; ++t) {
    *actions += out.middleCols(static_cast<Eigen::Index>(t) * batch, batch);
  }
  *actions /= static_cast<float>(steps);
}

void SanActor::Backward(const Matrix& dactions) {
  const std::span<const float> p(params_);
  const std::span<float> g(grads_);
  const int steps = config_.timesteps;
  const int batch = batch_;
  const float dc = config_.neuron.current_decay;
  const float dv = config_.neuron.voltage_decay;
  const float vth = config_.neuron.threshold;
  const float a1 = config_.pseudo_grad_amplitude;
  const float a2 = config_.pseudo_grad_window;
  const int layers = static_cast<int>(layout_.layers().size());
  for (int k = layers - 1; k >= 0; --k) {
    const int outputs = layout_.layers()[k].outputs;
    // dL/do(t) from above: the action (count / T) for the output layer, the
    // next layer's dL/dc(t) through its weights otherwise.
    if (k == layers - 1) {
      dspike_.resize(outputs, static_cast<Eigen::Index>(steps) * batch);
      for (int t = 0; t < steps; ++t) {
        dspike_.middleCols(static_cast<Eigen::Index>(t) * batch, batch) =
            dactions / static_cast<float>(steps);
      }
    } else {
      dspike_.noalias() = layout_.Weights(p, k + 1).transpose() * drive_[k + 1];
    }
    const Matrix& volt = volts_[k];
    const Matrix& spike = spikes_[k];
    Matrix& dcurrent = drive_[k];  // the forward drive is no longer needed
    dvolt_next_.setZero(outputs, batch);
    dcurrent_next_.setZero(outputs, batch);
    for (int t = steps - 1; t >= 0; --t) {
      const Eigen::Index col = static_cast<Eigen::Index>(t) * batch;
      const auto v = volt.middleCols(col, batch).array();
      const auto o = spike.middleCols(col, batch).array();
      // v(t+1) = d_v v(t) (1 - o(t)) + c(t+1): o(t) also reaches the loss
      // through the reset, with dv(t+1)/do(t) = -d_v v(t).
      upstream_ = dspike_.middleCols(col, batch);
      upstream_.array() -= dv * dvolt_next_.array() * v;
      const auto pseudo = ((v - vth).abs() < a2).cast<float>() * a1;
      dvolt_next_ = (upstream_.array() * pseudo + dv * dvolt_next_.array() * (1.0f - o)).matrix();
      dcurrent_next_ = dvolt_next_ + dc * dcurrent_next_;
      dcurrent.middleCols(col, batch) = dcurrent_next_;
    }
    const Matrix& below = k == 0 ? *input_spikes_ : spikes_[k - 1];
    layout_.Weights(g, k).noalias() += dcurrent * below.transpose();
    layout_.Bias(g, k) += dcurrent.rowwise().sum();
  }
}

// ---------------------------------------------------------------- DdpgActor

DdpgActor::DdpgActor(const DdpgActorConfig& config) : config_(config) {
  int below = config.inputs;
  for (int h : config.hidden) {
    layout_.AddLayer(below, h);
    below = h;
  }
  layout_.AddLayer(below, config.outputs);
  params_.assign(layout_.size(), 0.0f);
  grads_.assign(layout_.size(), 0.0f);
  activations_.resize(layout_.layers().size());
}

void DdpgActor::ZeroGradients() { std::fill(grads_.begin(), grads_.end(), 0.0f); }

void DdpgActor::Forward(const Matrix& states, Matrix* actions) {
  const std::span<const float> p(params_);
  states_ = states;
  const int layers = static_cast<int>(layout_.layers().size());
  const Matrix* below = &states_;
  for (int k = 0; k < layers; ++k) {
    Matrix& a = activations_[k];
    a.noalias() = layout_.Weights(p, k) * (*below);
    a.colwise() += layout_.Bias(p, k);
    if (k + 1 < layers) {
      a = a.cwiseMax(0.0f);
    } else {
      a = (1.0f / (1.0f + (-a.array()).exp())).matrix();
    }
    below = &a;
  }
  *actions = activations_.back();
}

void DdpgActor::Backward(const Matrix& dactions) {
  const std::span<const float> p(params_);
  const std::span<float> g(grads_);
  const int layers = static_cast<int>(layout_.layers().size());
  const Matrix& out = activations_.back();
  delta_ = (dactions.array() * out.array() * (1.0f - out.array())).matrix();
  for (int k = layers - 1; k >= 0; --k) {
    const Matrix& below = k == 0 ? states_ : activations_[k - 1];
    layout_.Weights(g, k).noalias() += delta_ * below.transpose();
    layout_.Bias(g, k) += delta_.rowwise().sum();
    if (k > 0) {
      delta_below_.noalias() = layout_.Weights(p, k).transpose() * delta_;
      delta_below_.array() *= Positive(below);
      delta_.swap(delta_below_);
    }
  }
}

// ---------------------------------------------------------------- Adam

Adam::Adam(const AdamConfig& config, std::size_t size)
    : config_(config), m_(size, 0.0f), v_(size, 0.0f) {}

void Adam::Step(std::span<float> params, std::span<const float> grads) {
  ++steps_;
  const double t = static_cast<double>(steps_);
  const float b1 = config_.beta1, b2 = config_.beta2;
  const float step_size =
      static_cast<float>(config_.learning_rate / (1.0 - std::pow(static_cast<double>(b1), t)));
  const float root_correction =
      static_cast<float>(std::sqrt(1.0 - std::pow(static_cast<double>(b2), t)));
  for (std::size_t i = 0; i < params.size(); ++i) {
    m_[i] = b1 * m_[i] + (1 - b1) * grads[i];
    v_[i] = b2 * v_[i] + (1 - b2) * grads[i] * grads[i];
    params[i] -= step_size * m_[i] / (std::sqrt(v_[i]) / root_correction + config_.epsilon);
  }
}

void SoftUpdate(std::span<const float> source, float tau, std::span<float> target) {
  for (std::size_t i = 0; i < target.size(); ++i) {
    target[i] = tau * source[i] + (1 - tau) * target[i];
  }
}

}  // namespace sddpg::trainer
