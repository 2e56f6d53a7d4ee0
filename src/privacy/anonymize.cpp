#include "uni_nav/privacy/anonymize.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <deque>
#include <memory>
#include <set>

#include "uni_nav/mcap/decode.h"
#include "uni_nav/mcap/reader.h"
#include "uni_nav/mcap/typed.h"
#include "uni_nav/mcap/value.h"
#include "uni_nav/mcap/writer.h"
#include "uni_nav/phone/jpeg.h"
#include "uni_nav/recording/reader.h"

namespace uni_nav {
namespace privacy {

using json = nlohmann::ordered_json;
using Clock = std::chrono::steady_clock;

namespace {

double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// --- Protobuf wire format (top level only) ----------------------------------------------------------------------------

bool readVarint(const uint8_t* d, size_t n, size_t* pos, uint64_t* v) {
  *v = 0;
  for (int shift = 0; shift < 64 && *pos < n; shift += 7) {
    const uint8_t b = d[(*pos)++];
    *v |= static_cast<uint64_t>(b & 0x7F) << shift;
    if (!(b & 0x80)) return true;
  }
  return false;
}

void writeVarint(uint64_t v, mcap::ByteArray* out) {
  while (v >= 0x80) {
    out->push_back(static_cast<uint8_t>(v | 0x80));
    v >>= 7;
  }
  out->push_back(static_cast<uint8_t>(v));
}

Status replaceProtobuf(const uint8_t* d, size_t n, const mcap::ByteArray& old_data, const mcap::ByteArray& new_data,
                       mcap::ByteArray* out) {
  out->clear();
  out->reserve(n + new_data.size());
  size_t pos = 0;
  int found = 0;
  while (pos < n) {
    const size_t key_start = pos;
    uint64_t key;
    if (!readVarint(d, n, &pos, &key)) return Status(StatusCode::kInvalidRecord, "protobuf: bad field key");
    const int wire = static_cast<int>(key & 7);
    size_t end = pos;
    if (wire == 0) {
      uint64_t v;
      if (!readVarint(d, n, &end, &v)) return Status(StatusCode::kInvalidRecord, "protobuf: bad varint");
    } else if (wire == 1 || wire == 5) {
      end = pos + (wire == 1 ? 8 : 4);
    } else if (wire == 2) {
      uint64_t len;
      if (!readVarint(d, n, &end, &len) || len > n - end)
        return Status(StatusCode::kInvalidRecord, "protobuf: bad length");
      const size_t payload = end;
      end = payload + len;
      if (len == old_data.size() && std::memcmp(d + payload, old_data.data(), len) == 0) {
        ++found;
        out->insert(out->end(), d + key_start, d + pos);  // the key as it was
        writeVarint(new_data.size(), out);
        out->insert(out->end(), new_data.begin(), new_data.end());
        pos = end;
        continue;
      }
    } else {
      return Status(StatusCode::kUnsupported, "protobuf: group fields");
    }
    if (end > n) return Status(StatusCode::kInvalidRecord, "protobuf: field runs past the message");
    out->insert(out->end(), d + key_start, d + end);
    pos = end;
  }
  if (found != 1)
    return Status(StatusCode::kInvalidArgument,
                  "protobuf: the image bytes are the payload of " + std::to_string(found) + " fields, expected 1");
  return Status::ok();
}

}  // namespace

Status replaceImageData(const uint8_t* d, size_t n, const std::string& enc, const mcap::ByteArray& old_data,
                        const mcap::ByteArray& new_data, mcap::ByteArray* out) {
  if (enc == "protobuf") return replaceProtobuf(d, n, old_data, new_data, out);
  if (enc == "ros1") {
    // sensor_msgs/CompressedImage: header, format, uint8[] data last (uint32 little-endian length, bytes).
    const size_t k = old_data.size();
    if (n < k + 4) return Status(StatusCode::kInvalidArgument, "ros1: message shorter than its image");
    const uint8_t* len = d + n - k - 4;
    const uint32_t stored = uint32_t(len[0]) | uint32_t(len[1]) << 8 | uint32_t(len[2]) << 16 | uint32_t(len[3]) << 24;
    if (stored != k || std::memcmp(d + n - k, old_data.data(), k) != 0)
      return Status(StatusCode::kInvalidArgument, "ros1: the message does not end with its image bytes");
    if (new_data.size() > 0xFFFFFFFFu) return Status(StatusCode::kInvalidArgument, "ros1: image too large");
    out->assign(d, d + n - k - 4);
    const uint32_t m = static_cast<uint32_t>(new_data.size());
    for (int i = 0; i < 4; ++i) out->push_back(static_cast<uint8_t>(m >> (8 * i)));
    out->insert(out->end(), new_data.begin(), new_data.end());
    return Status::ok();
  }
  if (enc == "json") {
    const std::string text(reinterpret_cast<const char*>(d), n);
    const std::string needle = "\"" + mcap::base64Encode(old_data) + "\"";
    const size_t at = text.find(needle);
    if (at == std::string::npos || text.find(needle, at + 1) != std::string::npos)
      return Status(StatusCode::kInvalidArgument, "json: the image's base64 string is not found exactly once");
    const std::string rep = "\"" + mcap::base64Encode(new_data) + "\"";
    out->assign(d, d + at);
    out->insert(out->end(), rep.begin(), rep.end());
    out->insert(out->end(), d + at + needle.size(), d + n);
    return Status::ok();
  }
  return Status(StatusCode::kUnsupported, "message encoding '" + enc + "': cannot replace the image bytes");
}

Status AnonymizeOptions::validate() const {
  std::vector<std::string> p;
  auto add = [&](const Status& s) {
    if (!s) p.push_back(s.message);
  };
  add(profile.validate());
  if (detect_every < 1 || detect_every > 300) p.push_back("detect_every must be in [1, 300]");
  add(track.validate());
  if (detect_every > 1 && track.hold_frames < detect_every - 1)
    p.push_back("with detection every " + std::to_string(detect_every) + " frames, hold_frames must be >= " +
                std::to_string(detect_every - 1) + " (frames between two detection frames would go unchecked)");
  if (detect_every > 1 && track.max_gap_frames < detect_every)
    p.push_back("with detection every " + std::to_string(detect_every) + " frames, max_gap_frames must be >= " +
                std::to_string(detect_every));
  add(blur.validate());
  if (encode.quality < 0 || encode.quality > 100) p.push_back("JPEG quality must be 0 (the source's) or 1..100");
  if (preview_frames < 1 || preview_frames > 400) p.push_back("preview_frames must be in [1, 400]");
  if (!compression.empty() && compression != "zstd" && compression != "lz4" && compression != "none")
    p.push_back("compression must be zstd, lz4 or none");
  if (chunk_size < 1024 || chunk_size > (uint64_t{1} << 31)) p.push_back("chunk_size must be in [1 KiB, 2 GiB]");
  if (p.empty()) return Status::ok();
  std::string m = "anonymizer options:";
  for (const std::string& s : p) m += "\n  " + s;
  return Status(StatusCode::kInvalidArgument, m);
}

json AnonymizeReport::toJson() const {
  json j;
  j["format"] = "uni_anonymize report 1";
  j["input"] = input;
  j["output"] = output;
  j["rgb_topic"] = rgb_topic;
  j["rgb_frames"] = rgb_frames;
  j["frames_detected"] = frames_detected;
  j["frames_with_detection"] = frames_with_detection;
  j["share_with_detection"] = shareWithDetection();
  j["frames_blurred"] = frames_blurred;
  j["frames_reencoded"] = frames_reencoded;
  j["frames_unchanged"] = frames_unchanged;
  j["frames_dropped"] = frames_dropped;
  json c = json::object();
  for (const auto& kv : classes) {
    json k;
    k["detections"] = kv.second.detections;
    k["frames_with_detection"] = kv.second.frames_with_detection;
    k["share_with_detection"] = rgb_frames ? double(kv.second.frames_with_detection) / rgb_frames : 0.0;
    k["frames_blurred"] = kv.second.frames_blurred;
    k["boxes_blurred"] = kv.second.boxes_blurred;
    k["boxes_held"] = kv.second.boxes_held;
    k["boxes_interpolated"] = kv.second.boxes_interpolated;
    c[kv.first] = k;
  }
  j["classes"] = c;
  j["other_messages"] = other_messages;
  j["schemas"] = schemas;
  j["channels"] = channels;
  j["attachments"] = attachments;
  j["metadata"] = metadata;
  j["source_quality_estimate"] = source_quality;
  j["source_quality_mismatch"] = source_quality_mismatch;
  j["output_quality"] = output_quality;
  j["exif_markers_dropped"] = exif_dropped;
  j["detectors"] = detectors;
  j["seconds"] = seconds;
  j["detect_seconds"] = detect_seconds;
  j["reencode_seconds"] = reencode_seconds;
  j["frames_per_second"] = framesPerSecond();
  json pr = json::array();
  for (const Status& s : problems) pr.push_back(s.describe(input));
  j["problems"] = pr;
  if (!preview_png.empty()) j["preview"] = preview_png;
  return j;
}

namespace {

// Messages, attachments and metadata in file order, held until the RGB frames before them are final.
struct Item {
  enum Kind { kMessage, kAttachment, kMetadata } kind = kMessage;
  mcap::Message header;  // data pointer unused: `data` holds the bytes
  mcap::ByteArray data;
  bool rgb = false;
  bool drop = false;
  int64_t frame = -1;
  mcap::ByteArray jpeg;
  double t = 0;
  mcap::Attachment attachment;
  mcap::Metadata metadata;
};

struct Thumb {
  int64_t frame;
  double t;
  cv::Mat image;
  int faces, plates;
};

Status writeContactSheet(const std::vector<Thumb>& all, int wanted, const std::string& title, const std::string& path) {
  std::vector<const Thumb*> pick;
  if (!all.empty()) {
    const size_t n = std::min<size_t>(wanted, all.size());
    for (size_t i = 0; i < n; ++i) pick.push_back(&all[i * all.size() / n]);
  }
  const int cols = 4, tw = 320;
  const int th = pick.empty() ? 180 : pick[0]->image.rows;
  const int rows = std::max<int>(1, (static_cast<int>(pick.size()) + cols - 1) / cols);
  const int header = 36, caption = 22;
  cv::Mat sheet(header + rows * (th + caption), cols * tw, CV_8UC3, cv::Scalar(40, 40, 40));
  cv::putText(sheet, title, cv::Point(8, 24), cv::FONT_HERSHEY_SIMPLEX, 0.55, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
  if (pick.empty())
    cv::putText(sheet, "no frame with a detection", cv::Point(8, header + 60), cv::FONT_HERSHEY_SIMPLEX, 0.8,
                cv::Scalar(200, 200, 200), 2, cv::LINE_AA);
  for (size_t i = 0; i < pick.size(); ++i) {
    const int x = static_cast<int>(i % cols) * tw, y = header + static_cast<int>(i / cols) * (th + caption);
    const cv::Mat& im = pick[i]->image;
    const int h = std::min(im.rows, th);
    im(cv::Rect(0, 0, im.cols, h)).copyTo(sheet(cv::Rect(x, y, im.cols, h)));
    char cap[96];
    std::snprintf(cap, sizeof(cap), "#%lld  t=%.2f s  faces %d  plates %d", static_cast<long long>(pick[i]->frame),
                  pick[i]->t, pick[i]->faces, pick[i]->plates);
    cv::putText(sheet, cap, cv::Point(x + 4, y + th + 16), cv::FONT_HERSHEY_SIMPLEX, 0.42, cv::Scalar(230, 230, 230),
                1, cv::LINE_AA);
  }
  const std::string partial = path + ".partial.png";
  try {
    if (!cv::imwrite(partial, sheet)) return Status(StatusCode::kIoError, partial + ": cannot write");
  } catch (const cv::Exception& e) {
    return Status(StatusCode::kIoError, partial + ": " + e.what());
  }
  if (std::rename(partial.c_str(), path.c_str()) != 0)
    return Status(StatusCode::kIoError, "cannot rename " + partial + " to " + path + ": " + std::strerror(errno));
  return Status::ok();
}

std::string baseName(const std::string& p) {
  const size_t s = p.find_last_of('/');
  std::string b = s == std::string::npos ? p : p.substr(s + 1);
  if (b.size() > 5 && b.compare(b.size() - 5, 5, ".mcap") == 0) b = b.substr(0, b.size() - 5);
  return b;
}

class Anonymizer : public mcap::StreamVisitor {
 public:
  Anonymizer(const AnonymizeOptions& o, const std::vector<Detector*>& detectors, AnonymizeReport* r,
             mcap::Writer* w, const AnonymizeProgress& progress, uint64_t total_frames)
      : o_(o), detectors_(detectors), r_(r), w_(w), progress_(progress), total_(total_frames),
        tracker_(o.track, 0, 0) {}

  std::set<uint16_t> rgb_ids;
  std::map<uint16_t, std::unique_ptr<mcap::MessageDecoder>> decoders;
  Status error;

  void onSchema(const mcap::Schema& s, const mcap::RecordInfo&) override {
    if (!error.isOk() || schemas_.count(s.id)) return;
    mcap::Schema copy = s;
    fail(w_->addSchema(&copy));
    schemas_.insert(s.id);
    r_->schemas++;
  }
  void onChannel(const mcap::Channel& c, const mcap::RecordInfo&) override {
    if (!error.isOk() || channels_.count(c.id)) return;
    mcap::Channel copy = c;
    fail(w_->addChannel(&copy));
    channels_[c.id] = c;
    r_->channels++;
  }
  void onMessage(const mcap::Message& m, const mcap::RecordInfo& ri) override {
    if (!error.isOk()) return;
    if (!channels_.count(m.channel_id)) {
      r_->problems.push_back(Status(StatusCode::kInvalidRecord,
                                    "message on unknown channel " + std::to_string(m.channel_id) + " dropped",
                                    ri.offset, static_cast<int>(mcap::Opcode::kMessage)));
      return;
    }
    Item it;
    it.header = m;
    it.header.data = nullptr;
    it.data.assign(m.data, m.data + m.data_size);
    it.t = m.log_time * 1e-9;
    if (rgb_ids.count(m.channel_id)) admitFrame(&it);
    queue_.push_back(std::move(it));
    drain(false);
  }
  void onAttachment(const mcap::Attachment& a, const mcap::RecordInfo&) override {
    Item it;
    it.kind = Item::kAttachment;
    it.attachment = a;
    queue_.push_back(std::move(it));
    drain(false);
  }
  void onMetadata(const mcap::Metadata& md, const mcap::RecordInfo&) override {
    Item it;
    it.kind = Item::kMetadata;
    it.metadata = md;
    queue_.push_back(std::move(it));
    drain(false);
  }
  void onProblem(const Status& s) override { r_->problems.push_back(s); }

  void finish() { drain(true); }
  std::vector<Thumb>& thumbs() { return thumbs_; }

 private:
  void fail(const Status& s) {
    if (!s && error.isOk()) error = s;
  }

  // Decodes the CompressedImage, runs the detectors when it is a detection frame.
  void admitFrame(Item* it) {
    it->rgb = true;
    const mcap::Channel& ch = channels_[it->header.channel_id];
    const auto dec = decoders.find(it->header.channel_id);
    mcap::Value v;
    mcap::CompressedImage img;
    Status s = dec == decoders.end() ? Status(StatusCode::kUnsupported, "no decoder")
                                     : dec->second->decode(it->data.data(), it->data.size(), &v);
    if (s) s = mcap::fromValue(v, &img);
    int w = 0, h = 0;
    if (s) {
      const phone::Status js = phone::readJpegSize(img.data.data(), img.data.size(), &w, &h);
      if (!js.isOk()) s = Status(StatusCode::kInvalidRecord, "image is not a readable JPEG (format '" + img.format + "')");
    }
    r_->rgb_frames++;
    if (!s) {
      it->drop = true;
      r_->frames_dropped++;
      r_->problems.push_back(Status(StatusCode::kInvalidRecord, ch.topic + " at log time " +
                                                                    std::to_string(it->header.log_time) +
                                                                    " ns: " + s.message + "; frame dropped"));
      return;
    }
    it->jpeg = std::move(img.data);
    it->frame = next_frame_++;
    if (r_->source_quality == 0) {
      JpegFacts f;
      if (readJpegFacts(it->jpeg.data(), it->jpeg.size(), &f)) {
        r_->source_quality = f.estimated_quality;
        r_->source_quality_mismatch = f.quality_mismatch;
      }
    }
    tracker_.setImageSize(w, h);
    const bool run = it->frame % o_.detect_every == 0;
    std::vector<Detection> found;
    if (run) {
      const auto t0 = Clock::now();
      r_->frames_detected++;
      std::map<int, cv::Mat> decoded;
      std::set<ObjectClass> classes_found;
      for (Detector* d : detectors_) {
        const int denom = d->inputScaleDenom();
        if (!decoded.count(denom)) {
          phone::JpegDecodeOptions jo;
          jo.scale_denom = denom;
          jo.strict = false;
          phone::Image im;
          const phone::Status ds = phone::decodeJpeg(it->jpeg.data(), it->jpeg.size(), jo, &im);
          if (!ds.isOk()) {
            r_->problems.push_back(Status(StatusCode::kInvalidRecord, ch.topic + " frame " +
                                                                          std::to_string(it->frame) + ": " + ds.message));
            decoded[denom] = cv::Mat();
          } else {
            decoded[denom] = cv::Mat(im.height, im.width, CV_8UC3, im.data.data(), im.step).clone();
          }
        }
        const cv::Mat& image = decoded[denom];
        if (image.empty()) continue;
        std::vector<Detection> dets;
        const Status st = d->detect(image, &dets);
        if (!st) {
          r_->problems.push_back(Status(st.code, ch.topic + " frame " + std::to_string(it->frame) + ": " + st.message));
          continue;
        }
        const float sx = static_cast<float>(w) / image.cols, sy = static_cast<float>(h) / image.rows;
        for (Detection& e : dets) {
          e.x0 *= sx;
          e.x1 *= sx;
          e.y0 *= sy;
          e.y1 *= sy;
          r_->classes[className(e.cls)].detections++;
          classes_found.insert(e.cls);
          found.push_back(e);
        }
      }
      for (ObjectClass c : classes_found) r_->classes[className(c)].frames_with_detection++;
      if (!found.empty()) r_->frames_with_detection++;
      r_->detect_seconds += since(t0);
    }
    tracker_.add(it->frame, std::move(found), run);
    last_admitted_ = it->frame;
  }

  void drain(bool all) {
    while (!queue_.empty() && error.isOk()) {
      Item& it = queue_.front();
      if (it.rgb && !it.drop && !all && last_admitted_ < it.frame + tracker_.lookahead()) return;
      emit(it);
      queue_.pop_front();
    }
  }

  void emit(Item& it) {
    if (it.kind == Item::kAttachment) {
      fail(w_->writeAttachment(it.attachment));
      r_->attachments++;
      return;
    }
    if (it.kind == Item::kMetadata) {
      fail(w_->writeMetadata(it.metadata));
      r_->metadata++;
      return;
    }
    if (it.drop) return;
    mcap::Message m = it.header;
    const mcap::ByteArray* bytes = &it.data;
    mcap::ByteArray replaced;
    if (it.rgb) {
      const std::vector<BlurBox> boxes = tracker_.boxesFor(it.frame);
      tracker_.forgetBefore(it.frame);
      if (boxes.empty()) {
        r_->frames_unchanged++;
      } else {
        const auto t0 = Clock::now();
        Status s = reencode(it, boxes, &replaced);
        r_->reencode_seconds += since(t0);
        if (!s) {
          // Never pass an image with something to blur through unblurred.
          r_->frames_dropped++;
          r_->problems.push_back(Status(s.code, channels_[m.channel_id].topic + " frame " + std::to_string(it.frame) +
                                                    ": " + s.message + "; frame dropped"));
          return;
        }
        bytes = &replaced;
        r_->frames_reencoded++;
      }
      if (progress_ && (it.frame % 30 == 0)) progress_(static_cast<uint64_t>(it.frame + 1), total_);
    } else {
      r_->other_messages++;
    }
    m.data = bytes->data();
    m.data_size = bytes->size();
    fail(w_->write(m));
  }

  Status reencode(const Item& it, const std::vector<BlurBox>& boxes, mcap::ByteArray* out) {
    phone::JpegDecodeOptions jo;
    jo.strict = false;
    phone::Image im;
    const phone::Status ds = phone::decodeJpeg(it.jpeg.data(), it.jpeg.size(), jo, &im);
    if (!ds.isOk()) return Status(StatusCode::kInvalidRecord, ds.message);
    cv::Mat bgr(im.height, im.width, CV_8UC3, im.data.data(), im.step);
    blurBoxes(boxes, o_.blur, &bgr);
    JpegFacts facts;
    Status s = readJpegFacts(it.jpeg.data(), it.jpeg.size(), &facts);
    if (!s) return s;
    mcap::ByteArray jpeg;
    int exif = 0;
    s = encodeLike(bgr.data, bgr.cols, bgr.rows, bgr.step, facts, o_.encode, &jpeg, &exif);
    if (!s) return s;
    r_->exif_dropped += exif;
    s = replaceImageData(it.data.data(), it.data.size(), channels_[it.header.channel_id].message_encoding, it.jpeg,
                         jpeg, out);
    if (!s) return s;
    // Counts and the preview.
    int faces = 0, plates = 0;
    std::set<ObjectClass> classes;
    for (const BlurBox& b : boxes) {
      ClassCounts& c = r_->classes[className(b.cls)];
      c.boxes_blurred++;
      if (b.origin == BlurBox::kHeld) c.boxes_held++;
      if (b.origin == BlurBox::kInterpolated) c.boxes_interpolated++;
      classes.insert(b.cls);
      (b.cls == ObjectClass::kFace ? faces : plates)++;
    }
    for (ObjectClass c : classes) r_->classes[className(c)].frames_blurred++;
    r_->frames_blurred++;
    if (!o_.preview_dir.empty() && (thumbs_.empty() || it.frame - thumbs_.back().frame >= 15) &&
        thumbs_.size() < static_cast<size_t>(4 * o_.preview_frames)) {
      Thumb t;
      t.frame = it.frame;
      t.t = it.t;
      t.faces = faces;
      t.plates = plates;
      const double k = 320.0 / bgr.cols;
      cv::resize(bgr, t.image, cv::Size(320, std::max(1, static_cast<int>(bgr.rows * k + 0.5))), 0, 0, cv::INTER_AREA);
      for (const BlurBox& b : boxes) {
        const cv::Rect r(static_cast<int>(b.rect.x * k), static_cast<int>(b.rect.y * k),
                         std::max(1, static_cast<int>(b.rect.width * k)), std::max(1, static_cast<int>(b.rect.height * k)));
        const cv::Scalar colour = b.cls == ObjectClass::kFace ? cv::Scalar(60, 60, 255) : cv::Scalar(255, 160, 40);
        cv::rectangle(t.image, r, colour, b.origin == BlurBox::kDetected ? 2 : 1);
      }
      thumbs_.push_back(std::move(t));
    }
    return Status::ok();
  }

  const AnonymizeOptions& o_;
  const std::vector<Detector*>& detectors_;
  AnonymizeReport* r_;
  mcap::Writer* w_;
  AnonymizeProgress progress_;
  uint64_t total_;
  TemporalBoxes tracker_;
  std::set<uint16_t> schemas_;
  std::map<uint16_t, mcap::Channel> channels_;
  std::deque<Item> queue_;
  int64_t next_frame_ = 0, last_admitted_ = -1;
  std::vector<Thumb> thumbs_;
};

}  // namespace

Status anonymizeRecording(const std::string& in, const std::string& out, const AnonymizeOptions& o,
                          const std::vector<Detector*>& detectors, AnonymizeReport* r,
                          const AnonymizeProgress& progress) {
  const auto t0 = Clock::now();
  *r = AnonymizeReport{};
  r->input = in;
  r->output = out;
  r->classes["face"];
  r->classes["license_plate"];
  Status s = o.validate();
  if (!s) return s;
  if (detectors.empty()) return Status(StatusCode::kInvalidArgument, "no detector");
  if (in == out) return Status(StatusCode::kInvalidArgument, "the output must not be the input");
  for (Detector* d : detectors) r->detectors.push_back(d->describe());
  r->output_quality = o.encode.quality > 0 ? "IJG " + std::to_string(o.encode.quality) : "source tables";

  recording::RecordingReader reader;
  s = reader.open(in, o.profile);
  if (!s) return s;
  const recording::StreamBinding* rgb = reader.binding(recording::Stream::kRgb);
  if (!rgb) {
    std::string topics;
    for (const std::string& t : o.profile.source(recording::Stream::kRgb).topics) topics += " " + t;
    return Status(StatusCode::kInvalidArgument, in + ": no RGB stream (profile topics:" + topics + ")");
  }
  r->rgb_topic = rgb->topic;
  const mcap::Summary& sum = reader.summary();
  uint64_t total = 0;
  for (uint16_t id : rgb->channel_ids) {
    const auto c = sum.statistics.channel_message_counts.find(id);
    if (c != sum.statistics.channel_message_counts.end()) total += c->second;
  }

  mcap::WriterOptions wo;
  wo.profile = sum.header.profile;
  wo.library = std::string("uni_anonymize ") + kAnonymizeVersion + " (uni_nav mcap)";
  wo.compression = o.compression.empty() ? (sum.chunk_indexes.empty() ? "zstd" : sum.chunk_indexes[0].compression)
                                         : (o.compression == "none" ? "" : o.compression);
  wo.chunk_size = o.chunk_size;
  std::unique_ptr<mcap::FileSource> src;
  s = mcap::FileSource::open(in, &src);
  if (!s) return s;
  mcap::Writer w;
  s = w.open(out, wo);
  if (!s) return s;

  Anonymizer a(o, detectors, r, &w, progress, total);
  for (uint16_t id : rgb->channel_ids) {
    a.rgb_ids.insert(id);
    const auto ch = sum.channels.find(id);
    if (ch == sum.channels.end()) continue;
    const auto sc = sum.schemas.find(ch->second.schema_id);
    std::unique_ptr<mcap::MessageDecoder> dec;
    if (mcap::makeDecoder(sc == sum.schemas.end() ? nullptr : &sc->second, ch->second, &dec)) a.decoders[id] = std::move(dec);
  }
  const mcap::StreamResult res = mcap::readStream(*src, a);
  a.finish();
  if (!a.error.isOk()) return a.error;
  if (!res.status.isOk()) r->problems.push_back(res.status);

  r->seconds = since(t0);
  mcap::Metadata md;
  md.name = "uni_anonymize";
  json det = json::array();
  for (const json& d : r->detectors) det.push_back(d);
  json opts;
  opts["detect_every"] = o.detect_every;
  opts["margin"] = o.track.margin;
  opts["margin_px"] = o.track.margin_px;
  opts["hold_frames"] = o.track.hold_frames;
  opts["max_gap_frames"] = o.track.max_gap_frames;
  opts["match_distance"] = o.track.match_distance;
  opts["blur"] = o.blur.ellipse ? "ellipse" : "box";
  opts["blur_strength"] = o.blur.strength;
  opts["jpeg_quality"] = r->output_quality;
  const json rep = r->toJson();
  md.metadata = {{"tool", std::string("uni_anonymize ") + kAnonymizeVersion},
                 {"detectors", det.dump()},
                 {"options", opts.dump()},
                 {"rgb_topic", r->rgb_topic},
                 {"rgb_frames", std::to_string(r->rgb_frames)},
                 {"frames_with_detection", std::to_string(r->frames_with_detection)},
                 {"frames_blurred", std::to_string(r->frames_blurred)},
                 {"frames_dropped", std::to_string(r->frames_dropped)},
                 {"classes", rep["classes"].dump()},
                 {"source_quality_estimate", std::to_string(r->source_quality)},
                 {"output_quality", r->output_quality}};
  s = w.writeMetadata(md);
  if (!s) return s;
  s = w.close();
  if (!s) return s;
  if (!o.preview_dir.empty()) {
    r->preview_png = o.preview_dir + "/" + baseName(out) + ".contact_sheet.png";
    char title[200];
    std::snprintf(title, sizeof(title), "%s: %llu frames, %llu with a detection, %llu blurred",
                  baseName(out).c_str(), static_cast<unsigned long long>(r->rgb_frames),
                  static_cast<unsigned long long>(r->frames_with_detection),
                  static_cast<unsigned long long>(r->frames_blurred));
    s = writeContactSheet(a.thumbs(), o.preview_frames, title, r->preview_png);
    if (!s) return s;
  }
  r->seconds = since(t0);
  return Status::ok();
}

}  // namespace privacy
}  // namespace uni_nav
