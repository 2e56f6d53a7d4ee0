// A navigation policy file (GNM, ViNT or NoMaD exported by scripts/export_policy.py, docs/policy-export.md) loaded
// into LibTorch. This header is LibTorch-free: encodings are opaque handles whose tensors live in the .cpp, so users
// of the policy library never compile torch headers.
//
// All image inputs are preprocessed planar float images (3 x H x W, RGB, ImageNet-normalised; see preprocess.h) of
// the model's image size. Every call runs without autograd, in inference mode.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace uni_nav {
namespace policy {

enum class ModelType { kGnm, kVint, kNomad };
const char* toString(ModelType type);

/// A model file that cannot be used: missing, not TorchScript, not a uni_nav policy, wrong kind, broken entry points.
class ModelError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct DiffusionConfig {
  int num_train_timesteps = 10;
  std::string beta_schedule = "squaredcos_cap_v2";
  bool clip_sample = true;
  std::string prediction_type = "epsilon";
  std::string variance_type = "fixed_small";
  int num_inference_steps = 10;
};

/// The metadata record of the file (uni_nav_policy.json).
struct ModelInfo {
  ModelType type = ModelType::kVint;
  int image_width = 0;
  int image_height = 0;
  int context_size = 0;    ///< C: the context holds C + 1 frames
  int len_traj_pred = 0;   ///< L waypoints per prediction
  bool learn_angle = false;
  int encoding_size = 0;
  bool per_frame_encoding = true;  ///< false for GNM: its observation encoder sees the stacked context
  std::array<float, 2> action_min{{-2.5f, -4.0f}};
  std::array<float, 2> action_max{{5.0f, 4.0f}};
  DiffusionConfig diffusion;
  double metric_waypoint_spacing = 0.25;  ///< metres per normalised waypoint unit (exporter's default)
  double frame_spacing_s = 0.25;          ///< time between context frames in training
  bool random_init = false;
  std::string source;
  std::string json;  ///< the raw metadata record
  int frames() const { return context_size + 1; }
  size_t imageFloats() const { return static_cast<size_t>(3) * image_width * image_height; }
};

enum class Optimize { kAuto, kOn, kOff, kFreeze };
/// Parses "auto" / "on" / "off" / "freeze"; false on anything else.
bool parseOptimize(const std::string& text, Optimize* out);

struct LoadOptions {
  std::string device = "cpu";  ///< "cpu" or "cuda" / "cuda:N" when the LibTorch build has CUDA
  /// Threads: `batch_workers` threads each run a share of a batch (the window's goals, the new frames, NoMaD's
  /// samples) with `intra_op_threads` torch intra-op threads each (process-wide). On 2 cores, 2 workers x 1 thread
  /// was about 2x faster than 1 worker x 2 threads (oneDNN parallelises these small images poorly).
  int intra_op_threads = 1;  ///< <= 0 leaves torch's default
  int batch_workers = 2;     ///< >= 1
  /// OpenBLAS threads when torch links OpenBLAS (process-wide; 1 avoids oversubscribing the torch threads). <= 0:
  /// leave it.
  int blas_threads = 1;
  int warmup_runs = 2;  ///< dummy passes through every entry point at load (also checks their shapes)
  /// kOn: freeze the module and apply torch.jit.optimize_for_inference (BatchNorm folded into the convolutions,
  /// oneDNN layouts); kFreeze: freeze only (BatchNorm folded, constants inlined); results stay within 1e-4 of the
  /// exported graph. kAuto: kOn for GNM and ViNT (2x and 1.6x faster on the test machine's window cases), kOff
  /// for NoMaD (neither freezing nor the oneDNN layouts changed its 9-node step beyond the run-to-run spread).
  Optimize optimize = Optimize::kAuto;
  /// NoMaD: when the file has the entry points `diffusion_film` + `predict_noise_film` (export_policy.py writes them),
  /// compute the U-Net's conditioning (timestep embedding + every block's FiLM term) once per conditioning vector for
  /// all timesteps, and run only the convolutions at each denoising step. Same values as `predict_noise` (within
  /// float rounding); false, or a file without them, uses `predict_noise` at every step.
  bool precompute_conditioning = true;
};

/// One encoder output row (E floats), kept on the model's device.
class Encoding {
 public:
  struct Data;  ///< defined where LibTorch is (model.cpp)
  Encoding() = default;
  explicit Encoding(std::shared_ptr<const Data> data) : data_(std::move(data)) {}
  bool valid() const { return static_cast<bool>(data_); }
  const Data* data() const { return data_.get(); }
  std::vector<float> values() const;

 private:
  std::shared_ptr<const Data> data_;
};

/// Output of decode for one goal: distance (policy steps) and L waypoints of (x, y, cos, sin) in normalised units
/// (cumulative; (cos, sin) unit length). NoMaD predictions have no angle: (x, y, 1, 0) is never produced there.
struct RawPrediction {
  float distance = 0.0f;
  std::vector<std::array<float, 4>> waypoints;
};

class PolicyModel {
 public:
  /// Loads and checks a policy file; throws ModelError with the path and the reason.
  static std::unique_ptr<PolicyModel> load(const std::string& path, const LoadOptions& options = LoadOptions());
  ~PolicyModel();
  PolicyModel(const PolicyModel&) = delete;
  PolicyModel& operator=(const PolicyModel&) = delete;

  const ModelInfo& info() const { return info_; }
  const std::string& path() const { return path_; }
  std::string deviceName() const;

  using Image = const float*;  ///< imageFloats() floats

  /// ViNT / NoMaD: one observation token per frame (batched).
  std::vector<Encoding> encodeFrames(const std::vector<Image>& frames);
  /// GNM: the observation encoding of a context stack (frames(), oldest first).
  Encoding encodeContext(const std::vector<Image>& stack);
  /// Goal encodings of several goals against the same current observation: ViNT/NoMaD `current` = the newest frame
  /// only; GNM `current` = the whole stack (frames(), oldest first).
  std::vector<Encoding> encodeGoals(const std::vector<Image>& current, const std::vector<Image>& goals);
  /// The observation encodings of `frames` (ViNT/NoMaD: one per frame; GNM: `frames` is one context stack -> one
  /// encoding) and the goal encodings of `goals` against `current` (as encodeGoals), all shared out over the batch
  /// workers in one go.
  struct Encoded {
    std::vector<Encoding> frames;
    std::vector<Encoding> goals;
  };
  Encoded encodeObservationAndGoals(const std::vector<Image>& frames, const std::vector<Image>& current,
                                    const std::vector<Image>& goals);
  /// GNM / ViNT: one prediction per goal. `context` = frames() per-frame tokens (ViNT) or one encodeContext (GNM).
  std::vector<RawPrediction> decode(const std::vector<Encoding>& context, const std::vector<Encoding>& goals);
  /// NoMaD: the conditioning vector per goal; goals may be invalid Encodings when goal_mask (exploration).
  std::vector<Encoding> condition(const std::vector<Encoding>& context, const std::vector<Encoding>& goals,
                                  bool goal_mask);
  /// NoMaD distance head, one per conditioning vector.
  std::vector<float> distance(const std::vector<Encoding>& cond);
  /// NoMaD noise prediction for `batch` samples of L x 2 floats (row-major) at one timestep, all with `cond`.
  /// With the precomputed conditioning (LoadOptions::precompute_conditioning), the first call for a conditioning
  /// vector computes its FiLM terms for every training timestep; later calls with an equal vector reuse them.
  std::vector<float> predictNoise(const std::vector<float>& samples, int batch, int timestep, const Encoding& cond);
  /// Whether predictNoise runs on the precomputed conditioning (see LoadOptions::precompute_conditioning).
  bool precomputesConditioning() const;

  struct Impl;

 private:
  PolicyModel(std::string path, ModelInfo info, std::unique_ptr<Impl> impl);
  void warmup(int runs);

  std::string path_;
  ModelInfo info_;
  std::unique_ptr<Impl> impl_;
};

/// Parses a metadata record; throws ModelError naming the field.
ModelInfo parseModelInfo(const std::string& json);

}  // namespace policy
}  // namespace uni_nav
