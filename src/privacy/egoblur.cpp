// LibTorch side of the anonymizer: EgoBlur's TorchScript detectors. The only translation unit of uni_nav_privacy
// that includes torch headers (detect.h stays torch-free).
#include <ATen/Parallel.h>
#include <torch/script.h>

#include <cmath>
#include <fstream>

#include "uni_nav/privacy/detect.h"

namespace uni_nav {
namespace privacy {

namespace {

using json = nlohmann::ordered_json;

class EgoBlurDetector : public Detector {
 public:
  EgoBlurDetector(ObjectClass cls, const EgoBlurOptions& o) : cls_(cls), o_(o) {}

  Status load() {
    if (!std::ifstream(o_.model_file).good()) return Status(StatusCode::kIoError, o_.model_file + ": cannot read");
    try {
      if (o_.threads > 0) at::set_num_threads(o_.threads);
      // As the demo: torch.jit.load(path, map_location="cpu"), eval().
      module_ = torch::jit::load(o_.model_file, torch::kCPU);
      module_.eval();
    } catch (const std::exception& e) {
      return Status(StatusCode::kInvalidArgument, o_.model_file + ": not a TorchScript module: " + firstLine(e.what()));
    }
    return Status::ok();
  }

  ObjectClass objectClass() const override { return cls_; }
  int inputScaleDenom() const override { return o_.scale_denom; }

  Status detect(const cv::Mat& bgr, std::vector<Detection>* out) override {
    out->clear();
    if (bgr.type() != CV_8UC3 || !bgr.isContinuous())
      return Status(StatusCode::kInvalidArgument, "EgoBlur: expects a continuous 8-bit BGR image");
    std::vector<Detection> raw;
    try {
      c10::InferenceMode guard;
      // H x W x 3 BGR bytes -> 3 x H x W uint8 (np.transpose(bgr, (2, 0, 1)) in the demo).
      const at::Tensor hwc = torch::from_blob(const_cast<uint8_t*>(bgr.ptr<uint8_t>()), {bgr.rows, bgr.cols, 3},
                                              torch::kUInt8);
      const at::Tensor chw = hwc.permute({2, 0, 1}).contiguous();
      const c10::IValue result = module_.forward({chw});
      if (!result.isTuple()) return Status(StatusCode::kInvalidArgument, "EgoBlur: the model's output is not a tuple");
      const auto& elems = result.toTuple()->elements();
      // gen1: (boxes, labels, scores, dims); traced gen2: (boxes, labels, _, scores, _).
      if (elems.size() != 4 && elems.size() != 5)
        return Status(StatusCode::kInvalidArgument,
                      "EgoBlur: the model returns " + std::to_string(elems.size()) + " outputs, expected 4 or 5");
      if (!elems[0].isTensor() || !elems[elems.size() == 4 ? 2 : 3].isTensor())
        return Status(StatusCode::kInvalidArgument, "EgoBlur: boxes and scores must be tensors");
      at::Tensor boxes = elems[0].toTensor().to(torch::kCPU).to(torch::kFloat).contiguous();
      at::Tensor scores = elems[elems.size() == 4 ? 2 : 3].toTensor().to(torch::kCPU).to(torch::kFloat).contiguous();
      if (boxes.numel() == 0) return Status::ok();
      if (boxes.dim() != 2 || boxes.size(1) != 4 || scores.dim() != 1 || scores.size(0) != boxes.size(0))
        return Status(StatusCode::kInvalidArgument, "EgoBlur: expected boxes [N, 4] and scores [N], got boxes " +
                                                        shape(boxes) + " and scores " + shape(scores));
      const float* b = boxes.data_ptr<float>();
      const float* s = scores.data_ptr<float>();
      for (int64_t i = 0; i < boxes.size(0); ++i) {
        Detection d;
        d.cls = cls_;
        d.x0 = b[4 * i];
        d.y0 = b[4 * i + 1];
        d.x1 = b[4 * i + 2];
        d.y1 = b[4 * i + 3];
        d.score = s[i];
        if (std::isfinite(d.x0) && std::isfinite(d.y0) && std::isfinite(d.x1) && std::isfinite(d.y1)) raw.push_back(d);
      }
    } catch (const std::exception& e) {
      return Status(StatusCode::kInvalidArgument, "EgoBlur: " + firstLine(e.what()));
    }
    // As the demo: NMS first, then the score threshold (strictly greater).
    for (const Detection& d : nonMaximumSuppression(std::move(raw), o_.nms_iou))
      if (d.score > o_.score_threshold) out->push_back(d);
    return Status::ok();
  }

  json describe() const override {
    json j;
    j["detector"] = "egoblur";
    j["class"] = className(cls_);
    j["model_file"] = o_.model_file;
    // (float thresholds, as the models' scores are; written with the digits they were given)
    j["score_threshold"] = std::round(o_.score_threshold * 1e6) / 1e6;
    j["nms_iou"] = std::round(o_.nms_iou * 1e6) / 1e6;
    j["scale_denom"] = o_.scale_denom;
    j["input"] = "uint8 3xHxW BGR, not normalised";
    return j;
  }

 private:
  static std::string firstLine(const std::string& s) { return s.substr(0, s.find('\n')); }
  static std::string shape(const at::Tensor& t) {
    std::string s = "[";
    for (int64_t i = 0; i < t.dim(); ++i) s += (i ? ", " : "") + std::to_string(t.size(i));
    return s + "]";
  }

  ObjectClass cls_;
  EgoBlurOptions o_;
  torch::jit::Module module_;
};

}  // namespace

Status makeEgoBlurDetector(ObjectClass cls, const EgoBlurOptions& options, std::unique_ptr<Detector>* out) {
  Status s = options.validate();
  if (!s) return s;
  auto d = std::make_unique<EgoBlurDetector>(cls, options);
  s = d->load();
  if (!s) return s;
  *out = std::move(d);
  return Status::ok();
}

}  // namespace privacy
}  // namespace uni_nav
