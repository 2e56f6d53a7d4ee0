// LibTorch side of the policy library: the only translation unit (with its tests) that includes torch headers.
#include "uni_nav/policy/model.h"

#include <dlfcn.h>
#include <ATen/Parallel.h>
#include <torch/cuda.h>
#include <torch/script.h>

#include <cstring>
#include <fstream>
#include <functional>
#include <future>
#include <nlohmann/json.hpp>
#include <sstream>
#include <utility>

namespace uni_nav {
namespace policy {

const char* toString(ModelType type) {
  switch (type) {
    case ModelType::kGnm: return "gnm";
    case ModelType::kVint: return "vint";
    case ModelType::kNomad: return "nomad";
  }
  return "unknown";
}

struct Encoding::Data {
  at::Tensor row;  ///< [E]
};

std::vector<float> Encoding::values() const {
  if (!data_) return {};
  at::Tensor t = data_->row.to(at::kCPU).contiguous();
  return std::vector<float>(t.data_ptr<float>(), t.data_ptr<float>() + t.numel());
}

struct PolicyModel::Impl {
  torch::jit::Module module;
  c10::Device device{c10::kCPU};
  int workers = 1;
  /// NoMaD's precomputed conditioning: on, and the conditioning vector + its [T, F] FiLM rows last computed.
  bool film = false;
  at::Tensor film_cond, film_rows;

  /// Runs the jobs, up to `workers` at a time: the last on the calling thread, the others on threads that use the
  /// process's intra-op thread count and inference mode. Exceptions are rethrown here.
  void run(std::vector<std::function<void()>>& jobs) {
    if (jobs.empty()) return;
    std::vector<std::future<void>> others;
    for (size_t i = 0; i + 1 < jobs.size(); ++i)
      others.push_back(std::async(std::launch::async, [&job = jobs[i]] {
        at::init_num_threads();
        c10::InferenceMode guard;
        job();
      }));
    {
      c10::InferenceMode guard;
      jobs.back()();
    }
    for (auto& f : others) f.get();
  }
};

namespace {

constexpr char kMetadataName[] = "uni_nav_policy.json";

ModelError error(const std::string& path, const std::string& what) { return ModelError(path + ": " + what); }

template <typename T>
T field(const nlohmann::json& j, const char* name) {
  auto it = j.find(name);
  if (it == j.end()) throw ModelError(std::string("metadata field '") + name + "' is missing");
  try {
    return it->get<T>();
  } catch (const std::exception& e) {
    throw ModelError(std::string("metadata field '") + name + "' has the wrong type: " + e.what());
  }
}

/// OpenBLAS (when torch is linked against it) runs its own thread pool under torch's: pin it, if present.
void setBlasThreads(int n) {
  if (n <= 0) return;
  using SetThreads = void (*)(int);
  if (auto f = reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"))) f(n);
}

at::Tensor stackImages(const std::vector<PolicyModel::Image>& images, const ModelInfo& info, c10::Device device,
                       int frames_per_item = 1) {
  const int64_t n = static_cast<int64_t>(images.size()) / frames_per_item;
  at::Tensor t = at::empty({n, 3 * frames_per_item, info.image_height, info.image_width}, at::kFloat);
  float* dst = t.data_ptr<float>();
  for (const PolicyModel::Image img : images) {
    std::memcpy(dst, img, info.imageFloats() * sizeof(float));
    dst += info.imageFloats();
  }
  return t.to(device);
}

/// The [N, E] tensor of a batch of encodings.
at::Tensor rowsTensor(const std::vector<Encoding>& encodings, const char* what) {
  std::vector<at::Tensor> rows;
  rows.reserve(encodings.size());
  for (const Encoding& e : encodings) {
    if (!e.valid()) throw ModelError(std::string("invalid (empty) ") + what + " encoding");
    rows.push_back(e.data()->row);
  }
  return at::stack(rows);
}

/// Splits an encoder's [N, E] output into N encodings (views of the same storage).
std::vector<Encoding> rowsOf(const at::Tensor& t, int encoding_size, const char* what) {
  if (t.dim() != 2 || t.size(1) != encoding_size)
    throw ModelError(std::string(what) + " returned shape " + c10::str(t.sizes()) + ", expected [N, " +
                     std::to_string(encoding_size) + "]");
  std::vector<Encoding> out;
  out.reserve(t.size(0));
  for (int64_t i = 0; i < t.size(0); ++i) {
    auto d = std::make_shared<Encoding::Data>();
    d->row = t[i];
    out.emplace_back(std::move(d));
  }
  return out;
}

}  // namespace

bool parseOptimize(const std::string& text, Optimize* out) {
  if (text == "auto") *out = Optimize::kAuto;
  else if (text == "on") *out = Optimize::kOn;
  else if (text == "off") *out = Optimize::kOff;
  else if (text == "freeze") *out = Optimize::kFreeze;
  else return false;
  return true;
}

ModelInfo parseModelInfo(const std::string& text) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const std::exception& e) {
    throw ModelError(std::string("metadata is not valid JSON: ") + e.what());
  }
  if (!j.is_object() || j.value("format", "") != "uni_nav_policy")
    throw ModelError("metadata 'format' is not \"uni_nav_policy\"");
  if (field<int>(j, "format_version") != 1)
    throw ModelError("metadata format_version " + std::to_string(field<int>(j, "format_version")) +
                     " is not supported (this build reads 1)");
  ModelInfo info;
  const std::string type = field<std::string>(j, "model_type");
  if (type == "gnm") info.type = ModelType::kGnm;
  else if (type == "vint") info.type = ModelType::kVint;
  else if (type == "nomad") info.type = ModelType::kNomad;
  else throw ModelError("unknown model_type '" + type + "' (gnm, vint or nomad)");
  const auto size = field<std::vector<int>>(j, "image_size");
  if (size.size() != 2 || size[0] <= 0 || size[1] <= 0) throw ModelError("metadata image_size must be [W, H] > 0");
  info.image_width = size[0];
  info.image_height = size[1];
  info.context_size = field<int>(j, "context_size");
  info.len_traj_pred = field<int>(j, "len_traj_pred");
  info.learn_angle = field<bool>(j, "learn_angle");
  info.encoding_size = field<int>(j, "encoding_size");
  info.per_frame_encoding = field<bool>(j, "per_frame_encoding");
  if (info.context_size < 0 || info.len_traj_pred <= 0 || info.encoding_size <= 0)
    throw ModelError("metadata context_size/len_traj_pred/encoding_size out of range");
  if ((info.type == ModelType::kGnm) == info.per_frame_encoding)
    throw ModelError("metadata per_frame_encoding does not fit model_type " + type);
  if (info.type == ModelType::kNomad) {
    const auto& stats = j.at("action_stats");
    const auto mn = field<std::vector<float>>(stats, "min");
    const auto mx = field<std::vector<float>>(stats, "max");
    if (mn.size() != 2 || mx.size() != 2) throw ModelError("metadata action_stats min/max must have 2 values");
    info.action_min = {mn[0], mn[1]};
    info.action_max = {mx[0], mx[1]};
    const auto& d = j.at("diffusion");
    info.diffusion.num_train_timesteps = field<int>(d, "num_train_timesteps");
    info.diffusion.beta_schedule = field<std::string>(d, "beta_schedule");
    info.diffusion.clip_sample = field<bool>(d, "clip_sample");
    info.diffusion.prediction_type = field<std::string>(d, "prediction_type");
    info.diffusion.variance_type = field<std::string>(d, "variance_type");
    info.diffusion.num_inference_steps = field<int>(d, "num_inference_steps");
  }
  info.metric_waypoint_spacing = j.value("metric_waypoint_spacing", 0.25);
  info.frame_spacing_s = j.value("frame_spacing_s", 0.25);
  info.random_init = j.value("random_init", false);
  info.source = j.value("source", std::string());
  info.json = text;
  return info;
}

PolicyModel::PolicyModel(std::string path, ModelInfo info, std::unique_ptr<Impl> impl)
    : path_(std::move(path)), info_(std::move(info)), impl_(std::move(impl)) {}
PolicyModel::~PolicyModel() = default;

std::string PolicyModel::deviceName() const { return impl_->device.str(); }

std::unique_ptr<PolicyModel> PolicyModel::load(const std::string& path, const LoadOptions& options) {
  {
    std::ifstream probe(path, std::ios::binary);
    if (!probe) throw error(path, "cannot open the model file (" + std::string(std::strerror(errno)) + ")");
    char magic[2] = {0, 0};
    probe.read(magic, 2);
    if (!probe || magic[0] != 'P' || magic[1] != 'K')
      throw error(path, "not a TorchScript file (no zip archive); a raw .pth checkpoint must first be converted "
                        "with scripts/export_policy.py");
  }
  auto impl = std::make_unique<Impl>();
  try {
    impl->device = c10::Device(options.device);
  } catch (const std::exception& e) {
    throw error(path, "invalid device '" + options.device + "'");
  }
  if (impl->device.is_cuda() && !::torch::cuda::is_available())
    throw error(path, "device '" + options.device + "' requested but this LibTorch build or machine has no CUDA");
  setBlasThreads(options.blas_threads);
  if (options.intra_op_threads > 0) at::set_num_threads(options.intra_op_threads);
  if (options.batch_workers < 1 || options.batch_workers > 64)
    throw error(path, "batch_workers must be in [1, 64] (got " + std::to_string(options.batch_workers) + ")");
  impl->workers = options.batch_workers;

  torch::jit::ExtraFilesMap extra{{kMetadataName, ""}};
  try {
    impl->module = torch::jit::load(path, impl->device, extra);
  } catch (const std::exception& e) {
    std::string what = e.what();
    what = what.substr(0, what.find('\n'));
    throw error(path, "not a loadable TorchScript file (corrupt or truncated?): " + what);
  }
  if (extra[kMetadataName].empty())
    throw error(path, std::string("TorchScript file without ") + kMetadataName +
                          ": not a uni_nav policy (export it with scripts/export_policy.py)");
  ModelInfo info;
  try {
    info = parseModelInfo(extra[kMetadataName]);
  } catch (const ModelError& e) {
    throw error(path, e.what());
  }
  std::vector<std::string> needed;
  switch (info.type) {
    case ModelType::kGnm: needed = {"encode_context", "encode_goal", "decode"}; break;
    case ModelType::kVint: needed = {"encode_frames", "encode_goal", "decode"}; break;
    case ModelType::kNomad:
      needed = {"encode_frames", "encode_goal", "condition", "distance", "predict_noise"};
      break;
  }
  for (const std::string& m : needed)
    if (!impl->module.find_method(m))
      throw error(path, std::string("a ") + toString(info.type) + " policy needs the entry point '" + m +
                            "', which the file lacks (exported by an older or foreign tool?)");
  if (info.type == ModelType::kNomad && options.precompute_conditioning &&
      impl->module.find_method("diffusion_film") && impl->module.find_method("predict_noise_film")) {
    impl->film = true;
    needed.push_back("diffusion_film");  // kept through freezing
    needed.push_back("predict_noise_film");
  }
  impl->module.eval();
  Optimize mode = options.optimize;
  if (mode == Optimize::kAuto) mode = info.type == ModelType::kNomad ? Optimize::kOff : Optimize::kOn;
  if (mode != Optimize::kOff) {
    try {
      torch::jit::Module frozen = torch::jit::freeze(impl->module, needed);
      impl->module = mode == Optimize::kOn ? torch::jit::optimize_for_inference(frozen, needed) : frozen;
    } catch (const std::exception& e) {
      std::string what = e.what();
      throw error(path, "freezing / optimising the module failed (optimize off skips it): " +
                            what.substr(0, what.find('\n')));
    }
  }
  std::unique_ptr<PolicyModel> model(new PolicyModel(path, std::move(info), std::move(impl)));
  try {
    model->warmup(std::max(1, options.warmup_runs));
  } catch (const std::exception& e) {
    std::string what = e.what();
    what = what.substr(0, what.find('\n'));
    throw error(path, std::string("the entry points fail on inputs of the declared shapes: ") + what);
  }
  return model;
}

void PolicyModel::warmup(int runs) {
  std::vector<float> zeros(info_.imageFloats(), 0.0f);
  const std::vector<Image> one{zeros.data()};
  const std::vector<Image> stack(info_.frames(), zeros.data());
  for (int r = 0; r < runs; ++r) {
    std::vector<Encoding> context;
    if (info_.per_frame_encoding) {
      context = encodeFrames(stack);
    } else {
      context = {encodeContext(stack)};
    }
    if (static_cast<int>(context.size()) != (info_.per_frame_encoding ? info_.frames() : 1))
      throw ModelError("observation encoder returned the wrong batch size");
    std::vector<Encoding> goals = encodeGoals(info_.per_frame_encoding ? one : stack, {zeros.data(), zeros.data()});
    if (goals.size() != 2) throw ModelError("goal encoder returned the wrong batch size");
    if (info_.type == ModelType::kNomad) {
      auto cond = condition(context, goals, false);
      auto dist = distance(cond);
      auto explore = condition(context, {}, true);
      std::vector<float> samples(static_cast<size_t>(2) * info_.len_traj_pred * 2, 0.0f);
      auto eps = predictNoise(samples, 2, info_.diffusion.num_train_timesteps - 1, cond[0]);
      if (dist.size() != 2 || explore.size() != 1 || eps.size() != samples.size())
        throw ModelError("NoMaD heads returned the wrong shapes");
    } else {
      auto pred = decode(context, goals);
      if (pred.size() != 2) throw ModelError("decoder returned the wrong batch size");
    }
  }
}

namespace {

/// [begin, end) of share k of n items over w workers.
std::pair<size_t, size_t> share(size_t n, size_t w, size_t k) { return {n * k / w, n * (k + 1) / w}; }

}  // namespace

PolicyModel::Encoded PolicyModel::encodeObservationAndGoals(const std::vector<Image>& frames,
                                                            const std::vector<Image>& current,
                                                            const std::vector<Image>& goals) {
  const bool per_frame = info_.per_frame_encoding;
  if (!per_frame && !frames.empty() && static_cast<int>(frames.size()) != info_.frames())
    throw ModelError("encodeContext: needs " + std::to_string(info_.frames()) + " frames");
  const int current_frames = per_frame ? 1 : info_.frames();
  if (!goals.empty() && static_cast<int>(current.size()) != current_frames)
    throw ModelError("encodeGoals: the current observation must be " + std::to_string(current_frames) + " frame(s)");
  // Work items: each frame (GNM: the one stack) and each goal; shared out in order over the workers.
  const size_t n_obs = per_frame ? frames.size() : (frames.empty() ? 0 : 1);
  const size_t n = n_obs + goals.size();
  Encoded out;
  if (n == 0) return out;
  const size_t w = std::min<size_t>(static_cast<size_t>(impl_->workers), n);
  std::vector<at::Tensor> obs_parts(w), goal_parts(w);
  std::vector<std::function<void()>> jobs;
  for (size_t k = 0; k < w; ++k) {
    const auto [begin, end] = share(n, w, k);
    jobs.push_back([&, k, begin = begin, end = end] {
      const size_t ob = std::min(begin, n_obs), oe = std::min(end, n_obs);
      if (oe > ob) {
        if (per_frame) {
          std::vector<Image> part(frames.begin() + ob, frames.begin() + oe);
          obs_parts[k] = impl_->module.get_method("encode_frames")({stackImages(part, info_, impl_->device)}).toTensor();
        } else {
          obs_parts[k] = impl_->module.get_method("encode_context")(
                             {stackImages(frames, info_, impl_->device, info_.frames())}).toTensor();
        }
      }
      const size_t gb = std::max(begin, n_obs) - n_obs, ge = std::max(end, n_obs) - n_obs;
      if (ge > gb) {
        std::vector<Image> part(goals.begin() + gb, goals.begin() + ge);
        const int64_t m = static_cast<int64_t>(part.size());
        at::Tensor cur = stackImages(current, info_, impl_->device, current_frames).expand({m, -1, -1, -1});
        goal_parts[k] = impl_->module.get_method("encode_goal")({cur, stackImages(part, info_, impl_->device)})
                            .toTensor();
      }
    });
  }
  impl_->run(jobs);
  auto gather = [&](std::vector<at::Tensor>& parts, const char* what) {
    std::vector<at::Tensor> defined;
    for (auto& t : parts)
      if (t.defined()) defined.push_back(t);
    return defined.empty() ? std::vector<Encoding>() : rowsOf(at::cat(defined), info_.encoding_size, what);
  };
  out.frames = gather(obs_parts, per_frame ? "encode_frames" : "encode_context");
  out.goals = gather(goal_parts, "encode_goal");
  return out;
}

std::vector<Encoding> PolicyModel::encodeFrames(const std::vector<Image>& frames) {
  if (!info_.per_frame_encoding) throw ModelError("encodeFrames: a GNM policy encodes whole context stacks");
  return encodeObservationAndGoals(frames, {}, {}).frames;
}

Encoding PolicyModel::encodeContext(const std::vector<Image>& stack) {
  if (info_.per_frame_encoding) throw ModelError("encodeContext: only GNM encodes context stacks");
  if (static_cast<int>(stack.size()) != info_.frames())
    throw ModelError("encodeContext: needs " + std::to_string(info_.frames()) + " frames");
  return encodeObservationAndGoals(stack, {}, {}).frames.at(0);
}

std::vector<Encoding> PolicyModel::encodeGoals(const std::vector<Image>& current, const std::vector<Image>& goals) {
  const int current_frames = info_.per_frame_encoding ? 1 : info_.frames();
  if (static_cast<int>(current.size()) != current_frames)
    throw ModelError("encodeGoals: the current observation must be " + std::to_string(current_frames) + " frame(s)");
  return encodeObservationAndGoals({}, current, goals).goals;
}

std::vector<RawPrediction> PolicyModel::decode(const std::vector<Encoding>& context,
                                               const std::vector<Encoding>& goals) {
  if (info_.type == ModelType::kNomad) throw ModelError("decode: NoMaD samples with the diffusion head");
  const size_t expected = info_.per_frame_encoding ? info_.frames() : 1;
  if (context.size() != expected)
    throw ModelError("decode: needs " + std::to_string(expected) + " context encodings, got " +
                     std::to_string(context.size()));
  if (goals.empty()) return {};
  c10::InferenceMode guard;
  const int64_t n = static_cast<int64_t>(goals.size());
  at::Tensor ctx = rowsTensor(context, "context");
  at::Tensor obs = info_.per_frame_encoding ? ctx.unsqueeze(0).expand({n, -1, -1}) : ctx.expand({n, -1});
  at::Tensor goal = rowsTensor(goals, "goal");
  auto result = impl_->module.get_method("decode")({obs, goal}).toTuple();
  at::Tensor dist = result->elements().at(0).toTensor().to(at::kCPU).contiguous();
  at::Tensor wp = result->elements().at(1).toTensor().to(at::kCPU).contiguous();
  if (dist.numel() != n || wp.dim() != 3 || wp.size(0) != n || wp.size(1) != info_.len_traj_pred || wp.size(2) != 4)
    throw ModelError("decode returned shapes " + c10::str(dist.sizes()) + " / " + c10::str(wp.sizes()));
  std::vector<RawPrediction> out(n);
  const float* d = dist.data_ptr<float>();
  const float* w = wp.data_ptr<float>();
  for (int64_t i = 0; i < n; ++i) {
    out[i].distance = d[i];
    out[i].waypoints.resize(info_.len_traj_pred);
    for (int k = 0; k < info_.len_traj_pred; ++k)
      for (int c = 0; c < 4; ++c) out[i].waypoints[k][c] = w[(i * info_.len_traj_pred + k) * 4 + c];
  }
  return out;
}

std::vector<Encoding> PolicyModel::condition(const std::vector<Encoding>& context, const std::vector<Encoding>& goals,
                                             bool goal_mask) {
  if (info_.type != ModelType::kNomad) throw ModelError("condition: only NoMaD");
  if (static_cast<int>(context.size()) != info_.frames())
    throw ModelError("condition: needs " + std::to_string(info_.frames()) + " context encodings");
  c10::InferenceMode guard;
  at::Tensor obs1 = rowsTensor(context, "context").unsqueeze(0);
  at::Tensor goal;
  if (goal_mask) {
    // The goal token is masked out of attention and pooling: its value does not matter.
    goal = at::zeros({1, info_.encoding_size}, obs1.options());
  } else {
    if (goals.empty()) return {};
    goal = rowsTensor(goals, "goal");
  }
  const int64_t n = goal.size(0);
  at::Tensor obs = obs1.expand({n, -1, -1});
  at::Tensor mask = at::full({n}, goal_mask ? 1 : 0, at::TensorOptions().dtype(at::kLong).device(impl_->device));
  at::Tensor y = impl_->module.get_method("condition")({obs, goal, mask}).toTensor();
  auto out = rowsOf(y, info_.encoding_size, "condition");
  return out;
}

std::vector<float> PolicyModel::distance(const std::vector<Encoding>& cond) {
  if (info_.type != ModelType::kNomad) throw ModelError("distance: only NoMaD");
  if (cond.empty()) return {};
  c10::InferenceMode guard;
  at::Tensor y = impl_->module.get_method("distance")({rowsTensor(cond, "conditioning")}).toTensor().to(at::kCPU).contiguous();
  if (y.numel() != static_cast<int64_t>(cond.size())) throw ModelError("distance returned " + c10::str(y.sizes()));
  return std::vector<float>(y.data_ptr<float>(), y.data_ptr<float>() + y.numel());
}

std::vector<float> PolicyModel::predictNoise(const std::vector<float>& samples, int batch, int timestep,
                                             const Encoding& cond) {
  if (info_.type != ModelType::kNomad) throw ModelError("predictNoise: only NoMaD");
  const size_t per = static_cast<size_t>(info_.len_traj_pred) * 2;
  if (batch <= 0 || samples.size() != per * batch) throw ModelError("predictNoise: samples must be batch x L x 2");
  if (!cond.valid()) throw ModelError("predictNoise: invalid conditioning");
  const int steps = info_.diffusion.num_train_timesteps;
  if (timestep < 0 || timestep >= steps)
    throw ModelError("predictNoise: timestep " + std::to_string(timestep) + " outside [0, " + std::to_string(steps) +
                     ")");
  at::Tensor film;
  if (impl_->film) {
    c10::InferenceMode guard;
    const at::Tensor& row = cond.data()->row;
    if (!impl_->film_cond.defined() || !at::equal(impl_->film_cond, row)) {
      at::Tensor ts = at::arange(steps, at::TensorOptions().dtype(at::kLong).device(impl_->device));
      at::Tensor rows = impl_->module.get_method("diffusion_film")({ts, row.unsqueeze(0)}).toTensor();
      if (rows.dim() != 2 || rows.size(0) != steps)
        throw ModelError("diffusion_film returned " + c10::str(rows.sizes()));
      impl_->film_rows = rows;
      impl_->film_cond = row;
    }
    film = impl_->film_rows[timestep];
  }
  const size_t w = std::min<size_t>(static_cast<size_t>(impl_->workers), static_cast<size_t>(batch));
  std::vector<at::Tensor> parts(w);
  std::vector<std::function<void()>> jobs;
  for (size_t k = 0; k < w; ++k) {
    const auto [begin, end] = share(static_cast<size_t>(batch), w, k);
    jobs.push_back([&, k, begin = begin, end = end] {
      const int64_t m = static_cast<int64_t>(end - begin);
      at::Tensor x = at::from_blob(const_cast<float*>(samples.data()) + begin * per, {m, info_.len_traj_pred, 2},
                                   at::kFloat)
                         .to(impl_->device);
      if (film.defined()) {
        parts[k] = impl_->module.get_method("predict_noise_film")({x, film}).toTensor();
        return;
      }
      at::Tensor t = at::full({m}, timestep, at::TensorOptions().dtype(at::kLong).device(impl_->device));
      at::Tensor c = cond.data()->row.unsqueeze(0).expand({m, -1});
      parts[k] = impl_->module.get_method("predict_noise")({x, t, c}).toTensor();
    });
  }
  impl_->run(jobs);
  at::Tensor y = at::cat(parts).to(at::kCPU).contiguous();
  if (y.numel() != static_cast<int64_t>(samples.size())) throw ModelError("predict_noise returned " + c10::str(y.sizes()));
  return std::vector<float>(y.data_ptr<float>(), y.data_ptr<float>() + y.numel());
}

bool PolicyModel::precomputesConditioning() const { return impl_->film; }

}  // namespace policy
}  // namespace uni_nav
