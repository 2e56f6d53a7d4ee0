// The anonymizer core (uni_nav_privacy): JPEG quality facts and re-encoding, message patching, NMS, temporal boxes,
// blur, the cascade on a real photograph (scikit-image's astronaut, Debian python3-skimage: $UNI_NAV_FACE_PHOTO), the
// EgoBlur path with TorchScript modules of the released models' signature ($UNI_NAV_EGOBLUR_TEST_MODELS, made by
// test/privacy/make_egoblur_test_models.py), and anonymizeRecording end to end on a uni_synth recording with the
// photograph pasted into its RGB frames.
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "uni_nav/mcap/decode.h"
#include "uni_nav/mcap/encode.h"
#include "uni_nav/mcap/io.h"
#include "uni_nav/mcap/reader.h"
#include "uni_nav/mcap/typed.h"
#include "uni_nav/mcap/writer.h"
#include "uni_nav/phone/jpeg.h"
#include "uni_nav/privacy/anonymize.h"
#include "uni_nav/synth/recording.h"

namespace pv = uni_nav::privacy;
namespace mc = uni_nav::mcap;

namespace {

std::string tmpDir() {
  static std::string dir;
  if (dir.empty()) {
    char t[] = "/tmp/privacy_test.XXXXXX";
    dir = mkdtemp(t);
  }
  return dir;
}

std::string envPath(const char* name) {
  const char* v = std::getenv(name);
  return v ? v : "";
}

cv::Mat texture(int w, int h, int seed) {
  cv::Mat m(h, w, CV_8UC3);
  cv::RNG rng(seed);
  rng.fill(m, cv::RNG::UNIFORM, 0, 255);
  cv::GaussianBlur(m, m, cv::Size(0, 0), 1.5);
  cv::rectangle(m, cv::Rect(w / 5, h / 5, w / 3, h / 4), cv::Scalar(30, 160, 220), cv::FILLED);
  return m;
}

std::vector<uint8_t> jpegOf(const cv::Mat& bgr, int quality) {
  std::vector<uint8_t> out;
  EXPECT_TRUE(uni_nav::phone::encodeJpeg(bgr.data, bgr.cols, bgr.rows, bgr.step, quality, &out).isOk());
  return out;
}

cv::Mat decode(const std::vector<uint8_t>& jpeg) { return cv::imdecode(jpeg, cv::IMREAD_COLOR); }

/// Variance of the Laplacian of the grey image in r: the high-frequency energy.
double hfEnergy(const cv::Mat& bgr, const cv::Rect& r) {
  cv::Mat grey, lap;
  cv::cvtColor(bgr(r), grey, cv::COLOR_BGR2GRAY);
  cv::Laplacian(grey, lap, CV_64F);
  cv::Scalar mean, sd;
  cv::meanStdDev(lap, mean, sd);
  return sd[0] * sd[0];
}

cv::Mat facePhoto() {
  const std::string p = envPath("UNI_NAV_FACE_PHOTO");
  cv::Mat m = p.empty() ? cv::Mat() : cv::imread(p, cv::IMREAD_COLOR);
  EXPECT_FALSE(m.empty()) << "the face photograph is missing: UNI_NAV_FACE_PHOTO='" << p
                          << "' (Debian python3-skimage's astronaut.png; scripts/setup.sh --tests installs it)";
  return m;
}

// The astronaut's face in the 512x512 photograph (hand-measured: eyes at y ~100, chin at ~180).
const cv::Rect kPhotoFace(175, 60, 100, 125);

std::string modelPath(const char* name) { return envPath("UNI_NAV_EGOBLUR_TEST_MODELS") + "/" + name; }

}  // namespace

// --- JPEG ----------------------------------------------------------------------------------------------------------

TEST(JpegQuality, EstimatesTheIjgQualityFromTheQuantisationTables) {
  const cv::Mat img = texture(160, 120, 1);
  for (int q : {30, 50, 75, 85, 90, 97}) {
    const auto j = jpegOf(img, q);
    pv::JpegFacts f;
    ASSERT_TRUE(pv::readJpegFacts(j.data(), j.size(), &f).isOk());
    EXPECT_EQ(f.estimated_quality, q);
    EXPECT_EQ(f.quality_mismatch, 0.0);
    EXPECT_EQ(f.width, 160);
    EXPECT_EQ(f.height, 120);
    EXPECT_EQ(f.components, 3);
  }
  pv::JpegFacts f;
  const std::vector<uint8_t> junk = {1, 2, 3, 4, 5, 6, 7, 8};
  EXPECT_FALSE(pv::readJpegFacts(junk.data(), junk.size(), &f).isOk());
}

TEST(JpegQuality, EncodeLikeReusesTheSourceTablesAndSampling) {
  const cv::Mat img = texture(200, 152, 2);
  for (int q : {60, 85}) {
    const auto src = jpegOf(img, q);
    pv::JpegFacts a, b;
    ASSERT_TRUE(pv::readJpegFacts(src.data(), src.size(), &a).isOk());
    const cv::Mat px = decode(src);
    std::vector<uint8_t> out;
    ASSERT_TRUE(pv::encodeLike(px.data, px.cols, px.rows, px.step, a, {}, &out).isOk());
    ASSERT_TRUE(pv::readJpegFacts(out.data(), out.size(), &b).isOk());
    EXPECT_EQ(b.width, a.width);
    EXPECT_EQ(b.height, a.height);
    for (int c = 0; c < a.components; ++c) {
      EXPECT_EQ(b.h_samp[c], a.h_samp[c]);
      EXPECT_EQ(b.v_samp[c], a.v_samp[c]);
      EXPECT_EQ(b.quant_tables[b.quant_index[c]], a.quant_tables[a.quant_index[c]]) << "component " << c;
    }
    EXPECT_EQ(b.estimated_quality, q);
    // One more generation at the same tables changes the pixels very little.
    const cv::Mat again = decode(out);
    cv::Mat diff;
    cv::absdiff(px, again, diff);
    EXPECT_LT(cv::mean(diff)[0], 1.5);
    // With a quality of its own: the standard tables of that quality.
    pv::EncodeLikeOptions o;
    o.quality = 40;
    ASSERT_TRUE(pv::encodeLike(px.data, px.cols, px.rows, px.step, a, o, &out).isOk());
    ASSERT_TRUE(pv::readJpegFacts(out.data(), out.size(), &b).isOk());
    EXPECT_EQ(b.estimated_quality, 40);
    // The size must be the source's.
    EXPECT_FALSE(pv::encodeLike(px.data, px.cols - 8, px.rows, px.step, a, {}, &out).isOk());
  }
}

TEST(JpegQuality, KeepsMarkersButNotExif) {
  const cv::Mat img = texture(64, 48, 3);
  const auto src = jpegOf(img, 80);
  pv::JpegFacts f;
  ASSERT_TRUE(pv::readJpegFacts(src.data(), src.size(), &f).isOk());
  pv::JpegMarker exif, com;
  exif.code = 0xE1;
  exif.data = {'E', 'x', 'i', 'f', 0, 0, 'M', 'M', 0, 42};
  com.code = 0xFE;
  com.data = {'h', 'e', 'l', 'l', 'o'};
  f.markers = {exif, com};
  std::vector<uint8_t> out;
  int dropped = 0;
  ASSERT_TRUE(pv::encodeLike(img.data, img.cols, img.rows, img.step, f, {}, &out, &dropped).isOk());
  EXPECT_EQ(dropped, 1);
  pv::JpegFacts g;
  ASSERT_TRUE(pv::readJpegFacts(out.data(), out.size(), &g).isOk());
  ASSERT_EQ(g.markers.size(), 1u);
  EXPECT_EQ(g.markers[0].code, 0xFE);
  EXPECT_EQ(g.markers[0].data, com.data);
}

// --- Message patching ------------------------------------------------------------------------------------------------

TEST(ReplaceImageData, ProtobufAndJsonKeepEveryOtherField) {
  mc::CompressedImage m;
  m.stamp.sec = 123456;
  m.stamp.nsec = 789;
  m.frame_id = "camera";
  m.format = "jpeg";
  m.data = {0xFF, 0xD8, 1, 2, 3, 0xFF, 0xD9};
  const mc::ByteArray repl(300, 7);  // a longer payload: the varint length grows to 2 bytes
  for (mc::Encoding e : {mc::Encoding::kProtobuf, mc::Encoding::kJson}) {
    mc::ByteArray bytes, out;
    ASSERT_TRUE(mc::encode(m, e, &bytes).isOk());
    ASSERT_TRUE(pv::replaceImageData(bytes.data(), bytes.size(), mc::messageEncoding(e), m.data, repl, &out).isOk());
    mc::Schema s;
    ASSERT_TRUE(mc::makeSchema("foxglove.CompressedImage", e, &s).isOk());
    mc::Channel ch;
    ch.topic = "/camera/rgb/compressed";
    ch.message_encoding = mc::messageEncoding(e);
    std::unique_ptr<mc::MessageDecoder> dec;
    ASSERT_TRUE(mc::makeDecoder(&s, ch, &dec).isOk());
    mc::Value v;
    ASSERT_TRUE(dec->decode(out.data(), out.size(), &v).isOk());
    mc::CompressedImage back;
    ASSERT_TRUE(mc::fromValue(v, &back).isOk());
    EXPECT_EQ(back.data, repl);
    EXPECT_EQ(back.frame_id, "camera");
    EXPECT_EQ(back.format, "jpeg");
    EXPECT_EQ(back.stamp.sec, 123456);
    EXPECT_EQ(back.stamp.nsec, 789u);
    // Image bytes not in the message: refused.
    const mc::ByteArray other = {9, 9, 9};
    EXPECT_FALSE(pv::replaceImageData(bytes.data(), bytes.size(), mc::messageEncoding(e), other, repl, &out).isOk());
  }
}

TEST(ReplaceImageData, Ros1TrailingArray) {
  // header (seq, stamp, frame_id), format, data: as sensor_msgs/CompressedImage serialises.
  mc::ByteArray msg = {1, 0, 0, 0, 10, 0, 0, 0, 20, 0, 0, 0, 6, 0, 0, 0, 'c', 'a', 'm', 'e', 'r', 'a',
                       4, 0, 0, 0, 'j', 'p', 'e', 'g', 3, 0, 0, 0, 0xAA, 0xBB, 0xCC};
  const mc::ByteArray old = {0xAA, 0xBB, 0xCC}, repl = {1, 2, 3, 4, 5};
  mc::ByteArray out;
  ASSERT_TRUE(pv::replaceImageData(msg.data(), msg.size(), "ros1", old, repl, &out).isOk());
  mc::ByteArray want(msg.begin(), msg.end() - 7);
  for (uint8_t b : {5, 0, 0, 0, 1, 2, 3, 4, 5}) want.push_back(b);
  EXPECT_EQ(out, want);
  EXPECT_FALSE(pv::replaceImageData(msg.data(), msg.size(), "ros1", repl, old, &out).isOk());
  EXPECT_FALSE(pv::replaceImageData(msg.data(), msg.size(), "cdr", old, repl, &out).isOk());
}

// --- Detections and boxes ------------------------------------------------------------------------------------------------

TEST(Boxes, NonMaximumSuppressionAsTorchvision) {
  std::vector<pv::Detection> d(4);
  d[0] = {pv::ObjectClass::kFace, 0, 0, 10, 10, 0.8f};
  d[1] = {pv::ObjectClass::kFace, 1, 1, 11, 11, 0.9f};   // IoU with d[0] = 81/119 = 0.68
  d[2] = {pv::ObjectClass::kFace, 20, 20, 30, 30, 0.5f};
  d[3] = {pv::ObjectClass::kFace, 5, 0, 15, 10, 0.7f};   // IoU with d[1] = 54/146 = 0.37, with d[0] 0.33
  const auto k = pv::nonMaximumSuppression(d, 0.3f);
  ASSERT_EQ(k.size(), 2u);
  EXPECT_FLOAT_EQ(k[0].score, 0.9f);
  EXPECT_FLOAT_EQ(k[1].score, 0.5f);
  EXPECT_EQ(pv::nonMaximumSuppression(d, 0.5f).size(), 3u);
  EXPECT_EQ(pv::nonMaximumSuppression(d, 1.0f).size(), 4u);
}

TEST(Boxes, MarginHoldAndGapFilling) {
  pv::TrackOptions o;
  o.margin = 0.1;
  o.margin_px = 2;
  o.hold_frames = 1;
  o.max_gap_frames = 4;
  ASSERT_TRUE(o.validate().isOk());
  pv::TemporalBoxes tb(o, 200, 100);
  EXPECT_EQ(tb.lookahead(), 4);
  auto det = [](float x) { return std::vector<pv::Detection>{{pv::ObjectClass::kFace, x, 20, x + 40, 60, 1.0f}}; };
  // Seen at frames 0 and 4 (moving 20 px a frame), missed in 1..3; seen at 20 alone; frame 30 at the image edge.
  for (int f = 0; f <= 40; ++f) {
    if (f == 0) tb.add(f, det(10), true);
    else if (f == 4) tb.add(f, det(90), true);
    else if (f == 20) tb.add(f, det(50), true);
    else if (f == 30) tb.add(f, det(180), true);
    else tb.add(f, {}, true);
  }
  auto at = [&](int f) { return tb.boxesFor(f); };
  // Margin: 40x40 box + max(4, 2) px each side.
  ASSERT_EQ(at(0).size(), 1u);
  EXPECT_EQ(at(0)[0].rect, cv::Rect(6, 16, 48, 48));
  EXPECT_EQ(at(0)[0].origin, pv::BlurBox::kDetected);
  // Frame 2: interpolated halfway (x 50), plus nothing held (hold 1 reaches frames 1 and 3 only).
  const auto b2 = at(2);
  ASSERT_EQ(b2.size(), 1u);
  EXPECT_EQ(b2[0].origin, pv::BlurBox::kInterpolated);
  EXPECT_EQ(b2[0].rect, cv::Rect(46, 16, 48, 48));
  // Frame 1: held from 0 and interpolated (x 26), merged into their union.
  ASSERT_EQ(at(1).size(), 1u);
  EXPECT_EQ(at(1)[0].rect, cv::Rect(6, 16, 68, 48));
  EXPECT_EQ(at(1)[0].origin, pv::BlurBox::kInterpolated);
  // Frame 20 alone: held one frame either side, nothing two frames away (no partner within the gap).
  EXPECT_EQ(at(19).size(), 1u);
  EXPECT_EQ(at(21).size(), 1u);
  EXPECT_TRUE(at(18).empty());
  EXPECT_TRUE(at(22).empty());
  // Frames 4 and 20 are 16 apart: no bridging beyond max_gap.
  EXPECT_TRUE(at(12).empty());
  // Clipped to the image.
  ASSERT_EQ(at(30).size(), 1u);
  EXPECT_EQ(at(30)[0].rect.x + at(30)[0].rect.width, 200);
  o.hold_frames = -1;
  EXPECT_FALSE(o.validate().isOk());
}

TEST(Blur, RemovesDetailInTheBoxOnly) {
  const cv::Mat photo = facePhoto();
  ASSERT_FALSE(photo.empty());
  cv::Mat img = photo.clone();
  pv::BlurBox b;
  b.rect = kPhotoFace;
  pv::blurBoxes({b}, pv::BlurOptions{}, &img);
  // The inner part of the face (inside the inscribed ellipse): high-frequency energy mostly gone.
  const cv::Rect inner(kPhotoFace.x + 25, kPhotoFace.y + 30, kPhotoFace.width - 50, kPhotoFace.height - 60);
  EXPECT_LT(hfEnergy(img, inner), 0.05 * hfEnergy(photo, inner));
  // Outside the box: untouched.
  cv::Mat diff;
  cv::absdiff(img, photo, diff);
  diff(kPhotoFace).setTo(cv::Scalar::all(0));
  EXPECT_EQ(cv::countNonZero(diff.reshape(1)), 0);
}

TEST(Cascade, FindsTheFaceInARealPhotograph) {
  const cv::Mat photo = facePhoto();
  ASSERT_FALSE(photo.empty());
  pv::CascadeOptions o;
  o.file = pv::kDefaultFaceCascade;
  o.scale_denom = 1;
  std::unique_ptr<pv::Detector> d;
  ASSERT_TRUE(pv::makeCascadeDetector(pv::ObjectClass::kFace, o, &d).isOk()) << "opencv-data installed?";
  std::vector<pv::Detection> found;
  ASSERT_TRUE(d->detect(photo, &found).isOk());
  ASSERT_GE(found.size(), 1u);
  const pv::Detection& f = found[0];
  const float cx = 0.5f * (f.x0 + f.x1), cy = 0.5f * (f.y0 + f.y1);
  EXPECT_GT(cx, 190);
  EXPECT_LT(cx, 260);
  EXPECT_GT(cy, 85);
  EXPECT_LT(cy, 160);
  EXPECT_GT(f.width(), 50);
  EXPECT_LT(f.width(), 200);
  // A missing cascade file is an error naming it.
  o.file = "/nonexistent/cascade.xml";
  const pv::Status s = pv::makeCascadeDetector(pv::ObjectClass::kFace, o, &d);
  EXPECT_FALSE(s.isOk());
  EXPECT_NE(s.message.find("/nonexistent/cascade.xml"), std::string::npos);
}

TEST(DetectorSet, EachClassWithItsChosenDetector) {
  pv::DetectorSetOptions o;  // both classes, Debian's cascades; plates with min_neighbors 3
  EXPECT_EQ(o.face_cascade.file, pv::kDefaultFaceCascade);
  EXPECT_EQ(o.plate_cascade.file, pv::kDefaultPlateCascade);
  EXPECT_EQ(o.face_cascade.min_neighbors, 4);
  EXPECT_EQ(o.plate_cascade.min_neighbors, 3);
  std::vector<std::unique_ptr<pv::Detector>> d;
  ASSERT_TRUE(pv::makeDetectors(o, &d).isOk()) << "opencv-data installed?";
  ASSERT_EQ(d.size(), 2u);
  EXPECT_EQ(d[0]->objectClass(), pv::ObjectClass::kFace);
  EXPECT_EQ(d[1]->objectClass(), pv::ObjectClass::kLicensePlate);
  EXPECT_EQ(d[1]->inputScaleDenom(), 2);
  o.faces = false;
  o.plate_cascade.scale_denom = 4;
  ASSERT_TRUE(pv::makeDetectors(o, &d).isOk());
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0]->objectClass(), pv::ObjectClass::kLicensePlate);
  EXPECT_EQ(d[0]->inputScaleDenom(), 4);
  // Nothing to detect; bad options of a chosen detector (not of one left out); a file that does not load.
  o.plates = false;
  EXPECT_EQ(o.validate().code, pv::StatusCode::kInvalidArgument);
  o.plates = true;
  o.face_cascade.scale_denom = 3;  // faces are off: not checked
  EXPECT_TRUE(o.validate().isOk());
  o.faces = true;
  EXPECT_EQ(o.validate().code, pv::StatusCode::kInvalidArgument);
  EXPECT_FALSE(pv::makeDetectors(o, &d).isOk());
  EXPECT_TRUE(d.empty());
  o.face_cascade.scale_denom = 2;
  o.plate_egoblur.model_file = "/nonexistent/lp.jit";  // plates by EgoBlur now: its file
  const pv::Status s = pv::makeDetectors(o, &d);
  EXPECT_FALSE(s.isOk());
  EXPECT_NE(s.message.find("license_plate detector"), std::string::npos) << s.message;
  EXPECT_NE(s.message.find("/nonexistent/lp.jit"), std::string::npos) << s.message;
  EXPECT_TRUE(d.empty());
}

// --- EgoBlur's signature (TorchScript test modules) --------------------------------------------------------------------

TEST(EgoBlur, TensorLayoutBoxesNmsAndThreshold) {
  cv::Mat img(120, 200, CV_8UC3, cv::Scalar(90, 90, 90));
  cv::rectangle(img, cv::Rect(50, 30, 40, 20), cv::Scalar(255, 0, 0), cv::FILLED);  // pure blue (BGR)
  pv::EgoBlurOptions o;
  o.model_file = modelPath("blue_patch.pt");
  std::unique_ptr<pv::Detector> blue, red;
  ASSERT_TRUE(pv::makeEgoBlurDetector(pv::ObjectClass::kFace, o, &blue).isOk()) << o.model_file;
  std::vector<pv::Detection> d;
  ASSERT_TRUE(blue->detect(img, &d).isOk());
  // The shifted copy goes by NMS (IoU 0.8 > 0.3), the 0.30 box by the threshold (0.9).
  ASSERT_EQ(d.size(), 1u);
  EXPECT_FLOAT_EQ(d[0].x0, 50);
  EXPECT_FLOAT_EQ(d[0].y0, 30);
  EXPECT_FLOAT_EQ(d[0].x1, 90);
  EXPECT_FLOAT_EQ(d[0].y1, 50);
  EXPECT_FLOAT_EQ(d[0].score, 0.97f);
  // Channel order: the red model sees no red in a blue patch.
  o.model_file = modelPath("red_patch.pt");
  ASSERT_TRUE(pv::makeEgoBlurDetector(pv::ObjectClass::kFace, o, &red).isOk());
  ASSERT_TRUE(red->detect(img, &d).isOk());
  EXPECT_TRUE(d.empty());
  cv::rectangle(img, cv::Rect(120, 60, 30, 30), cv::Scalar(0, 0, 255), cv::FILLED);
  ASSERT_TRUE(red->detect(img, &d).isOk());
  ASSERT_EQ(d.size(), 1u);
  EXPECT_FLOAT_EQ(d[0].x0, 120);
  // Threshold strictly greater; NMS threshold.
  o.model_file = modelPath("blue_patch.pt");
  o.score_threshold = 0.97f;
  ASSERT_TRUE(pv::makeEgoBlurDetector(pv::ObjectClass::kFace, o, &blue).isOk());
  ASSERT_TRUE(blue->detect(img, &d).isOk());
  EXPECT_TRUE(d.empty());
  o.score_threshold = 0.2f;
  o.nms_iou = 0.9f;
  ASSERT_TRUE(pv::makeEgoBlurDetector(pv::ObjectClass::kFace, o, &blue).isOk());
  ASSERT_TRUE(blue->detect(img, &d).isOk());
  EXPECT_EQ(d.size(), 3u);
  // Not a TorchScript file.
  o.model_file = envPath("UNI_NAV_FACE_PHOTO");
  EXPECT_FALSE(pv::makeEgoBlurDetector(pv::ObjectClass::kFace, o, &blue).isOk());
  o.model_file = "/nonexistent.pt";
  EXPECT_FALSE(pv::makeEgoBlurDetector(pv::ObjectClass::kFace, o, &blue).isOk());
}

// --- End to end --------------------------------------------------------------------------------------------------------

namespace {

struct Recorded {
  std::map<uint16_t, mc::Channel> channels;
  std::map<uint16_t, mc::Schema> schemas;
  std::vector<std::pair<mc::Message, mc::ByteArray>> messages;  // log-time order
  std::vector<mc::Attachment> attachments;
  std::vector<mc::Metadata> metadata;
};

Recorded readAll(const std::string& path) {
  Recorded r;
  std::unique_ptr<mc::FileSource> src;
  EXPECT_TRUE(mc::FileSource::open(path, &src).isOk()) << path;
  if (!src) return r;
  mc::IndexedReader reader;
  EXPECT_TRUE(reader.open(*src).isOk());
  r.channels = reader.summary().channels;
  r.schemas = reader.summary().schemas;
  EXPECT_TRUE(reader
                  .readMessages({}, [&](const mc::Message& m, const mc::Channel&, const mc::Schema*) {
                    r.messages.emplace_back(m, mc::ByteArray(m.data, m.data + m.data_size));
                    return true;
                  })
                  .isOk());
  for (const auto& ai : reader.summary().attachment_indexes) {
    mc::Attachment a;
    EXPECT_TRUE(reader.readAttachment(ai, &a).isOk());
    r.attachments.push_back(a);
  }
  for (const auto& mi : reader.summary().metadata_indexes) {
    mc::Metadata m;
    EXPECT_TRUE(reader.readMetadata(mi, &m).isOk());
    r.metadata.push_back(m);
  }
  return r;
}

mc::CompressedImage decodeImage(const Recorded& r, const mc::Message& m, const mc::ByteArray& data) {
  const mc::Channel& ch = r.channels.at(m.channel_id);
  std::unique_ptr<mc::MessageDecoder> dec;
  EXPECT_TRUE(mc::makeDecoder(&r.schemas.at(ch.schema_id), ch, &dec).isOk());
  mc::Value v;
  mc::CompressedImage img;
  EXPECT_TRUE(dec->decode(data.data(), data.size(), &v).isOk());
  EXPECT_TRUE(mc::fromValue(v, &img).isOk());
  return img;
}

// Where the photograph goes in frame f (1280x720), and its face there.
cv::Rect photoRect(int f) { return cv::Rect(100 + 8 * f, 220, 480, 480); }
cv::Rect faceRect(int f) {
  const cv::Rect p = photoRect(f);
  const double k = 480.0 / 512.0;
  return cv::Rect(p.x + static_cast<int>(kPhotoFace.x * k), p.y + static_cast<int>(kPhotoFace.y * k),
                  static_cast<int>(kPhotoFace.width * k), static_cast<int>(kPhotoFace.height * k));
}
// A blue frame (the blue_patch model's target) around a checkerboard, frames 4..24.
cv::Rect patchRect(int f) { return cv::Rect(800 + 5 * f, 120, 120, 90); }

// A 1 s uni_synth recording (1280x720) whose RGB frames 0..19 carry the photograph (480x480, moving 8 px a frame) and frames
// 4..24 the blue-framed checkerboard, re-encoded at quality 90; every other record copied.
std::string makeFaceRecording() {
  const std::string base = tmpDir() + "/base.mcap", out = tmpDir() + "/faces.mcap";
  if (std::ifstream(out).good()) return out;
  uni_nav::synth::SynthOptions so;
  so.duration_s = 1.0;
  so.out_path = base;
  so.write_tum = false;
  EXPECT_TRUE(uni_nav::synth::writeRecording(so).isOk());
  const Recorded in = readAll(base);
  cv::Mat photo;
  cv::resize(facePhoto(), photo, cv::Size(480, 480), 0, 0, cv::INTER_AREA);
  mc::Writer w;
  mc::WriterOptions wo;
  EXPECT_TRUE(w.open(out, wo).isOk());
  for (auto s : in.schemas) EXPECT_TRUE(w.addSchema(&s.second).isOk());
  for (auto c : in.channels) EXPECT_TRUE(w.addChannel(&c.second).isOk());
  int frame = 0;
  for (const auto& m : in.messages) {
    mc::Message msg = m.first;
    mc::ByteArray data = m.second;
    if (in.channels.at(msg.channel_id).topic == "/camera/rgb/compressed") {
      mc::CompressedImage img = decodeImage(in, msg, data);
      cv::Mat px = decode(img.data);
      if (frame < 20) photo.copyTo(px(photoRect(frame)));
      if (frame >= 4 && frame <= 24) {
        const cv::Rect r = patchRect(frame);
        px(r).setTo(cv::Scalar(255, 0, 0));
        const cv::Rect inner(r.x + 10, r.y + 10, r.width - 20, r.height - 20);
        for (int y = 0; y < inner.height; ++y)
          for (int x = 0; x < inner.width; ++x)
            px.at<cv::Vec3b>(inner.y + y, inner.x + x) = ((x / 4 + y / 4) % 2) ? cv::Vec3b(250, 250, 250) : cv::Vec3b(10, 10, 10);
      }
      img.data = jpegOf(px, 90);
      EXPECT_TRUE(mc::encode(img, mc::Encoding::kProtobuf, &data).isOk());
      ++frame;
    }
    msg.data = data.data();
    msg.data_size = data.size();
    EXPECT_TRUE(w.write(msg).isOk());
  }
  for (const auto& a : in.attachments) EXPECT_TRUE(w.writeAttachment(a).isOk());
  for (const auto& m : in.metadata) EXPECT_TRUE(w.writeMetadata(m).isOk());
  EXPECT_TRUE(w.close().isOk());
  EXPECT_EQ(frame, 30);
  return out;
}

// Everything but the RGB messages byte-identical; the RGB ones with the same times, sequence and fields. Returns the
// (input, output) RGB images per frame.
std::vector<std::pair<cv::Mat, cv::Mat>> compareRecordings(const std::string& a, const std::string& b,
                                                           std::vector<bool>* rgb_identical) {
  const Recorded in = readAll(a), out = readAll(b);
  EXPECT_EQ(in.schemas.size(), out.schemas.size());
  for (const auto& s : in.schemas) {
    EXPECT_TRUE(out.schemas.count(s.first)) << "schema " << s.first;
    if (!out.schemas.count(s.first)) continue;
    const mc::Schema& t = out.schemas.at(s.first);
    EXPECT_EQ(t.name, s.second.name);
    EXPECT_EQ(t.encoding, s.second.encoding);
    EXPECT_EQ(t.data, s.second.data);
  }
  EXPECT_EQ(in.channels.size(), out.channels.size());
  for (const auto& c : in.channels) {
    EXPECT_TRUE(out.channels.count(c.first));
    if (!out.channels.count(c.first)) continue;
    const mc::Channel& t = out.channels.at(c.first);
    EXPECT_EQ(t.topic, c.second.topic);
    EXPECT_EQ(t.message_encoding, c.second.message_encoding);
    EXPECT_EQ(t.schema_id, c.second.schema_id);
    EXPECT_EQ(t.metadata, c.second.metadata);
  }
  std::vector<std::pair<cv::Mat, cv::Mat>> frames;
  EXPECT_EQ(in.messages.size(), out.messages.size());
  for (size_t i = 0; i < std::min(in.messages.size(), out.messages.size()); ++i) {
    const mc::Message &x = in.messages[i].first, &y = out.messages[i].first;
    EXPECT_EQ(x.channel_id, y.channel_id);
    EXPECT_EQ(x.log_time, y.log_time);
    EXPECT_EQ(x.publish_time, y.publish_time);
    EXPECT_EQ(x.sequence, y.sequence);
    if (in.channels.at(x.channel_id).topic != "/camera/rgb/compressed") {
      EXPECT_EQ(in.messages[i].second, out.messages[i].second) << "message " << i << " changed";
      continue;
    }
    rgb_identical->push_back(in.messages[i].second == out.messages[i].second);
    const mc::CompressedImage p = decodeImage(in, x, in.messages[i].second), q = decodeImage(out, y, out.messages[i].second);
    EXPECT_EQ(p.stamp.sec, q.stamp.sec);
    EXPECT_EQ(p.stamp.nsec, q.stamp.nsec);
    EXPECT_EQ(p.frame_id, q.frame_id);
    EXPECT_EQ(p.format, q.format);
    frames.emplace_back(decode(p.data), decode(q.data));
  }
  EXPECT_EQ(in.attachments.size(), out.attachments.size());
  for (size_t i = 0; i < std::min(in.attachments.size(), out.attachments.size()); ++i) {
    EXPECT_EQ(in.attachments[i].name, out.attachments[i].name);
    EXPECT_EQ(in.attachments[i].data, out.attachments[i].data);
    EXPECT_EQ(in.attachments[i].log_time, out.attachments[i].log_time);
    EXPECT_EQ(in.attachments[i].media_type, out.attachments[i].media_type);
  }
  EXPECT_EQ(in.metadata.size() + 1, out.metadata.size());
  for (size_t i = 0; i < in.metadata.size() && i < out.metadata.size(); ++i) {
    EXPECT_EQ(in.metadata[i].name, out.metadata[i].name);
    EXPECT_EQ(in.metadata[i].metadata, out.metadata[i].metadata);
  }
  if (!out.metadata.empty()) {
    const mc::Metadata& md = out.metadata.back();
    EXPECT_EQ(md.name, "uni_anonymize");
    EXPECT_TRUE(md.metadata.count("detectors"));
    EXPECT_TRUE(md.metadata.count("classes"));
    EXPECT_EQ(md.metadata.at("rgb_frames"), "30");
  }
  return frames;
}

}  // namespace

TEST(Anonymize, CascadeBlursTheFaceAndKeepsEverythingElse) {
  const std::string in = makeFaceRecording(), out = tmpDir() + "/faces_cascade.mcap";
  pv::CascadeOptions fc;
  fc.file = pv::kDefaultFaceCascade;
  std::unique_ptr<pv::Detector> face;
  ASSERT_TRUE(pv::makeCascadeDetector(pv::ObjectClass::kFace, fc, &face).isOk());
  pv::AnonymizeOptions o;
  o.preview_dir = tmpDir();
  pv::AnonymizeReport r;
  const pv::Status s = pv::anonymizeRecording(in, out, o, {face.get()}, &r);
  ASSERT_TRUE(s.isOk()) << s.describe();
  EXPECT_FALSE(std::ifstream(out + ".partial").good());
  EXPECT_EQ(r.rgb_frames, 30u);
  EXPECT_EQ(r.frames_detected, 30u);
  EXPECT_EQ(r.source_quality, 90);
  EXPECT_GE(r.classes["face"].frames_with_detection, 16u);  // the face is in 20 frames
  EXPECT_EQ(r.frames_reencoded + r.frames_unchanged, 30u);
  EXPECT_TRUE(std::ifstream(r.preview_png).good()) << r.preview_png;
  std::vector<bool> same;
  const auto frames = compareRecordings(in, out, &same);
  ASSERT_EQ(frames.size(), 30u);
  for (int f = 0; f < 20; ++f) {
    const cv::Rect face_r = faceRect(f);
    const cv::Rect inner(face_r.x + 18, face_r.y + 22, face_r.width - 36, face_r.height - 44);
    const double before = hfEnergy(frames[f].first, inner), after = hfEnergy(frames[f].second, inner);
    EXPECT_LT(after, 0.2 * before) << "frame " << f << ": face not blurred (" << before << " -> " << after << ")";
    // Away from the photograph the frame barely changes (one more JPEG generation at the same tables).
    cv::Mat diff;
    cv::absdiff(frames[f].first, frames[f].second, diff);
    cv::Rect keep = photoRect(f);
    keep -= cv::Point(40, 40);
    keep += cv::Size(80, 80);
    diff(keep & cv::Rect(0, 0, diff.cols, diff.rows)).setTo(cv::Scalar::all(0));
    EXPECT_LT(cv::mean(diff)[0], 1.0) << "frame " << f;
  }
  // Frames the face left (and no detection held over) keep their bytes.
  int identical_late = 0;
  for (int f = 24; f < 30; ++f) identical_late += same[f] ? 1 : 0;
  EXPECT_GE(identical_late, 5);
  EXPECT_EQ(static_cast<uint64_t>(std::count(same.begin(), same.end(), true)), r.frames_unchanged);
}

TEST(Anonymize, EgoBlurPathEveryThirdFrameWithTracking) {
  const std::string in = makeFaceRecording(), out = tmpDir() + "/faces_egoblur.mcap";
  pv::EgoBlurOptions eo;
  eo.model_file = modelPath("blue_patch.pt");
  std::unique_ptr<pv::Detector> det;
  ASSERT_TRUE(pv::makeEgoBlurDetector(pv::ObjectClass::kLicensePlate, eo, &det).isOk());
  pv::AnonymizeOptions o;
  o.detect_every = 3;
  o.track.hold_frames = 2;
  o.track.max_gap_frames = 3;
  o.blur.ellipse = false;
  pv::AnonymizeReport r;
  ASSERT_TRUE(pv::anonymizeRecording(in, out, o, {det.get()}, &r).isOk());
  EXPECT_EQ(r.frames_detected, 10u);
  // Detection frames 6, 9, ..., 24 see the patch (frames 4..24): 7 of them.
  EXPECT_EQ(r.classes["license_plate"].frames_with_detection, 7u);
  std::vector<bool> same;
  const auto frames = compareRecordings(in, out, &same);
  ASSERT_EQ(frames.size(), 30u);
  // Every frame from the first detection (6) to the last (24), and those held around them, is blurred in the patch.
  for (int f = 6; f <= 24; ++f) {
    const cv::Rect r = patchRect(f);
    const cv::Rect inner(r.x + 14, r.y + 14, r.width - 28, r.height - 28);
    EXPECT_LT(hfEnergy(frames[f].second, inner), 0.1 * hfEnergy(frames[f].first, inner)) << "frame " << f;
  }
  for (int f = 0; f < 4; ++f) EXPECT_TRUE(same[f]) << "frame " << f;
  for (int f = 27; f < 30; ++f) EXPECT_TRUE(same[f]) << "frame " << f;
  // detect_every 3 needs hold >= 2 and max_gap >= 3.
  o.track.hold_frames = 1;
  EXPECT_FALSE(o.validate().isOk());
}

TEST(Anonymize, RefusesBadInput) {
  pv::CascadeOptions fc;
  fc.file = pv::kDefaultFaceCascade;
  std::unique_ptr<pv::Detector> face;
  ASSERT_TRUE(pv::makeCascadeDetector(pv::ObjectClass::kFace, fc, &face).isOk());
  pv::AnonymizeReport r;
  const std::string junk = tmpDir() + "/junk.mcap";
  FILE* f = std::fopen(junk.c_str(), "wb");
  std::fputs("not an mcap file at all", f);
  std::fclose(f);
  EXPECT_EQ(pv::anonymizeRecording(junk, tmpDir() + "/o.mcap", {}, {face.get()}, &r).code, pv::StatusCode::kNotMcap);
  EXPECT_FALSE(pv::anonymizeRecording("/nonexistent.mcap", tmpDir() + "/o.mcap", {}, {face.get()}, &r).isOk());
  EXPECT_FALSE(std::ifstream(tmpDir() + "/o.mcap").good());
  const std::string in = makeFaceRecording();
  EXPECT_FALSE(pv::anonymizeRecording(in, in, {}, {face.get()}, &r).isOk());
  EXPECT_FALSE(pv::anonymizeRecording(in, tmpDir() + "/o.mcap", {}, {}, &r).isOk());
}
