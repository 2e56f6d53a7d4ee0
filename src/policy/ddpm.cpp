#include "uni_nav/policy/ddpm.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <utility>

namespace uni_nav {
namespace policy {

namespace {

constexpr double kPi = 3.14159265358979323846;

// diffusers betas_for_alpha_bar's alpha_bar (Python floats: double).
double alphaBar(double time_step) {
  const double c = std::cos((time_step + 0.008) / 1.008 * kPi / 2);
  return c * c;
}

std::string joinProblems(const char* what, const std::vector<std::string>& problems) {
  std::string message = what;
  for (const std::string& p : problems) message += " " + p + ";";
  if (!problems.empty()) message.pop_back();
  return message;
}

}  // namespace

// --- GaussianNoise. --------------------------------------------------------------------------------------------------

void GaussianNoise::reseed(uint64_t seed) {
  engine_.seed(seed);
  have_spare_ = false;
  spare_ = 0.0;
}

double GaussianNoise::next() {
  if (have_spare_) {
    have_spare_ = false;
    return spare_;
  }
  // u1 in (0, 1] (log is finite), u2 in [0, 1), both with 53 random bits.
  constexpr double kScale = 1.0 / 9007199254740992.0;  // 2^-53
  const double u1 = (static_cast<double>(engine_() >> 11) + 1.0) * kScale;
  const double u2 = static_cast<double>(engine_() >> 11) * kScale;
  const double r = std::sqrt(-2.0 * std::log(u1));
  const double a = 2.0 * kPi * u2;
  spare_ = r * std::sin(a);
  have_spare_ = true;
  return r * std::cos(a);
}

void GaussianNoise::fill(float* out, size_t n) {
  for (size_t i = 0; i < n; ++i) out[i] = static_cast<float>(next());
}

std::vector<float> GaussianNoise::sample(size_t n) {
  std::vector<float> out(n);
  fill(out.data(), n);
  return out;
}

NoiseSource GaussianNoise::source() {
  return [this](float* out, size_t n) { fill(out, n); };
}

// --- Options. --------------------------------------------------------------------------------------------------------

std::vector<std::string> DdpmOptions::validate() const {
  std::vector<std::string> problems;
  if (num_train_timesteps < 1)
    problems.push_back("num_train_timesteps must be >= 1 (got " + std::to_string(num_train_timesteps) + ")");
  if (num_inference_steps < 1)
    problems.push_back("num_inference_steps must be >= 1 (got " + std::to_string(num_inference_steps) + ")");
  if (beta_schedule != "squaredcos_cap_v2")
    problems.push_back("beta_schedule must be \"squaredcos_cap_v2\" (got \"" + beta_schedule + "\")");
  if (prediction_type != "epsilon" && prediction_type != "sample" && prediction_type != "v_prediction")
    problems.push_back("prediction_type must be \"epsilon\", \"sample\" or \"v_prediction\" (got \"" + prediction_type +
                       "\")");
  if (variance_type != "fixed_small" && variance_type != "fixed_large")
    problems.push_back("variance_type must be \"fixed_small\" or \"fixed_large\" (got \"" + variance_type + "\")");
  return problems;
}

// --- Scheduler. ------------------------------------------------------------------------------------------------------

DdpmScheduler::DdpmScheduler(const DdpmOptions& options) : options_(options) {
  const std::vector<std::string> problems = options_.validate();
  if (!problems.empty()) throw std::invalid_argument(joinProblems("invalid DdpmOptions:", problems));
  const int T = options_.num_train_timesteps;
  betas_.resize(static_cast<size_t>(T));
  alphas_.resize(static_cast<size_t>(T));
  alphas_cumprod_.resize(static_cast<size_t>(T));
  double cumulative = 1.0;  // torch.cumprod on the CPU accumulates float in double
  for (int i = 0; i < T; ++i) {
    const double t1 = static_cast<double>(i) / T;
    const double t2 = static_cast<double>(i + 1) / T;
    betas_[static_cast<size_t>(i)] = static_cast<float>(std::min(1 - alphaBar(t2) / alphaBar(t1), 0.999));
    alphas_[static_cast<size_t>(i)] = 1.0f - betas_[static_cast<size_t>(i)];
    cumulative *= static_cast<double>(alphas_[static_cast<size_t>(i)]);
    alphas_cumprod_[static_cast<size_t>(i)] = static_cast<float>(cumulative);
  }
  setTimesteps(options_.num_inference_steps);
}

void DdpmScheduler::setTimesteps(int num_inference_steps) {
  if (num_inference_steps < 1)
    throw std::invalid_argument("DdpmScheduler::setTimesteps: num_inference_steps must be >= 1 (got " +
                                std::to_string(num_inference_steps) + ")");
  const int T = options_.num_train_timesteps;
  const int n = std::min(T, num_inference_steps);
  const int ratio = T / n;
  timesteps_.clear();
  for (int t = 0; t < T; t += ratio) timesteps_.push_back(t);
  std::reverse(timesteps_.begin(), timesteps_.end());
}

void DdpmScheduler::checkTimestep(int64_t t, const char* what) const {
  if (t < 0 || t >= options_.num_train_timesteps)
    throw std::out_of_range(std::string("DdpmScheduler::") + what + ": timestep " + std::to_string(t) +
                            " outside [0, " + std::to_string(options_.num_train_timesteps) + ")");
}

float DdpmScheduler::alphaProdPrev(int64_t t) const {
  checkTimestep(t, "alphaProdPrev");
  return t > 0 ? alphas_cumprod_[static_cast<size_t>(t - 1)] : 1.0f;
}

float DdpmScheduler::variance(int64_t t) const {
  checkTimestep(t, "variance");
  const float alpha_prod_t = alphas_cumprod_[static_cast<size_t>(t)];
  const float alpha_prod_t_prev = alphaProdPrev(t);
  const float beta_t = betas_[static_cast<size_t>(t)];
  if (options_.variance_type == "fixed_large") return beta_t;
  const float v = (1.0f - alpha_prod_t_prev) / (1.0f - alpha_prod_t) * beta_t;
  return std::max(v, 1e-20f);
}

float DdpmScheduler::noiseStd(int64_t t) const {
  checkTimestep(t, "noiseStd");
  return t > 0 ? std::sqrt(variance(t)) : 0.0f;
}

void DdpmScheduler::step(const float* model_output, int64_t t, const float* sample, const float* noise,
                         float* prev_sample, size_t n, float* pred_original_sample) const {
  checkTimestep(t, "step");
  if (n == 0) return;
  if (model_output == nullptr || sample == nullptr || prev_sample == nullptr)
    throw std::invalid_argument("DdpmScheduler::step: null model_output, sample or prev_sample buffer");
  if (t > 0 && noise == nullptr)
    throw std::invalid_argument("DdpmScheduler::step: timestep " + std::to_string(t) + " > 0 needs noise");

  const size_t ti = static_cast<size_t>(t);
  const float alpha_prod_t = alphas_cumprod_[ti];
  const float alpha_prod_t_prev = alphaProdPrev(t);
  const float beta_prod_t = 1.0f - alpha_prod_t;
  const float beta_prod_t_prev = 1.0f - alpha_prod_t_prev;
  const float sqrt_alpha_prod_t = std::sqrt(alpha_prod_t);
  const float sqrt_beta_prod_t = std::sqrt(beta_prod_t);
  const float x0_coeff = (std::sqrt(alpha_prod_t_prev) * betas_[ti]) / beta_prod_t;
  const float sample_coeff = std::sqrt(alphas_[ti]) * beta_prod_t_prev / beta_prod_t;
  const float std_dev = t > 0 ? std::sqrt(variance(t)) : 0.0f;
  const bool epsilon = options_.prediction_type == "epsilon";
  const bool v_prediction = options_.prediction_type == "v_prediction";

  for (size_t i = 0; i < n; ++i) {
    const float x = sample[i];
    const float m = model_output[i];
    float x0 = 0.0f;
    if (epsilon)
      x0 = (x - sqrt_beta_prod_t * m) / sqrt_alpha_prod_t;
    else if (v_prediction)
      x0 = sqrt_alpha_prod_t * x - sqrt_beta_prod_t * m;
    else
      x0 = m;
    if (options_.clip_sample) x0 = std::min(std::max(x0, -1.0f), 1.0f);
    float prev = x0_coeff * x0 + sample_coeff * x;
    if (t > 0) prev = prev + std_dev * noise[i];
    if (pred_original_sample != nullptr) pred_original_sample[i] = x0;
    prev_sample[i] = prev;
  }
}

std::vector<float> DdpmScheduler::step(const std::vector<float>& model_output, int64_t t,
                                       const std::vector<float>& sample, const std::vector<float>& noise) const {
  if (model_output.size() != sample.size())
    throw std::invalid_argument("DdpmScheduler::step: model_output has " + std::to_string(model_output.size()) +
                                " values, sample " + std::to_string(sample.size()));
  if (!(t == 0 && noise.empty()) && noise.size() != sample.size())
    throw std::invalid_argument("DdpmScheduler::step: noise has " + std::to_string(noise.size()) + " values, sample " +
                                std::to_string(sample.size()) + (t > 0 ? "" : " (it may be empty at t = 0)"));
  std::vector<float> out(sample.size());
  step(model_output.data(), t, sample.data(), noise.empty() ? nullptr : noise.data(), out.data(), sample.size());
  return out;
}

std::vector<float> DdpmScheduler::sample(std::vector<float> x, const NoisePredictor& predict_eps,
                                         const NoiseSource& noise) const {
  if (!predict_eps) throw std::invalid_argument("DdpmScheduler::sample: no noise predictor");
  if (!noise) throw std::invalid_argument("DdpmScheduler::sample: no noise source");
  const size_t n = x.size();
  std::vector<float> z(n);
  std::vector<float> next(n);
  for (int64_t t : timesteps_) {
    const std::vector<float> eps = predict_eps(x, t);
    if (eps.size() != n)
      throw std::invalid_argument("DdpmScheduler::sample: the predictor returned " + std::to_string(eps.size()) +
                                  " values for a sample of " + std::to_string(n) + " at timestep " + std::to_string(t));
    if (t > 0) noise(z.data(), n);
    step(eps.data(), t, x.data(), t > 0 ? z.data() : nullptr, next.data(), n);
    x.swap(next);
  }
  return x;
}

std::vector<float> DdpmScheduler::sample(std::vector<float> initial_noise, const NoisePredictor& predict_eps,
                                         GaussianNoise& noise) const {
  return sample(std::move(initial_noise), predict_eps, noise.source());
}

// --- Actions. --------------------------------------------------------------------------------------------------------

ActionStats nomadActionStats() { return ActionStats{{-2.5, -4.0}, {5.0, 4.0}}; }

std::vector<double> unnormalizeDeltas(const std::vector<float>& x, const ActionStats& stats) {
  const size_t dims = stats.min.size();
  if (dims == 0 || stats.max.size() != dims)
    throw std::invalid_argument("unnormalizeDeltas: action_stats min and max must have the same size >= 1 (got " +
                                std::to_string(stats.min.size()) + " and " + std::to_string(stats.max.size()) + ")");
  if (x.size() % dims != 0)
    throw std::invalid_argument("unnormalizeDeltas: " + std::to_string(x.size()) +
                                " values are not a multiple of the " + std::to_string(dims) + " action dimensions");
  std::vector<double> out(x.size());
  for (size_t i = 0; i < x.size(); ++i) {
    const size_t d = i % dims;
    // (ndata + 1) / 2 in float32 (the numpy array of the denoised actions), then float64 with the stats.
    const float half = (x[i] + 1.0f) / 2.0f;
    out[i] = static_cast<double>(half) * (stats.max[d] - stats.min[d]) + stats.min[d];
  }
  return out;
}

std::vector<double> cumulativeWaypoints(const std::vector<double>& deltas, int num_samples, int len, int dims) {
  if (num_samples < 0 || len < 0 || dims < 1 ||
      deltas.size() != static_cast<size_t>(num_samples) * static_cast<size_t>(len) * static_cast<size_t>(dims))
    throw std::invalid_argument("cumulativeWaypoints: " + std::to_string(deltas.size()) + " values do not form [" +
                                std::to_string(num_samples) + ", " + std::to_string(len) + ", " + std::to_string(dims) +
                                "]");
  std::vector<double> out(deltas.size());
  for (int s = 0; s < num_samples; ++s) {
    for (int d = 0; d < dims; ++d) {
      double sum = 0.0;
      for (int k = 0; k < len; ++k) {
        const size_t i = (static_cast<size_t>(s) * len + k) * dims + d;
        sum += deltas[i];
        out[i] = sum;
      }
    }
  }
  return out;
}

std::vector<double> actionsToWaypoints(const std::vector<float>& x, int num_samples, int len,
                                       const ActionStats& stats) {
  return cumulativeWaypoints(unnormalizeDeltas(x, stats), num_samples, len, static_cast<int>(stats.min.size()));
}

}  // namespace policy
}  // namespace uni_nav
