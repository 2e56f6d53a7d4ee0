// mcap_replay_node: publishes an MCAP recording's channels as standard ROS messages in real time (or faster/slower),
// with /clock for use_sim_time. See README.md, "ROS API".
#include <ros/ros.h>
#include <rosgraph_msgs/Clock.h>
#include <std_srvs/SetBool.h>
#include <std_srvs/Trigger.h>

#include <atomic>
#include <condition_variable>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>

#include "uni_nav/mcap/reader.h"
#include "uni_nav/node_options.h"
#include "uni_nav/recording/profile.h"
#include "uni_nav/recording/reader.h"
#include "uni_nav/ros/mcap_conversion.h"
#include "uni_nav/ros/recording_conversion.h"
#include "uni_nav/ros/params.h"

namespace uni_nav {

class McapReplayNode {
 public:
  McapReplayNode(ros::NodeHandle& nh, ros::NodeHandle& pnh, const ReplayOptions& o) : nh_(nh), o_(o) {
    clock_pub_ = nh.advertise<rosgraph_msgs::Clock>("/clock", 10);
    pause_srv_ = pnh.advertiseService("pause", &McapReplayNode::onPause, this);
    step_srv_ = pnh.advertiseService("step", &McapReplayNode::onStep, this);
    paused_ = o.start_paused;
  }

  bool open() {
    mcap::Status s = mcap::FileSource::open(o_.file, &src_);
    if (s) s = reader_.open(*src_);
    if (!s) {
      ROS_FATAL("mcap_replay: cannot read %s: %s", o_.file.c_str(), s.describe().c_str());
      return false;
    }
    const mcap::Summary& sum = reader_.summary();
    if (!sum.scan_status.isOk())
      ROS_WARN("mcap_replay: %s is damaged, replaying every complete message: %s", o_.file.c_str(),
               sum.scan_status.describe().c_str());
    if (o_.profile != "none" && openRecording()) return true;
    const std::set<std::string> include(o_.topics.begin(), o_.topics.end());
    const std::set<std::string> exclude(o_.exclude.begin(), o_.exclude.end());
    for (const auto& kv : sum.channels) {
      const mcap::Channel& c = kv.second;
      if ((!include.empty() && !include.count(c.topic)) || exclude.count(c.topic)) continue;
      const auto sc = sum.schemas.find(c.schema_id);
      std::unique_ptr<ChannelConverter> conv;
      const mcap::Status cs = ChannelConverter::create(c, sc == sum.schemas.end() ? nullptr : &sc->second, &conv);
      if (!cs) {
        ROS_WARN("mcap_replay: skipping topic %s: %s", c.topic.c_str(), cs.message.c_str());
        continue;
      }
      Output& out = outputs_[c.id];
      out.topic = o_.topic_prefix + c.topic;
      out.converter = std::move(conv);
      topic_tools::ShapeShifter prototype;
      out.converter->describe(&prototype);
      out.pub = prototype.advertise(nh_, out.topic, static_cast<uint32_t>(o_.queue_size), out.converter->latching());
      wanted_.insert(c.topic);
    }
    ROS_INFO("mcap_replay: %s: %zu of %zu channels, %.1f s, rate %.2f%s", o_.file.c_str(), outputs_.size(),
             sum.channels.size(), (sum.statistics.message_end_time - sum.statistics.message_start_time) / 1e9,
             o_.rate, o_.loop ? ", looping" : "");
    return !outputs_.empty();
  }

  // Recording mode: the profile's streams as camera / depth / VIO / IMU / GPS topics (see RecordingToRos).
  bool openRecording() {
    profile_ = recording::defaultProfile();
    if (o_.profile != "auto" && o_.profile != "default") {
      const mcap::Status s = recording::loadProfile(o_.profile, &profile_);
      if (!s) {
        ROS_FATAL("mcap_replay: ~profile: %s", s.describe().c_str());
        ros::shutdown();
        return false;
      }
    }
    const mcap::Status s = recording_.open(*src_, profile_);
    const bool found = s && (o_.profile == "auto" ? recording_.binding(recording::Stream::kRgb) != nullptr
                                                  : !recording_.bindings().empty());
    if (!found) {
      if (o_.profile != "auto")
        ROS_WARN("mcap_replay: no stream of profile '%s' in %s: replaying channels one by one",
                 profile_.name.c_str(), o_.file.c_str());
      return false;
    }
    recording_mode_ = true;
    to_ros_.reset(new RecordingToRos(profile_, RecordingTopics{}, o_.decode_rgb));
    for (const RosOutput& p : to_ros_->prototypes())
      rec_pubs_[p.topic] = const_cast<topic_tools::ShapeShifter&>(p.message).advertise(
          nh_, o_.topic_prefix + p.topic, static_cast<uint32_t>(o_.queue_size), p.latched);
    for (const auto& b : recording_.bindings())
      ROS_INFO("mcap_replay: stream %s <- %s [%s]", recording::streamName(b.stream), b.topic.c_str(),
               b.schema_name.c_str());
    for (const auto& k : recording_.skippedChannels())
      ROS_WARN("mcap_replay: skipping topic %s: %s", k.topic.c_str(), k.reason.c_str());
    return true;
  }

  void runRecording() {
    recording::ReadOptions ro;
    const uint64_t first = recording_.info().start_log_time;
    ro.start = first + static_cast<uint64_t>(o_.start * 1e9);
    if (o_.duration > 0) ro.end = ro.start + static_cast<uint64_t>(o_.duration * 1e9);
    std::vector<RosOutput> outs;
    do {
      restarted_ = published_ > 0;
      Pacer pacer(this);
      bool sent_static = false;
      const mcap::Status s = recording_.read(
          ro,
          [&](const recording::Sample& smp) {
            if (!pacer.waitFor(smp.log_time)) return false;
            if (!sent_static) {
              const RosOutput st = to_ros_->staticTransforms(toRosTime(smp.log_time));
              rec_pubs_.at(st.topic).publish(st.message);
              sent_static = true;
            }
            outs.clear();
            const mcap::Status cs = to_ros_->convert(smp, &outs);
            if (!cs && warned_streams_.insert(smp.stream).second)
              ROS_WARN("mcap_replay: stream %s: %s (further errors on it not shown)", recording::streamName(smp.stream),
                       cs.message.c_str());
            for (const RosOutput& o : outs) {
              rec_pubs_.at(o.topic).publish(o.message);
              ++published_;
            }
            return true;
          },
          [&](const mcap::Status& p) { ROS_WARN("mcap_replay: %s", p.describe(o_.file).c_str()); });
      readFailed(s);
    } while (o_.loop && ros::ok());
    ROS_INFO("mcap_replay: done (%lu messages published)", static_cast<unsigned long>(published_));
  }

  /// Plays until the end (or forever with ~loop); returns when done or on shutdown. False when the file could not
  /// be replayed completely (e.g. messages whose channel has no Channel record in the file).
  bool run() {
    // Give subscribers time to connect to the publishers advertised in open().
    if (o_.delay > 0) ros::WallDuration(o_.delay).sleep();
    if (recording_mode_) runRecording();
    else runChannels();
    return complete_;
  }

  void runChannels() {
    const mcap::Summary& sum = reader_.summary();
    const uint64_t first = sum.statistics.message_start_time;
    mcap::ReadMessageOptions ro;
    ro.topics = wanted_;
    ro.start = first + static_cast<uint64_t>(o_.start * 1e9);
    if (o_.duration > 0) ro.end = ro.start + static_cast<uint64_t>(o_.duration * 1e9);
    do {
      restarted_ = published_ > 0;
      Pacer pacer(this);
      const mcap::Status s = reader_.readMessages(
          ro,
          [&](const mcap::Message& m, const mcap::Channel& c, const mcap::Schema*) {
            if (!pacer.waitFor(m.log_time)) return false;
            publish(m, c);
            return true;
          },
          [&](const mcap::Status& p) { ROS_WARN("mcap_replay: %s", p.describe(o_.file).c_str()); });
      readFailed(s);
    } while (o_.loop && ros::ok());
    ROS_INFO("mcap_replay: done (%lu messages published)", static_cast<unsigned long>(published_));
  }

 private:
  // A pass that did not deliver everything: said in the log, and the node exits with status 1.
  void readFailed(const mcap::Status& s) {
    if (s) return;
    ROS_ERROR("mcap_replay: %s", s.describe(o_.file).c_str());
    complete_ = false;
  }

  // Paces messages by their log time at ~rate, publishing /clock while waiting; pause and step hold time.
  class Pacer {
   public:
    explicit Pacer(McapReplayNode* node) : n_(node) {}
    /// Waits until `log_time` is due; false on shutdown.
    bool waitFor(uint64_t log_time) {
      if (!have_origin_) {
        have_origin_ = true;
        wall_origin_ = ros::WallTime::now();
        log_origin_ = log_time;
      }
      const double offset = (log_time - log_origin_) / 1e9 / n_->o_.rate;
      while (ros::ok()) {
        if (n_->waitWhilePaused(&wall_origin_)) {
          // A step: this message now, and time continues from it.
          wall_origin_ = ros::WallTime::now() - ros::WallDuration(offset);
          break;
        }
        const double now = (ros::WallTime::now() - wall_origin_).toSec();
        if (now >= offset) break;
        n_->publishClock(log_origin_ + static_cast<uint64_t>(now * n_->o_.rate * 1e9));
        ros::WallDuration(std::min(offset - now, 1.0 / n_->o_.clock_rate)).sleep();
      }
      if (!ros::ok()) return false;
      n_->publishClock(log_time);
      return true;
    }

   private:
    McapReplayNode* n_;
    bool have_origin_ = false;
    ros::WallTime wall_origin_;
    uint64_t log_origin_ = 0;
  };

  struct Output {
    std::string topic;
    std::unique_ptr<ChannelConverter> converter;
    ros::Publisher pub;
    bool warned = false;
  };

  void publishClock(uint64_t ns) {
    if (!o_.publish_clock) return;
    if (ns < last_clock_ && !restarted_) ns = last_clock_;  // never backwards within one pass
    restarted_ = false;
    last_clock_ = ns;
    rosgraph_msgs::Clock c;
    c.clock = toRosTime(ns);
    clock_pub_.publish(c);
  }

  void publish(const mcap::Message& m, const mcap::Channel& c) {
    Output& out = outputs_.at(c.id);
    ros::Time stamp;
    const mcap::Status s = out.converter->convert(m, &shape_, &stamp);
    if (!s) {
      if (!out.warned) ROS_WARN("mcap_replay: topic %s: %s (further errors on it not shown)", c.topic.c_str(),
                                s.message.c_str());
      out.warned = true;
      return;
    }
    out.pub.publish(shape_);
    ++published_;
  }

  // Blocks while paused (shifting the wall origin so that time does not run on). True when a step was requested.
  bool waitWhilePaused(ros::WallTime* wall_origin) {
    if (!paused_) return false;
    const ros::WallTime paused_at = ros::WallTime::now();
    while (ros::ok() && paused_ && !step_) ros::WallDuration(0.01).sleep();
    *wall_origin += ros::WallTime::now() - paused_at;
    if (step_) {
      step_ = false;
      return true;
    }
    return false;
  }

  bool onPause(std_srvs::SetBool::Request& req, std_srvs::SetBool::Response& res) {
    paused_ = req.data;
    res.success = true;
    res.message = paused_ ? "paused" : "playing";
    ROS_INFO("mcap_replay: %s", res.message.c_str());
    return true;
  }

  bool onStep(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& res) {
    if (!paused_) {
      res.success = false;
      res.message = "not paused (call ~pause with data: true first)";
      return true;
    }
    step_ = true;
    res.success = true;
    res.message = "stepped one message";
    return true;
  }

  ros::NodeHandle nh_;
  ReplayOptions o_;
  ros::Publisher clock_pub_;
  ros::ServiceServer pause_srv_, step_srv_;
  std::unique_ptr<mcap::FileSource> src_;
  mcap::IndexedReader reader_;
  std::map<uint16_t, Output> outputs_;
  std::set<std::string> wanted_;
  topic_tools::ShapeShifter shape_;
  std::atomic<bool> paused_{false}, step_{false};
  uint64_t published_ = 0;
  uint64_t last_clock_ = 0;
  bool restarted_ = false;  ///< a new loop pass: /clock jumps back to the start once
  bool complete_ = true;    ///< every pass delivered every message
  // Recording mode.
  bool recording_mode_ = false;
  recording::RecordingProfile profile_;
  recording::RecordingReader recording_;
  std::unique_ptr<RecordingToRos> to_ros_;
  std::map<std::string, ros::Publisher> rec_pubs_;
  std::set<recording::Stream> warned_streams_;
};

}  // namespace uni_nav

int main(int argc, char** argv) {
  ros::init(argc, argv, "mcap_replay");
  ros::NodeHandle nh, pnh("~");
  uni_nav::ReplayOptions o;
  uni_nav::ParamReader params(pnh);
  auto problems = params.readAndValidate(o);
  if (!uni_nav::reportParameterProblems(ros::this_node::getName(), problems)) return 1;
  uni_nav::McapReplayNode node(nh, pnh, o);
  if (!node.open()) return 1;
  ros::AsyncSpinner spinner(1);  // services while playing
  spinner.start();
  return node.run() ? 0 : 1;
}
