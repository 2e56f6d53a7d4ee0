#include "uni_nav/ros/frame_source.h"

#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Image.h>
#include <tf2/buffer_core.h>
#include <tf2_msgs/TFMessage.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>

#include "uni_nav/recording/reader.h"
#include "uni_nav/ros/image_conversion.h"

namespace uni_nav {

namespace {

double toSeconds(const ros::Time& t) { return static_cast<double>(t.sec) + static_cast<double>(t.nsec) * 1e-9; }

ros::Time fromSeconds(double s) {
  if (!(s > 0)) return ros::Time(0, 0);
  if (s > 4.29e9) return ros::TIME_MAX;
  return ros::Time(s);
}

bool containsWord(const std::string& topic, const char* word) { return topic.find(word) != std::string::npos; }

mcap::Timestamp offsetNs(double s) { return static_cast<mcap::Timestamp>(std::llround(s * 1e9)); }

}  // namespace

InputKind sniffInput(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  char magic[13] = {};
  f.read(magic, sizeof magic);
  const std::string m(magic, static_cast<size_t>(f.gcount()));
  if (m.rfind("#ROSBAG V", 0) == 0) return InputKind::kBag;
  if (m.size() >= 8 && m.compare(0, 8, std::string("\x89MCAP0\r\n", 8)) == 0) return InputKind::kMcap;
  return InputKind::kUnknown;
}

FrameSource::~FrameSource() = default;

void FrameSource::addProblem(const std::string& problem) {
  if (problem_count_++ < 10) problems_.push_back(problem);
}

JobStatus FrameSource::open(const std::string& path, const FrameSourceOptions& o, std::unique_ptr<FrameSource>* out) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::exists(path, ec)) return JobStatus::badInput(path + ": no such file");
  if (fs::is_directory(path, ec)) return JobStatus::badInput(path + ": is a directory, not a bag or recording");
  std::unique_ptr<FrameSource> src(new FrameSource());
  src->path_ = path;
  src->kind_ = sniffInput(path);
  if (src->kind_ == InputKind::kUnknown) return JobStatus::badInput(path + ": neither a ROS bag nor an MCAP file");

  if (src->kind_ == InputKind::kBag) {
    auto bag = std::make_shared<rosbag::Bag>();
    try {
      bag->open(path, rosbag::bagmode::Read);
    } catch (const std::exception& e) {
      return JobStatus::badInput(path + ": not a readable ROS bag: " + e.what());
    }
    std::vector<std::pair<std::string, std::string>> topics;  // in connection order, unique
    {
      rosbag::View all(*bag);
      src->begin_ = toSeconds(all.getBeginTime());
      src->end_ = toSeconds(all.getEndTime());
      std::set<std::string> seen;
      for (const rosbag::ConnectionInfo* c : all.getConnections())
        if (seen.insert(c->topic).second) topics.emplace_back(c->topic, c->datatype);
    }
    auto typeOf = [&](const std::string& topic) -> std::string {
      for (const auto& [t, ty] : topics)
        if (t == topic) return ty;
      return "";
    };
    std::string image_list;
    for (const auto& [t, ty] : topics)
      if (ty == "sensor_msgs/CompressedImage" || ty == "sensor_msgs/Image") image_list += " " + t + " [" + ty + "]";
    if (image_list.empty()) image_list = " none";
    if (!o.image_topic.empty()) {
      const std::string ty = typeOf(o.image_topic);
      if (ty.empty()) return JobStatus::badInput(path + ": no topic " + o.image_topic + "; image topics:" + image_list);
      if (ty != "sensor_msgs/CompressedImage" && ty != "sensor_msgs/Image")
        return JobStatus::badInput(path + ": " + o.image_topic + " is " + ty +
                                   ", not sensor_msgs/CompressedImage or sensor_msgs/Image");
      src->image_topic_ = o.image_topic;
    } else {
      for (const auto& [t, ty] : topics)
        if (ty == "sensor_msgs/CompressedImage" && src->image_topic_.empty()) src->image_topic_ = t;
      for (int pass = 0; pass < 2 && src->image_topic_.empty(); ++pass)
        for (const auto& [t, ty] : topics)
          if (ty == "sensor_msgs/Image" && src->image_topic_.empty() &&
              (pass == 1 || (!containsWord(t, "depth") && !containsWord(t, "confidence"))))
            src->image_topic_ = t;
      if (src->image_topic_.empty())
        return JobStatus::badInput(path + ": no image topic (sensor_msgs/CompressedImage or sensor_msgs/Image)");
    }
    src->image_type_ = typeOf(src->image_topic_);
    src->range_start_ = src->begin_ + o.start.value_or(0.0);
    src->range_end_ = o.end ? src->begin_ + *o.end : std::numeric_limits<double>::infinity();
    src->bag_ = std::move(bag);
  } else {
    src->profile_ = recording::defaultProfile();
    if (!o.profile_file.empty()) {
      const recording::Status s = recording::loadProfile(o.profile_file, &src->profile_);
      if (!s) return JobStatus::badInput(s.describe());
    }
    if (!o.image_topic.empty()) src->profile_.source(recording::Stream::kRgb).topics = {o.image_topic};
    if (!o.pose_topic.empty()) src->profile_.source(recording::Stream::kPose).topics = {o.pose_topic};
    auto rec = std::make_unique<recording::RecordingReader>();
    const recording::Status s = rec->open(path, src->profile_);
    if (!s) return JobStatus::badInput(s.describe(path));
    for (const auto& p : rec->openProblems()) src->addProblem(p.describe(path));
    const recording::StreamBinding* rgb = rec->binding(recording::Stream::kRgb);
    if (!rgb) {
      std::string why;
      for (const auto& k : rec->skippedChannels())
        if (k.reason.find("no stream") == std::string::npos) why += "; " + k.topic + ": " + k.reason;
      std::string wanted;
      for (const auto& t : src->profile_.source(recording::Stream::kRgb).topics) wanted += " " + t;
      return JobStatus::badInput(path + ": no image stream (RGB topics of the profile:" +
                                 (wanted.empty() ? " none" : wanted) + ")" + why);
    }
    src->image_topic_ = rgb->topic;
    src->image_type_ = rgb->schema_name;
    // The input's span: the first and last message (statistics, else what the reader found).
    const mcap::Summary& sum = rec->summary();
    const bool stats = sum.has_statistics && sum.statistics.message_count;
    const mcap::Timestamp first = stats ? sum.statistics.message_start_time : rec->info().start_log_time;
    const mcap::Timestamp last = stats ? sum.statistics.message_end_time : rec->info().end_log_time;
    src->begin_ = static_cast<double>(first) * 1e-9;
    src->end_ = static_cast<double>(last) * 1e-9;
    src->range_start_ = static_cast<double>(first + offsetNs(o.start.value_or(0.0))) * 1e-9;
    src->range_end_ = o.end ? static_cast<double>(first + offsetNs(*o.end)) * 1e-9
                            : std::numeric_limits<double>::infinity();
    src->recording_ = std::move(rec);
  }
  *out = std::move(src);
  return JobStatus::ok();
}

JobStatus FrameSource::read(const std::function<bool(SourceFrame&&)>& on_frame) {
  if (kind_ == InputKind::kBag) {
    const double t1 = std::isinf(range_end_) ? end_ + 1.0 : range_end_;
    rosbag::View v(*bag_, rosbag::TopicQuery(image_topic_), fromSeconds(range_start_), fromSeconds(t1));
    for (const rosbag::MessageInstance& m : v) {
      if (toSeconds(m.getTime()) >= t1) break;  // end exclusive
      SourceFrame f;
      f.message_time = toSeconds(m.getTime());
      if (const auto c = m.instantiate<sensor_msgs::CompressedImage>()) {
        f.stamp = c->header.stamp.isZero() ? f.message_time : toSeconds(c->header.stamp);
        f.frame_id = c->header.frame_id;
        f.encoding = c->format;
        f.compressed = true;
        f.decode = [c](std::string* error) { return compressedToRgb(c->data.data(), c->data.size(), c->format, error); };
      } else if (const auto r = m.instantiate<sensor_msgs::Image>()) {
        f.stamp = r->header.stamp.isZero() ? f.message_time : toSeconds(r->header.stamp);
        f.frame_id = r->header.frame_id;
        f.encoding = r->encoding;
        f.compressed = false;
        f.decode = [r](std::string* error) { return rosImageToRgb(*r, error); };
      } else {
        continue;
      }
      if (!on_frame(std::move(f))) break;
    }
    return JobStatus::ok();
  }
  const mcap::Timestamp start_ns = offsetNs(range_start_);
  const mcap::Timestamp end_ns =
      std::isinf(range_end_) ? std::numeric_limits<mcap::Timestamp>::max() : offsetNs(range_end_);
  recording::ReadOptions ro;
  ro.streams = {recording::Stream::kRgb};
  ro.start = start_ns;
  ro.end = end_ns;
  const std::string camera_frame = profile_.frames.camera;
  const recording::Status rs = recording_->read(
      ro,
      [&](const recording::Sample& smp) {
        const mcap::CompressedImage* img = smp.rgb();
        if (!img) return true;
        SourceFrame f;
        f.message_time = static_cast<double>(smp.log_time) * 1e-9;
        f.stamp = (smp.stamp.sec == 0 && smp.stamp.nsec == 0)
                      ? f.message_time
                      : static_cast<double>(smp.stamp.sec) + static_cast<double>(smp.stamp.nsec) * 1e-9;
        f.frame_id = camera_frame;
        f.encoding = img->format;
        f.compressed = true;
        auto copy = std::make_shared<const mcap::CompressedImage>(*img);
        f.decode = [copy](std::string* error) {
          return compressedToRgb(copy->data.data(), copy->data.size(), copy->format, error);
        };
        return on_frame(std::move(f));
      },
      [&](const recording::Status& p) { addProblem(p.describe(path_)); });
  if (!rs) return JobStatus::badInput(rs.describe(path_));
  return JobStatus::ok();
}

BagTransforms readBagTransforms(rosbag::Bag& bag, double t0, double t1, double margin) {
  BagTransforms out;
  std::vector<std::string> tf_topics;
  {
    rosbag::View all(bag);
    for (const rosbag::ConnectionInfo* c : all.getConnections())
      if ((c->topic == "/tf" || c->topic == "/tf_static") && c->datatype == "tf2_msgs/TFMessage" &&
          std::find(tf_topics.begin(), tf_topics.end(), c->topic) == tf_topics.end())
        tf_topics.push_back(c->topic);
  }
  if (tf_topics.empty()) return out;
  const double span = std::isinf(t1) ? 1e6 : t1 - t0;
  out.buffer = std::make_shared<tf2::BufferCore>(ros::Duration(std::max(10.0, span + 4 * margin)));
  std::set<std::string> parents, children;
  rosbag::View v(bag, rosbag::TopicQuery(tf_topics));
  for (const rosbag::MessageInstance& m : v) {
    const auto tf = m.instantiate<tf2_msgs::TFMessage>();
    if (!tf) continue;
    const bool is_static = m.getTopic() == "/tf_static";
    for (const auto& t : tf->transforms) {
      if (!is_static && (toSeconds(t.header.stamp) < t0 - margin || toSeconds(t.header.stamp) > t1 + margin))
        continue;
      parents.insert(t.header.frame_id);
      children.insert(t.child_frame_id);
      out.buffer->setTransform(t, "bag", is_static);
      if (!is_static) ++out.dynamic;
    }
  }
  out.parents.assign(parents.begin(), parents.end());
  out.children.assign(children.begin(), children.end());
  return out;
}

}  // namespace uni_nav
