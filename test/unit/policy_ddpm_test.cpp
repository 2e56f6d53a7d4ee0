#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <vector>

#include "uni_nav/policy/ddpm.h"

namespace uni_nav {
namespace policy {
namespace {

constexpr double kPi = 3.14159265358979323846;

// The closed form, computed here independently of the library (double throughout).
double abar(double t) { return std::pow(std::cos((t + 0.008) / 1.008 * kPi / 2.0), 2.0); }
double closedBeta(int i, int T) {
  return std::min(1.0 - abar((i + 1.0) / T) / abar(static_cast<double>(i) / T), 0.999);
}
double closedCumprod(int t, int T) {
  double p = 1.0;
  for (int i = 0; i <= t; ++i) p *= 1.0 - closedBeta(i, T);
  return p;
}

// A hand-written DDPM step in double, from the DDPM paper's posterior (Ho et al. eq. 6-7), with the clip.
double handStep(double eps, int t, double x, double z, int T, bool clip = true) {
  const double ab_t = closedCumprod(t, T);
  const double ab_prev = t > 0 ? closedCumprod(t - 1, T) : 1.0;
  const double beta = closedBeta(t, T);
  double x0 = (x - std::sqrt(1.0 - ab_t) * eps) / std::sqrt(ab_t);
  if (clip) x0 = std::clamp(x0, -1.0, 1.0);
  const double mean =
      std::sqrt(ab_prev) * beta / (1.0 - ab_t) * x0 + std::sqrt(1.0 - beta) * (1.0 - ab_prev) / (1.0 - ab_t) * x;
  const double var = std::max((1.0 - ab_prev) / (1.0 - ab_t) * beta, 1e-20);
  return t > 0 ? mean + std::sqrt(var) * z : mean;
}

TEST(PolicyDdpm, CoefficientsMatchTheClosedForm) {
  const DdpmScheduler s;
  ASSERT_EQ(s.betas().size(), 10u);
  for (int i = 0; i < 10; ++i) {
    EXPECT_FLOAT_EQ(s.betas()[i], static_cast<float>(closedBeta(i, 10))) << i;
    EXPECT_FLOAT_EQ(s.alphas()[i], 1.0f - static_cast<float>(closedBeta(i, 10))) << i;
    EXPECT_NEAR(s.alphasCumprod()[i], closedCumprod(i, 10), 2e-7 * std::max(1.0, closedCumprod(i, 10))) << i;
  }
  // The last beta is capped at max_beta = 0.999 (alpha_bar(1) = cos(pi/2)^2 ~ 0).
  EXPECT_FLOAT_EQ(s.betas()[9], 0.999f);
  // Values printed by PyTorch 1.13.1 (float32) for the same schedule: betas and alphas_cumprod (whose cumulative
  // product torch accumulates in double on the CPU).
  const float torch_betas[10] = {0.0279072635f, 0.0754936337f, 0.124395989f, 0.177189529f, 0.237281531f,
                                 0.309883446f,  0.404003143f,  0.536998153f, 0.74382937f,  0.999000013f};
  const float torch_cumprod[10] = {0.972092748f, 0.898705959f, 0.786910534f,  0.647478223f,  0.493843585f,
                                   0.340809613f, 0.203121468f, 0.0940456092f, 0.0240917243f, 2.40914142e-05f};
  for (int i = 0; i < 10; ++i) {
    EXPECT_EQ(s.betas()[i], torch_betas[i]) << i;
    EXPECT_EQ(s.alphasCumprod()[i], torch_cumprod[i]) << i;
  }
  // Variance (fixed_small): beta_tilde, clamped at 1e-20 (t = 0 gives 0 before the clamp).
  EXPECT_FLOAT_EQ(s.variance(0), 1e-20f);
  EXPECT_EQ(s.noiseStd(0), 0.0f);
  for (int t = 1; t < 10; ++t) {
    const double bt = (1.0 - closedCumprod(t - 1, 10)) / (1.0 - closedCumprod(t, 10)) * closedBeta(t, 10);
    EXPECT_NEAR(s.variance(t), bt, 1e-6) << t;
    EXPECT_NEAR(s.noiseStd(t), std::sqrt(bt), 1e-6) << t;
  }
  EXPECT_EQ(s.alphaProdPrev(0), 1.0f);
  EXPECT_EQ(s.alphaProdPrev(5), s.alphasCumprod()[4]);
  EXPECT_THROW(s.alphaProdPrev(10), std::out_of_range);
  EXPECT_THROW(s.variance(-1), std::out_of_range);
}

TEST(PolicyDdpm, TimestepsLikeDiffusers0111) {
  DdpmScheduler s;
  EXPECT_EQ(s.timesteps(), (std::vector<int64_t>{9, 8, 7, 6, 5, 4, 3, 2, 1, 0}));
  s.setTimesteps(5);
  EXPECT_EQ(s.timesteps(), (std::vector<int64_t>{8, 6, 4, 2, 0}));
  s.setTimesteps(3);  // arange(0, 10, 3): four steps, as diffusers does
  EXPECT_EQ(s.timesteps(), (std::vector<int64_t>{9, 6, 3, 0}));
  s.setTimesteps(50);  // min(T, n)
  EXPECT_EQ(s.timesteps().size(), 10u);
  EXPECT_THROW(s.setTimesteps(0), std::invalid_argument);
  // 0.11.1 takes alphas_cumprod[t - 1] as the previous value whatever the step ratio.
  s.setTimesteps(5);
  EXPECT_EQ(s.alphaProdPrev(8), s.alphasCumprod()[7]);
}

TEST(PolicyDdpm, OneStepEqualsHandComputation) {
  const DdpmScheduler s;
  const std::vector<float> x = {0.3f, -0.8f, 1.7f, -2.2f, 0.0f};
  const std::vector<float> eps = {0.1f, 0.5f, -0.4f, 1.2f, -0.05f};
  const std::vector<float> z = {0.7f, -1.1f, 0.2f, 0.0f, 2.0f};
  for (int t : {9, 5, 1}) {
    const std::vector<float> out = s.step(eps, t, x, z);
    for (size_t i = 0; i < x.size(); ++i)
      EXPECT_NEAR(out[i], handStep(eps[i], t, x[i], z[i], 10), 2e-5) << t << " " << i;
  }
  // In place (prev_sample aliasing sample) gives the same numbers.
  std::vector<float> inplace = x;
  s.step(eps.data(), 4, inplace.data(), z.data(), inplace.data(), inplace.size());
  EXPECT_EQ(inplace, s.step(eps, 4, x, z));
  // x0 output.
  std::vector<float> prev(x.size()), x0(x.size());
  s.step(eps.data(), 3, x.data(), z.data(), prev.data(), x.size(), x0.data());
  const double ab3 = closedCumprod(3, 10);
  for (size_t i = 0; i < x.size(); ++i)
    EXPECT_NEAR(x0[i], std::clamp((x[i] - std::sqrt(1 - ab3) * eps[i]) / std::sqrt(ab3), -1.0, 1.0), 1e-5);
}

TEST(PolicyDdpm, ClipSample) {
  DdpmOptions o;
  const DdpmScheduler clipped(o);
  o.clip_sample = false;
  const DdpmScheduler unclipped(o);
  // Large |x0|: with the clip x0 = +-1; without, the step follows the unclipped x0.
  const std::vector<float> x = {3.0f, -3.0f, 0.2f};
  const std::vector<float> eps = {-2.0f, 2.0f, 0.0f};
  const std::vector<float> z(3, 0.0f);
  std::vector<float> prev(3), x0c(3), x0u(3);
  clipped.step(eps.data(), 2, x.data(), z.data(), prev.data(), 3, x0c.data());
  EXPECT_EQ(x0c[0], 1.0f);
  EXPECT_EQ(x0c[1], -1.0f);
  for (size_t i = 0; i < 3; ++i) EXPECT_NEAR(prev[i], handStep(eps[i], 2, x[i], 0.0, 10, true), 2e-5);
  unclipped.step(eps.data(), 2, x.data(), z.data(), prev.data(), 3, x0u.data());
  EXPECT_GT(x0u[0], 1.0f);
  EXPECT_LT(x0u[1], -1.0f);
  EXPECT_EQ(x0u[2], x0c[2]);  // inside [-1, 1] nothing changes
  for (size_t i = 0; i < 3; ++i) EXPECT_NEAR(prev[i], handStep(eps[i], 2, x[i], 0.0, 10, false), 2e-5);
}

TEST(PolicyDdpm, TimestepZeroAddsNoNoise) {
  const DdpmScheduler s;
  const std::vector<float> x = {0.5f, -0.25f};
  const std::vector<float> eps = {0.1f, -0.3f};
  const std::vector<float> a = s.step(eps, 0, x, {});
  const std::vector<float> b = s.step(eps, 0, x, {100.0f, -100.0f});
  EXPECT_EQ(a, b);
  for (size_t i = 0; i < 2; ++i) EXPECT_NEAR(a[i], handStep(eps[i], 0, x[i], 0.0, 10), 1e-5);
  // For t > 0 the noise is required and it matters.
  EXPECT_THROW(s.step(eps, 1, x, {}), std::invalid_argument);
  EXPECT_THROW(s.step(eps.data(), 1, x.data(), nullptr, std::vector<float>(2).data(), 2), std::invalid_argument);
  EXPECT_NE(s.step(eps, 1, x, {0.0f, 0.0f}), s.step(eps, 1, x, {1.0f, 1.0f}));
  EXPECT_THROW(s.step(eps, 10, x, {0.0f, 0.0f}), std::out_of_range);
  EXPECT_THROW(s.step({0.0f}, 1, x, {0.0f, 0.0f}), std::invalid_argument);
}

TEST(PolicyDdpm, FullLoopMatchesHandLoopAndTorch) {
  const DdpmScheduler s;
  const int n = 16;
  std::vector<float> x0(n);
  for (int i = 0; i < n; ++i) x0[i] = static_cast<float>(std::cos(0.37 * i + 0.1) * 1.5);
  // A tiny deterministic predictor and a deterministic noise sequence (one call per step with t > 0).
  auto predictor = [](const std::vector<float>& x, int64_t t) {
    std::vector<float> e(x.size());
    for (size_t i = 0; i < x.size(); ++i) e[i] = 0.3f * x[i] + static_cast<float>(0.05 * static_cast<double>(t) - 0.2);
    return e;
  };
  std::vector<int64_t> noise_steps;
  int64_t current_t = 9;
  std::vector<int64_t> predicted;
  auto recording_predictor = [&](const std::vector<float>& x, int64_t t) {
    predicted.push_back(t);
    current_t = t;
    return predictor(x, t);
  };
  NoiseSource noise = [&](float* out, size_t m) {
    noise_steps.push_back(current_t);
    for (size_t i = 0; i < m; ++i)
      out[i] = static_cast<float>(std::sin(1.3 * static_cast<double>(i) + 0.7 * static_cast<double>(current_t)));
  };
  const std::vector<float> out = s.sample(x0, recording_predictor, noise);
  EXPECT_EQ(predicted, (std::vector<int64_t>{9, 8, 7, 6, 5, 4, 3, 2, 1, 0}));
  EXPECT_EQ(noise_steps, (std::vector<int64_t>{9, 8, 7, 6, 5, 4, 3, 2, 1}));  // none at t = 0

  // The same loop by hand, in double.
  std::vector<double> h(x0.begin(), x0.end());
  for (int t = 9; t >= 0; --t) {
    for (int i = 0; i < n; ++i) {
      const double eps = 0.3 * h[i] + (0.05 * t - 0.2);
      h[i] = handStep(eps, t, h[i], std::sin(1.3 * i + 0.7 * t), 10);
    }
  }
  for (int i = 0; i < n; ++i) EXPECT_NEAR(out[i], h[i], 1e-4) << i;

  // The same loop printed by PyTorch 1.13.1 in float32 following diffusers 0.11.1's step() line by line.
  const float torch_out[16] = {-0.323148012f,  -0.022281222f, 0.407758027f,  0.538460195f,
                               -0.0436729454f, -0.420507997f, 0.0183485877f, 0.403236538f,
                               0.302216291f,   -0.095559746f, -0.485849351f, 0.116752639f,
                               0.441560358f,   0.253360659f,  -0.125859126f, -0.402963281f};
  for (int i = 0; i < n; ++i) EXPECT_NEAR(out[i], torch_out[i], 2e-6) << i;
}

TEST(PolicyDdpm, SamplerValidatesThePredictor) {
  const DdpmScheduler s;
  GaussianNoise g(1);
  EXPECT_THROW(s.sample(
                   std::vector<float>(4), [](const std::vector<float>&, int64_t) { return std::vector<float>(3); }, g),
               std::invalid_argument);
  EXPECT_THROW(s.sample(std::vector<float>(4), NoisePredictor(), g), std::invalid_argument);
}

TEST(PolicyDdpm, GaussianNoiseIsSeededAndNormal) {
  GaussianNoise a(42), b(42), c(43);
  const std::vector<float> va = a.sample(1001);
  const std::vector<float> vb = b.sample(1001);
  const std::vector<float> vc = c.sample(1001);
  EXPECT_EQ(va, vb);
  EXPECT_NE(va, vc);
  a.reseed(42);
  EXPECT_EQ(a.sample(1001), va);
  // Moments of 200k samples.
  GaussianNoise g(7);
  const int n = 200000;
  double sum = 0.0, sum2 = 0.0, sum4 = 0.0;
  int within1 = 0;
  for (int i = 0; i < n; ++i) {
    const double v = g.next();
    ASSERT_TRUE(std::isfinite(v));
    sum += v;
    sum2 += v * v;
    sum4 += v * v * v * v;
    within1 += std::abs(v) < 1.0;
  }
  const double mean = sum / n;
  const double var = sum2 / n - mean * mean;
  EXPECT_NEAR(mean, 0.0, 0.01);
  EXPECT_NEAR(var, 1.0, 0.01);
  EXPECT_NEAR(sum4 / n, 3.0, 0.06);  // kurtosis of a normal
  EXPECT_NEAR(static_cast<double>(within1) / n, 0.6827, 0.005);

  // The whole sampler is reproducible for a seed.
  const DdpmScheduler s;
  auto eps = [](const std::vector<float>& x, int64_t) { return x; };
  GaussianNoise n1(5), n2(5);
  const std::vector<float> init = GaussianNoise(9).sample(16);
  EXPECT_EQ(s.sample(init, eps, n1), s.sample(init, eps, n2));
}

TEST(PolicyDdpm, RejectsUnsupportedOptions) {
  DdpmOptions o;
  EXPECT_TRUE(o.validate().empty());
  o.beta_schedule = "linear";
  o.prediction_type = "x";
  o.variance_type = "learned";
  o.num_train_timesteps = 0;
  o.num_inference_steps = 0;
  EXPECT_EQ(o.validate().size(), 5u);
  try {
    DdpmScheduler s(o);
    ADD_FAILURE() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("beta_schedule"), std::string::npos) << e.what();
  }
  // The other supported prediction types and variance.
  DdpmOptions v;
  v.prediction_type = "sample";
  v.variance_type = "fixed_large";
  const DdpmScheduler sample_type(v);
  EXPECT_EQ(sample_type.variance(3), sample_type.betas()[3]);
  std::vector<float> prev(1), x0(1);
  const float m = 0.25f, x = 0.9f, z = 0.0f;
  sample_type.step(&m, 3, &x, &z, prev.data(), 1, x0.data());
  EXPECT_EQ(x0[0], 0.25f);
  v.prediction_type = "v_prediction";
  const DdpmScheduler vpred(v);
  vpred.step(&m, 3, &x, &z, prev.data(), 1, x0.data());
  const double ab = vpred.alphasCumprod()[3];
  EXPECT_NEAR(x0[0], std::sqrt(ab) * 0.9 - std::sqrt(1 - ab) * 0.25, 1e-6);
}

TEST(PolicyDdpm, ActionsToWaypoints) {
  const ActionStats stats = nomadActionStats();
  // Two samples of three steps: x = -1 -> min, x = 1 -> max, x = 0 -> the midpoint.
  const std::vector<float> x = {-1.0f, -1.0f, 1.0f, 1.0f,  0.0f, 0.0f,    // sample 0
                                0.5f,  -0.5f, 0.5f, -0.5f, 0.5f, -0.5f};  // sample 1
  const std::vector<double> d = unnormalizeDeltas(x, stats);
  EXPECT_DOUBLE_EQ(d[0], -2.5);
  EXPECT_DOUBLE_EQ(d[1], -4.0);
  EXPECT_DOUBLE_EQ(d[2], 5.0);
  EXPECT_DOUBLE_EQ(d[3], 4.0);
  EXPECT_DOUBLE_EQ(d[4], 1.25);
  EXPECT_DOUBLE_EQ(d[5], 0.0);
  const std::vector<double> w = actionsToWaypoints(x, 2, 3, stats);
  const std::vector<double> expected = {-2.5, -4.0, 2.5, 0.0, 3.75, 0.0, 3.125, -2.0, 6.25, -4.0, 9.375, -6.0};
  ASSERT_EQ(w.size(), expected.size());
  for (size_t i = 0; i < w.size(); ++i) EXPECT_DOUBLE_EQ(w[i], expected[i]) << i;
  EXPECT_THROW(unnormalizeDeltas({1.0f, 2.0f, 3.0f}, stats), std::invalid_argument);
  EXPECT_THROW(unnormalizeDeltas(x, ActionStats{{1.0}, {1.0, 2.0}}), std::invalid_argument);
  EXPECT_THROW(cumulativeWaypoints(d, 2, 4, 2), std::invalid_argument);
}

}  // namespace
}  // namespace policy
}  // namespace uni_nav
