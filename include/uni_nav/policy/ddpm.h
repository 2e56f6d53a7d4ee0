// NoMaD's action diffusion without LibTorch: the DDPM scheduler of diffusers 0.11.1 (DDPMScheduler), a seedable
// Gaussian noise source, the denoising loop, and the decoding of the denoised actions into waypoints.
//
// Scheduler (diffusers 0.11.1 scheduling_ddpm.py, the version the reference deployment pins):
// - betas_for_alpha_bar: beta_i = min(1 - abar((i+1)/T) / abar(i/T), 0.999), abar(t) = cos((t + 0.008) / 1.008 *
//   pi / 2)^2, computed in double and stored as float32; alphas = 1 - betas and alphas_cumprod in float32 (the
//   cumulative product is accumulated in double and rounded per element, as torch.cumprod does on the CPU).
// - set_timesteps(n): n = min(T, n); timesteps = arange(0, T, T // n) reversed (T = 10, n = 10: 9, 8, ..., 0). For n
//   that does not divide T this has more than n entries (T = 10, n = 3: 9, 6, 3, 0), as in diffusers.
// - step(): alpha_prod_t_prev = alphas_cumprod[t - 1] (1 at t = 0). 0.11.1 uses t - 1, not t - T // n (later diffusers
//   versions use the previous inference timestep; the two agree when n == T, NoMaD's configuration).
//   x0 = (x - sqrt(1 - abar_t) eps) / sqrt(abar_t) (epsilon), clipped to [-1, 1] with clip_sample;
//   mean = sqrt(abar_prev) beta_t / (1 - abar_t) x0 + sqrt(alpha_t) (1 - abar_prev) / (1 - abar_t) x;
//   x_prev = mean + sqrt(var_t) z for t > 0, var_t = max((1 - abar_prev) / (1 - abar_t) beta_t, 1e-20)
//   (fixed_small); no noise at t = 0. All in float32, in diffusers' operation order.
//
// The noise z is supplied by the caller. GaussianNoise is a reproducible generator (std::mt19937_64 + Box-Muller,
// written here); it is NOT torch.randn: the same seed gives different numbers than PyTorch, so samples match the
// reference in distribution, not value by value.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <random>
#include <string>
#include <vector>

namespace uni_nav {
namespace policy {

/// The scheduler configuration (the "diffusion" record of a NoMaD policy file, docs/policy-export.md).
struct DdpmOptions {
  int num_train_timesteps = 10;                     ///< T, >= 1
  std::string beta_schedule = "squaredcos_cap_v2";  ///< the only schedule supported
  bool clip_sample = true;                          ///< clip the predicted x0 to [-1, 1]
  std::string prediction_type = "epsilon";          ///< "epsilon", "sample" or "v_prediction"
  std::string variance_type = "fixed_small";        ///< "fixed_small" or "fixed_large"
  int num_inference_steps = 10;                     ///< set_timesteps() argument, >= 1

  /// Problems with the options, one message each; empty when valid.
  std::vector<std::string> validate() const;
};

/// Writes n standard normal samples to out.
using NoiseSource = std::function<void(float* out, size_t n)>;
/// The model's prediction (epsilon for prediction_type "epsilon") for `sample` at `timestep`; same size as sample.
using NoisePredictor = std::function<std::vector<float>(const std::vector<float>& sample, int64_t timestep)>;

/// Reproducible standard normal numbers: std::mt19937_64 seeded with `seed`, 53-bit uniforms, Box-Muller (both
/// values of each pair used). Deterministic for a seed on a given platform; NOT torch.randn's sequence.
class GaussianNoise {
 public:
  explicit GaussianNoise(uint64_t seed = 0) { reseed(seed); }
  void reseed(uint64_t seed);
  double next();
  void fill(float* out, size_t n);
  std::vector<float> sample(size_t n);
  /// This generator as a NoiseSource (it refers to *this, which must outlive it).
  NoiseSource source();

 private:
  std::mt19937_64 engine_;
  bool have_spare_ = false;
  double spare_ = 0.0;
};

class DdpmScheduler {
 public:
  /// Throws std::invalid_argument (every problem listed) for invalid options.
  explicit DdpmScheduler(const DdpmOptions& options = DdpmOptions());

  const DdpmOptions& options() const { return options_; }
  const std::vector<float>& betas() const { return betas_; }
  const std::vector<float>& alphas() const { return alphas_; }
  const std::vector<float>& alphasCumprod() const { return alphas_cumprod_; }

  /// diffusers' set_timesteps(n) (the constructor applies options.num_inference_steps). Throws for n < 1.
  void setTimesteps(int num_inference_steps);
  /// The denoising timesteps, descending.
  const std::vector<int64_t>& timesteps() const { return timesteps_; }

  /// alphas_cumprod[t - 1], or 1 at t = 0. Throws std::out_of_range outside [0, T).
  float alphaProdPrev(int64_t t) const;
  /// _get_variance(t) for the configured variance type (fixed_small: clamped to >= 1e-20).
  float variance(int64_t t) const;
  /// The standard deviation of the noise step() adds at t: sqrt(variance(t)), 0 at t = 0.
  float noiseStd(int64_t t) const;

  /// One reverse step on n values: prev_sample = x_{t-1} from model_output (epsilon), the current sample x_t and the
  /// noise z (n values; ignored and may be null at t = 0, required for t > 0). pred_original_sample, when not null,
  /// receives the (clipped) x0. prev_sample may alias sample. Throws std::invalid_argument / std::out_of_range for
  /// null buffers or t outside [0, T).
  void step(const float* model_output, int64_t t, const float* sample, const float* noise, float* prev_sample, size_t n,
            float* pred_original_sample = nullptr) const;
  /// The same on vectors (noise may be empty at t = 0); sizes must match.
  std::vector<float> step(const std::vector<float>& model_output, int64_t t, const std::vector<float>& sample,
                          const std::vector<float>& noise) const;

  /// The reference's denoising loop: x = initial_noise; for t in timesteps(): x = step(predict_eps(x, t), t, x, z)
  /// with z drawn from `noise` (n values per step, only for t > 0, in timestep order, like diffusers' randn per
  /// step). Throws std::invalid_argument when the predictor returns a wrong size.
  std::vector<float> sample(std::vector<float> initial_noise, const NoisePredictor& predict_eps,
                            const NoiseSource& noise) const;
  std::vector<float> sample(std::vector<float> initial_noise, const NoisePredictor& predict_eps,
                            GaussianNoise& noise) const;

 private:
  void checkTimestep(int64_t t, const char* what) const;

  DdpmOptions options_;
  std::vector<float> betas_;
  std::vector<float> alphas_;
  std::vector<float> alphas_cumprod_;
  std::vector<int64_t> timesteps_;
};

/// Per-dimension range the actions were normalised to [-1, 1] with (the policy file's action_stats).
struct ActionStats {
  std::vector<double> min;
  std::vector<double> max;
};
/// NoMaD's released statistics: min (-2.5, -4), max (5, 4).
ActionStats nomadActionStats();

/// unnormalize_data: d = (x + 1) / 2 * (max - min) + min for each value, dimension = index % dims (dims =
/// stats.min.size()). Throws std::invalid_argument for inconsistent stats or a size that is not a multiple of dims.
std::vector<double> unnormalizeDeltas(const std::vector<float>& x, const ActionStats& stats);
/// Cumulative sum over time of [num_samples, len, dims] deltas (np.cumsum(axis=1)): the waypoints, in normalised units.
std::vector<double> cumulativeWaypoints(const std::vector<double>& deltas, int num_samples, int len, int dims);
/// The reference's get_action(): unnormalise the denoised [num_samples, len, dims] actions, then the cumulative sum.
std::vector<double> actionsToWaypoints(const std::vector<float>& x, int num_samples, int len, const ActionStats& stats);

}  // namespace policy
}  // namespace uni_nav
