// The trainer's networks against values worked out independently: the
// critic and the DDPG actor against central finite differences, the SAN's
// extended-STBP backward pass against a hand-worked single neuron and against
// an unoptimised forward-mode (tangent) implementation of the paper's
// equations, Adam against its closed form.
#include <cmath>
#include <optional>
#include <vector>

#include <gtest/gtest.h>

#include "sddpg/trainer/networks.h"

namespace sddpg::trainer {
namespace {

Matrix RandomMatrix(int rows, int cols, Xoshiro256& rng, double lo, double hi) {
  Matrix m(rows, cols);
  for (int c = 0; c < cols; ++c) {
    for (int r = 0; r < rows; ++r) m(r, c) = static_cast<float>(lo + (hi - lo) * rng.NextUniform());
  }
  return m;
}

// Central difference of f at x with step h, or nullopt when the one-sided
// differences disagree: a ReLU kink lies within h, where the function has no
// derivative to compare against.
template <typename F>
std::optional<double> CentralDifference(F&& f, float* x, float h) {
  const float saved = *x;
  const double mid = f();
  *x = saved + h;
  const double up = f();
  *x = saved - h;
  const double down = f();
  *x = saved;
  const double forward = (up - mid) / h, backward = (mid - down) / h;
  if (std::abs(forward - backward) > 1e-3 + 1e-2 * std::abs(forward)) return std::nullopt;
  return (up - down) / (2 * h);
}

// L = sum(weights .* output), so dL/doutput = weights.
double Weighted(const Matrix& out, const Matrix& w) { return (out.array() * w.array()).sum(); }

TEST(CriticTest, BackwardMatchesFiniteDifferences) {
  Critic critic({/*state_dim=*/3, /*action_dim=*/2, /*hidden=*/5});
  Xoshiro256 rng(7);
  InitializeLikeTorchLinear(critic.layout(), critic.params(), rng);
  const Matrix states = RandomMatrix(3, 4, rng, -1, 1);
  Matrix actions = RandomMatrix(2, 4, rng, 0, 1);
  const Matrix dq = RandomMatrix(1, 4, rng, -1, 1);
  Matrix q, dactions;
  critic.ZeroGradients();
  critic.Forward(states, actions, &q);
  critic.Backward(dq, true, &dactions);
  const std::vector<float> analytic = critic.grads();
  auto loss = [&] {
    Matrix out;
    critic.Forward(states, actions, &out);
    return Weighted(out, dq);
  };
  const float h = 1e-3f;
  int checked = 0, at_kink = 0;
  for (std::size_t i = 0; i < critic.params().size(); ++i) {
    const std::optional<double> numeric = CentralDifference(loss, &critic.params()[i], h);
    if (!numeric) {
      ++at_kink;
      continue;
    }
    EXPECT_NEAR(analytic[i], *numeric, 2e-3 + 2e-2 * std::abs(*numeric)) << "parameter " << i;
    checked += *numeric != 0;
  }
  EXPECT_GT(checked, 40);
  EXPECT_LT(at_kink, 8);
  for (int r = 0; r < 2; ++r) {
    for (int c = 0; c < 4; ++c) {
      const std::optional<double> numeric = CentralDifference(loss, &actions(r, c), h);
      if (numeric) {
        EXPECT_NEAR(dactions(r, c), *numeric, 2e-3) << "action " << r << "," << c;
      }
    }
  }
}

TEST(CriticTest, BackwardWithoutParameterGradientsLeavesThemZero) {
  Critic critic({3, 2, 4});
  Xoshiro256 rng(3);
  InitializeLikeTorchLinear(critic.layout(), critic.params(), rng);
  Matrix q, dactions;
  critic.ZeroGradients();
  critic.Forward(RandomMatrix(3, 2, rng, -1, 1), RandomMatrix(2, 2, rng, 0, 1), &q);
  critic.Backward(Matrix::Ones(1, 2), false, &dactions);
  for (float g : critic.grads()) EXPECT_EQ(g, 0.0f);
  EXPECT_EQ(dactions.rows(), 2);
  EXPECT_EQ(dactions.cols(), 2);
}

TEST(DdpgActorTest, BackwardMatchesFiniteDifferences) {
  DdpgActor actor({/*inputs=*/4, /*hidden=*/{6, 5}, /*outputs=*/2});
  Xoshiro256 rng(11);
  InitializeLikeTorchLinear(actor.layout(), actor.params(), rng);
  const Matrix states = RandomMatrix(4, 3, rng, -1, 1);
  const Matrix da = RandomMatrix(2, 3, rng, -1, 1);
  Matrix out;
  actor.ZeroGradients();
  actor.Forward(states, &out);
  for (int i = 0; i < out.size(); ++i) {
    EXPECT_GT(out(i), 0.0f);  // sigmoid outputs
    EXPECT_LT(out(i), 1.0f);
  }
  actor.Backward(da);
  const std::vector<float> analytic = actor.grads();
  auto loss = [&] {
    Matrix o;
    actor.Forward(states, &o);
    return Weighted(o, da);
  };
  const float h = 1e-3f;
  int checked = 0, at_kink = 0;
  for (std::size_t i = 0; i < actor.params().size(); ++i) {
    const std::optional<double> numeric = CentralDifference(loss, &actor.params()[i], h);
    if (!numeric) {
      ++at_kink;
      continue;
    }
    EXPECT_NEAR(analytic[i], *numeric, 1e-3 + 2e-2 * std::abs(*numeric)) << "parameter " << i;
    checked += *numeric != 0;
  }
  EXPECT_GT(checked, 20);
  EXPECT_LT(at_kink, 8);
}

// One input, one neuron, W = 0.4, b = 0, input spikes 1, 1, 1 (T = 3):
//   t1: c = 0.4, v = 0.4, o = 0
//   t2: c = 0.2 + 0.4 = 0.6, v = 0.75 * 0.4 + 0.6 = 0.9, o = 1
//   t3: c = 0.3 + 0.4 = 0.7, v = 0.75 * 0.9 * (1 - 1) + 0.7 = 0.7, o = 1
// action = 2/3. With dL/da = 1, dL/do(t) = 1/3 from the count; every v is
// inside the window |v - 0.5| < 0.5, so z = 1:
//   t3: dV = 1/3, dC = 1/3
//   t2: do = 1/3 - 0.75 * dV3 * v2 = 0.108333 (the reset path), dV = do +
//       0.75 dV3 (1 - o2) = 0.108333, dC = dV + 0.5 dC3 = 0.275
//   t1: do = 1/3 - 0.75 * 0.108333 * 0.4 = 0.300833, dV = 0.300833 + 0.75 *
//       0.108333 = 0.382083, dC = 0.382083 + 0.5 * 0.275 = 0.519583
// dL/dW = dL/db = 0.519583 + 0.275 + 0.333333 = 1.127917.
TEST(SanActorTest, SingleNeuronHandWorked) {
  SanConfig config;
  config.inputs = 1;
  config.hidden = {};
  config.outputs = 1;
  config.timesteps = 3;
  SanActor san(config);
  san.params() = {0.4f, 0.0f};
  const Matrix spikes = Matrix::Ones(1, 3);
  Matrix action;
  san.Forward(spikes, 1, &action);
  EXPECT_NEAR(action(0, 0), 2.0f / 3.0f, 1e-6);
  EXPECT_EQ(san.spikes(0)(0, 0), 0.0f);
  EXPECT_EQ(san.spikes(0)(0, 1), 1.0f);
  EXPECT_EQ(san.spikes(0)(0, 2), 1.0f);
  san.ZeroGradients();
  san.Backward(Matrix::Ones(1, 1));
  EXPECT_NEAR(san.grads()[0], 1.127917f, 1e-5);
  EXPECT_NEAR(san.grads()[1], 1.127917f, 1e-5);
}

// The paper's equations, one neuron at a time, differentiated forward in
// time: for each parameter the tangents dc/dtheta, dv/dtheta and
// do/dtheta = z(v) dv/dtheta run alongside the states. Nothing is shared with
// SanActor but the parameter layout convention.
struct NaiveSan {
  std::vector<int> sizes;                // inputs, hidden..., outputs
  std::vector<std::vector<float>> w, b;  // w[k][j * in + i]
  int timesteps;
  float dc = 0.5f, dv = 0.75f, vth = 0.5f, a1 = 1.0f, a2 = 0.5f;

  // Gradient of L = sum_b sum_j dactions(j, b) * action_j(b) with respect to
  // parameter (layer, is_bias, index).
  double Tangent(const std::vector<std::vector<float>>& spikes_in /* [t][b*in + i] */, int batch,
                 const Matrix& dactions, int layer, bool is_bias, int index) const {
    double total = 0;
    const int layers = static_cast<int>(sizes.size()) - 1;
    for (int s = 0; s < batch; ++s) {
      std::vector<std::vector<double>> c(layers), v(layers), o(layers), dcs(layers), dvs(layers),
          dos(layers);
      for (int k = 0; k < layers; ++k) {
        for (auto* x : {&c[k], &v[k], &o[k], &dcs[k], &dvs[k], &dos[k]}) x->assign(sizes[k + 1], 0);
      }
      std::vector<double> count_tangent(sizes.back(), 0);
      for (int t = 0; t < timesteps; ++t) {
        std::vector<double> below(sizes[0]), dbelow(sizes[0], 0);
        for (int i = 0; i < sizes[0]; ++i) below[i] = spikes_in[t][s * sizes[0] + i];
        for (int k = 0; k < layers; ++k) {
          const int in = sizes[k], out = sizes[k + 1];
          std::vector<double> o_now(out), do_now(out);
          for (int j = 0; j < out; ++j) {
            double drive = b[k][j], ddrive = (k == layer && is_bias && index == j) ? 1 : 0;
            for (int i = 0; i < in; ++i) {
              drive += w[k][j * in + i] * below[i];
              ddrive += w[k][j * in + i] * dbelow[i];
              if (k == layer && !is_bias && index == j * in + i) ddrive += below[i];
            }
            const double c_new = dc * c[k][j] + drive;
            const double dc_new = dc * dcs[k][j] + ddrive;
            const double v_new = dv * v[k][j] * (1 - o[k][j]) + c_new;
            const double dv_new =
                dv * dvs[k][j] * (1 - o[k][j]) - dv * v[k][j] * dos[k][j] + dc_new;
            o_now[j] = v_new > vth ? 1 : 0;
            do_now[j] = (std::abs(v_new - vth) < a2 ? a1 : 0) * dv_new;
            c[k][j] = c_new;
            dcs[k][j] = dc_new;
            v[k][j] = v_new;
            dvs[k][j] = dv_new;
          }
          o[k] = o_now;
          dos[k] = do_now;
          below = o_now;
          dbelow = do_now;
        }
        for (int j = 0; j < sizes.back(); ++j) count_tangent[j] += dbelow[j];
      }
      for (int j = 0; j < sizes.back(); ++j) {
        total += dactions(j, s) * count_tangent[j] / timesteps;
      }
    }
    return total;
  }
};

TEST(SanActorTest, StbpMatchesNaiveForwardModeOnTinyNetwork) {
  SanConfig config;
  config.inputs = 3;
  config.hidden = {4};
  config.outputs = 2;
  config.timesteps = 3;
  SanActor san(config);
  // Hand-set weights: a mix that puts many voltages inside the window.
  const std::vector<float> w0 = {0.9f, -0.3f, 0.4f,  0.2f,  0.6f, -0.5f,
                                 0.7f, 0.5f,  0.25f, -0.4f, 0.8f, 0.3f};
  const std::vector<float> b0 = {0.1f, -0.05f, 0.0f, 0.2f};
  const std::vector<float> w1 = {0.6f, 0.3f, -0.2f, 0.5f, 0.1f, 0.55f, 0.45f, -0.3f};
  const std::vector<float> b1 = {0.05f, 0.15f};
  std::vector<float> p;
  p.insert(p.end(), w0.begin(), w0.end());
  p.insert(p.end(), b0.begin(), b0.end());
  p.insert(p.end(), w1.begin(), w1.end());
  p.insert(p.end(), b1.begin(), b1.end());
  ASSERT_EQ(p.size(), san.params().size());
  san.params() = p;
  // Hand-set input spikes for 2 samples, [t][sample * 3 + input].
  const std::vector<std::vector<float>> in = {
      {1, 0, 1, 0, 1, 1}, {1, 1, 0, 1, 0, 1}, {0, 1, 1, 1, 1, 0}};
  const int batch = 2;
  Matrix spikes(3, 3 * batch);
  for (int t = 0; t < 3; ++t) {
    for (int s = 0; s < batch; ++s) {
      for (int i = 0; i < 3; ++i) spikes(i, t * batch + s) = in[t][s * 3 + i];
    }
  }
  Matrix dactions(2, batch);
  dactions << 0.7f, -1.2f, 0.4f, 0.9f;
  Matrix action;
  san.Forward(spikes, batch, &action);
  san.ZeroGradients();
  san.Backward(dactions);

  NaiveSan naive{{3, 4, 2}, {w0, w1}, {b0, b1}, 3};
  int nonzero = 0;
  for (int k = 0; k < 2; ++k) {
    const LayerSlot& slot = san.layout().layers()[k];
    for (int i = 0; i < slot.inputs * slot.outputs; ++i) {
      const double want = naive.Tangent(in, batch, dactions, k, false, i);
      EXPECT_NEAR(san.grads()[slot.weight_offset + i], want, 1e-5) << "layer " << k << " w " << i;
      nonzero += want != 0;
    }
    for (int j = 0; j < slot.outputs; ++j) {
      const double want = naive.Tangent(in, batch, dactions, k, true, j);
      EXPECT_NEAR(san.grads()[slot.bias_offset + j], want, 1e-5) << "layer " << k << " b " << j;
      nonzero += want != 0;
    }
  }
  // The case must exercise the pseudo-gradient, not pass on all zeros.
  EXPECT_GT(nonzero, 15);
}

TEST(AdamTest, FirstTwoStepsMatchClosedForm) {
  Adam adam({/*learning_rate=*/0.1f}, 2);
  std::vector<float> p = {1.0f, -2.0f};
  adam.Step(p, std::vector<float>{0.5f, -4.0f});
  // Step 1: m_hat = g, v_hat = g^2, so each parameter moves by lr * sign(g).
  EXPECT_NEAR(p[0], 0.9f, 1e-6);
  EXPECT_NEAR(p[1], -1.9f, 1e-6);
  adam.Step(p, std::vector<float>{0.5f, 0.0f});
  // Step 2, parameter 0: m = 0.095, v = 0.0004995; m_hat = 0.5, v_hat = 0.25.
  EXPECT_NEAR(p[0], 0.8f, 1e-6);
  // Parameter 1: m = 0.9 * -0.4 = -0.36 -> m_hat = -0.36 / 0.19; v = 0.999 * 0.016 ->
  // v_hat = 0.015984 / 0.001999.
  const double m_hat = -0.36 / 0.19, v_hat = 0.999 * 0.016 / (1 - 0.999 * 0.999);
  EXPECT_NEAR(p[1], -1.9 - 0.1 * m_hat / (std::sqrt(v_hat) + 1e-8), 1e-5);
}

TEST(SoftUpdateTest, BlendsTowardsSource) {
  std::vector<float> target = {1.0f, 0.0f};
  SoftUpdate(std::vector<float>{3.0f, -1.0f}, 0.25f, target);
  EXPECT_FLOAT_EQ(target[0], 1.5f);
  EXPECT_FLOAT_EQ(target[1], -0.25f);
}

}  // namespace
}  // namespace sddpg::trainer
