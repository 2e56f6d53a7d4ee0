// waypoint_controller_node: ROS adapter of uni_nav::WaypointController. See README.md, "ROS API".
#include <diagnostic_updater/diagnostic_updater.h>
#include <geometry_msgs/Twist.h>
#include <geometry_msgs/TwistStamped.h>
#include <ros/ros.h>
#include <std_msgs/Bool.h>
#include <tf2/LinearMath/Matrix3x3.h>
#include <tf2/LinearMath/Quaternion.h>
#include <tf2_geometry_msgs/tf2_geometry_msgs.h>
#include <tf2_ros/transform_listener.h>

#include <cmath>

#include "uni_nav/ControllerState.h"
#include "uni_nav/Waypoints.h"
#include "uni_nav/command_summary.h"
#include "uni_nav/node_options.h"
#include "uni_nav/ros/params.h"
#include "uni_nav/ros/safe_spin.h"
#include "uni_nav/waypoint_controller.h"

namespace uni_nav {

namespace {

// Yaw of a pose; has_yaw is false for an all-zero quaternion (a model without heading output, e.g. NoMaD).
Waypoint2D toWaypoint(const geometry_msgs::Pose& p) {
  Waypoint2D w;
  w.x = p.position.x;
  w.y = p.position.y;
  const auto& q = p.orientation;
  const double norm = std::sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w);
  if (norm > 1e-6 && std::isfinite(norm)) {
    double roll, pitch, yaw;
    tf2::Matrix3x3(tf2::Quaternion(q.x / norm, q.y / norm, q.z / norm, q.w / norm)).getRPY(roll, pitch, yaw);
    w.yaw = yaw;
    w.has_yaw = true;
  }
  return w;
}

}  // namespace

class WaypointControllerNode {
 public:
  WaypointControllerNode(ros::NodeHandle& nh, ros::NodeHandle& pnh, const WaypointControllerOptions& options,
                         const std::string& base_frame, bool stamped)
      : controller_(options), base_frame_(base_frame), stamped_(stamped), tf_listener_(tf_buffer_) {
    if (stamped_)
      cmd_pub_ = nh.advertise<geometry_msgs::TwistStamped>("cmd_vel_policy", 1);
    else
      cmd_pub_ = nh.advertise<geometry_msgs::Twist>("cmd_vel_policy", 1);
    state_pub_ = pnh.advertise<ControllerState>("state", 10);
    // true while the controller has no valid waypoints (none yet, stale, rejected): a stop input of deadman_mux, so
    // that after the policy fails the chair moves again only after a new press of the enable button.
    stale_pub_ = pnh.advertise<std_msgs::Bool>("stale", 10);
    sub_ = nh.subscribe("waypoints", 1, &WaypointControllerNode::onWaypoints, this, ros::TransportHints().tcpNoDelay());
    updater_.setHardwareID("none");
    updater_.add("waypoint controller", this, &WaypointControllerNode::diagnose);
    timer_ = nh.createTimer(ros::Duration(1.0 / options.rate), &WaypointControllerNode::onTimer, this);
    ROS_INFO("waypoint_controller: mode %s, %.1f Hz, cap %.2f m/s, actuation threshold %.2f m/s, waypoint_timeout "
             "%.2f s, base frame '%s'",
             toString(options.mode), options.rate, options.max_linear_speed, options.actuation_threshold,
             options.waypoint_timeout, base_frame_.c_str());
  }

  void publishZero() {
    for (int i = 0; i < 3; ++i) {
      publish(Twist2D{}, ros::Time::now());
      ros::WallDuration(0.01).sleep();
    }
  }

 private:
  void onWaypoints(const Waypoints::ConstPtr& msg) {
    const double now = ros::Time::now().toSec();
    ++waypoint_count_;
    const std::string& frame = msg->header.frame_id;
    if (frame.empty()) {
      controller_.rejectWaypoints(now, "waypoints with an empty header.frame_id");
      return;
    }
    WaypointsInput in;
    in.stamp = msg->header.stamp.toSec();
    in.track_index = msg->track_index;
    in.reached_goal = msg->reached_goal;
    in.poses.reserve(msg->poses.size());
    if (frame == base_frame_) {
      for (const auto& p : msg->poses) in.poses.push_back(toWaypoint(p));
    } else {
      // The camera mount is static: the latest transform is the one at capture time.
      geometry_msgs::TransformStamped tf;
      try {
        tf = tf_buffer_.lookupTransform(base_frame_, frame, ros::Time(0));
      } catch (const tf2::TransformException& e) {
        controller_.rejectWaypoints(now, "no transform from '" + frame + "' to '" + base_frame_ + "': " + e.what());
        return;
      }
      for (const auto& p : msg->poses) {
        geometry_msgs::Pose out;
        tf2::doTransform(p, out, tf);
        in.poses.push_back(toWaypoint(out));
      }
    }
    controller_.setWaypoints(now, in);
  }

  void publish(const Twist2D& cmd, const ros::Time& now) {
    if (stamped_) {
      geometry_msgs::TwistStamped msg;
      msg.header.stamp = now;
      msg.header.frame_id = base_frame_;
      msg.twist.linear.x = cmd.linear;
      msg.twist.angular.z = cmd.angular;
      cmd_pub_.publish(msg);
    } else {
      geometry_msgs::Twist msg;
      msg.linear.x = cmd.linear;
      msg.angular.z = cmd.angular;
      cmd_pub_.publish(msg);
    }
  }

  void onTimer(const ros::TimerEvent&) {
    const ros::Time now = ros::Time::now();
    last_ = controller_.update(now.toSec());
    publish(last_.cmd, now);

    const double nan = std::numeric_limits<double>::quiet_NaN();
    ControllerState s;
    s.header.stamp = now;
    s.header.frame_id = base_frame_;
    s.mode = toString(controller_.options().mode);
    s.reason = last_.reason;
    s.target_x = last_.has_target ? last_.target.x : nan;
    s.target_y = last_.has_target ? last_.target.y : nan;
    s.heading_error = last_.heading_error;
    s.speed_demand = last_.speed_demand;
    s.arrival_age = last_.arrival_age;
    s.stamp_age = last_.stamp_age;
    s.linear = last_.cmd.linear;
    s.angular = last_.cmd.angular;
    state_pub_.publish(s);
    std_msgs::Bool stale;
    stale.data = last_.fault;
    stale_pub_.publish(stale);

    ++cycles_;
    if (!last_.tracking) ++stopped_cycles_;
    const std::string key = reasonKey(last_.reason);
    if (key != logged_key_) {
      logged_key_ = key;
      if (last_.tracking)
        ROS_INFO("waypoint_controller: %s", last_.reason.c_str());
      else
        ROS_WARN("waypoint_controller: zero command: %s", last_.reason.c_str());
    }
    updater_.update();
  }

  void diagnose(diagnostic_updater::DiagnosticStatusWrapper& stat) {
    using diagnostic_msgs::DiagnosticStatus;
    const bool fault = !last_.tracking && last_.reason != "goal reached";
    stat.summary(fault ? DiagnosticStatus::WARN : DiagnosticStatus::OK, last_.reason);
    stat.add("mode", toString(controller_.options().mode));
    stat.add("tracking", last_.tracking);
    stat.addf("linear (m/s)", "%.3f", last_.cmd.linear);
    stat.addf("angular (rad/s)", "%.3f", last_.cmd.angular);
    stat.addf("speed demand (m/s)", "%.3f", last_.speed_demand);
    stat.addf("heading error (rad)", "%.3f", last_.heading_error);
    stat.addf("waypoint arrival age (s)", "%.3f", last_.arrival_age);
    stat.addf("waypoint stamp age (s)", "%.3f", last_.stamp_age);
    stat.add("waypoint messages", waypoint_count_);
    stat.add("control cycles", cycles_);
    stat.add("stopped cycles", stopped_cycles_);
  }

  WaypointController controller_;
  std::string base_frame_;
  bool stamped_;
  tf2_ros::Buffer tf_buffer_;
  tf2_ros::TransformListener tf_listener_;
  ros::Publisher cmd_pub_, state_pub_, stale_pub_;
  ros::Subscriber sub_;
  ros::Timer timer_;
  diagnostic_updater::Updater updater_;
  ControllerOutput last_;
  std::string logged_key_;
  uint64_t cycles_ = 0, stopped_cycles_ = 0, waypoint_count_ = 0;
};

}  // namespace uni_nav

int main(int argc, char** argv) {
  ros::init(argc, argv, "waypoint_controller", ros::init_options::NoSigintHandler);
  ros::NodeHandle nh, pnh("~");
  uni_nav::WaypointControllerNodeOptions o;
  uni_nav::ParamReader params(pnh);
  params.allow("diagnostic_period");
  auto problems = params.readAndValidate(o);
  if (!uni_nav::reportParameterProblems(ros::this_node::getName(), problems)) return 1;

  uni_nav::WaypointControllerNode node(nh, pnh, o.controllerOptions(), o.base_frame, o.stamped);
  uni_nav::spinWithSafeShutdown([&node] { node.publishZero(); });
  return 0;
}
