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
#include "uni_nav/ros/mcap_conversion.h"
#include "uni_nav/ros/params.h"

namespace uni_nav {

struct ReplayOptions {
  std::string file;
  double rate = 1.0;       ///< playback speed factor, > 0
  double start = 0.0;      ///< s from the first message
  double duration = 0.0;   ///< s; 0 = to the end
  bool loop = false;
  bool publish_clock = true;
  double clock_rate = 100.0;  ///< Hz of /clock while waiting between messages
  bool start_paused = false;
  int queue_size = 10;
  std::vector<std::string> topics;   ///< include only these (empty: all)
  std::vector<std::string> exclude;  ///< never these
  std::string topic_prefix;          ///< prepended to every published topic
  double delay = 0.5;                ///< s to wait after advertising, before the first message
};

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

  /// Plays until the end (or forever with ~loop); returns when done or on shutdown.
  void run() {
    // Give subscribers time to connect to the publishers advertised in open().
    if (o_.delay > 0) ros::WallDuration(o_.delay).sleep();
    const mcap::Summary& sum = reader_.summary();
    const uint64_t first = sum.statistics.message_start_time;
    mcap::ReadMessageOptions ro;
    ro.topics = wanted_;
    ro.start = first + static_cast<uint64_t>(o_.start * 1e9);
    if (o_.duration > 0) ro.end = ro.start + static_cast<uint64_t>(o_.duration * 1e9);
    do {
      restarted_ = published_ > 0;
      bool have_origin = false;
      ros::WallTime wall_origin;
      uint64_t log_origin = 0;
      const mcap::Status s = reader_.readMessages(
          ro,
          [&](const mcap::Message& m, const mcap::Channel& c, const mcap::Schema*) {
            if (!ros::ok()) return false;
            if (!have_origin) {
              have_origin = true;
              wall_origin = ros::WallTime::now();
              log_origin = m.log_time;
            }
            // Wait for the message's time (publishing /clock meanwhile); pause / step hold the clock.
            const double offset = (m.log_time - log_origin) / 1e9 / o_.rate;
            while (ros::ok()) {
              if (waitWhilePaused(&wall_origin)) {
                // A step: publish this message now, and let time continue from it.
                wall_origin = ros::WallTime::now() - ros::WallDuration(offset);
                break;
              }
              const double now = (ros::WallTime::now() - wall_origin).toSec();
              if (now >= offset) break;
              const double left = offset - now;
              publishClock(log_origin + static_cast<uint64_t>(now * o_.rate * 1e9));
              ros::WallDuration(std::min(left, 1.0 / o_.clock_rate)).sleep();
            }
            publishClock(m.log_time);
            publish(m, c);
            return true;
          },
          [&](const mcap::Status& p) { ROS_WARN("mcap_replay: %s", p.describe(o_.file).c_str()); });
      if (!s) ROS_ERROR("mcap_replay: %s", s.describe(o_.file).c_str());
    } while (o_.loop && ros::ok());
    ROS_INFO("mcap_replay: done (%lu messages published)", static_cast<unsigned long>(published_));
  }

 private:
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
};

}  // namespace uni_nav

int main(int argc, char** argv) {
  ros::init(argc, argv, "mcap_replay");
  ros::NodeHandle nh, pnh("~");
  uni_nav::ReplayOptions o;
  uni_nav::ParamReader params(pnh);
  params.get("file", o.file);
  params.get("rate", o.rate);
  params.get("start", o.start);
  params.get("duration", o.duration);
  params.get("loop", o.loop);
  params.get("publish_clock", o.publish_clock);
  params.get("clock_rate", o.clock_rate);
  params.get("start_paused", o.start_paused);
  params.get("queue_size", o.queue_size);
  params.get("topics", o.topics);
  params.get("exclude", o.exclude);
  params.get("topic_prefix", o.topic_prefix);
  params.get("delay", o.delay);
  auto problems = params.problems();
  if (o.file.empty()) problems.push_back("~file (the MCAP recording) must be set");
  if (!(o.rate > 0.0)) problems.push_back("~rate must be > 0");
  if (!(o.start >= 0.0)) problems.push_back("~start must be >= 0");
  if (!(o.duration >= 0.0)) problems.push_back("~duration must be >= 0 (0: to the end)");
  if (!(o.clock_rate > 0.0)) problems.push_back("~clock_rate must be > 0");
  if (o.queue_size < 1) problems.push_back("~queue_size must be >= 1");
  if (!(o.delay >= 0.0)) problems.push_back("~delay must be >= 0");
  if (!uni_nav::reportParameterProblems(ros::this_node::getName(), problems)) return 1;
  uni_nav::McapReplayNode node(nh, pnh, o);
  if (!node.open()) return 1;
  ros::AsyncSpinner spinner(1);  // services while playing
  spinner.start();
  node.run();
  return 0;
}
