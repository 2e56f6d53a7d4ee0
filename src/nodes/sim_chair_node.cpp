// sim_chair_node: ROS adapter of uni_nav::ChairSimulator, a kinematic wheelchair that integrates cmd_vel and publishes
// odometry and tf. With ~street_seed it drives on the synthetic street (uni_nav::synth::StreetTerrain): the base
// follows the surface, a wheel over an uncut curb, onto a staircase or into an obstacle stops the chair (~event), and
// the street is published as rviz markers (~street_markers). See README.md, "ROS API".
#include <diagnostic_updater/diagnostic_updater.h>
#include <geometry_msgs/TransformStamped.h>
#include <geometry_msgs/Twist.h>
#include <nav_msgs/Odometry.h>
#include <ros/ros.h>
#include <tf2/LinearMath/Quaternion.h>
#include <tf2_ros/transform_broadcaster.h>
#include <visualization_msgs/MarkerArray.h>

#include <cmath>
#include <memory>
#include <string>
#include <utility>

#include "uni_nav/ChairEvent.h"
#include "uni_nav/chair_simulator.h"
#include "uni_nav/node_options.h"
#include "uni_nav/ros/params.h"
#include "sim_street.h"

namespace uni_nav {

using StreetParams = SimChairNodeOptions::Street;

class SimChairNode {
 public:
  SimChairNode(ros::NodeHandle& nh, ros::NodeHandle& pnh, const ChairSimulatorOptions& options, double rate,
               const std::string& odom_frame, const std::string& base_frame, bool publish_tf, double x, double y,
               double yaw, const StreetParams& street, std::unique_ptr<SimStreet> sim_street)
      : sim_(options, x, y, yaw),
        street_(std::move(sim_street)),
        odom_frame_(odom_frame),
        base_frame_(base_frame),
        publish_tf_(publish_tf) {
    odom_pub_ = nh.advertise<nav_msgs::Odometry>("odom", 10);
    event_pub_ = pnh.advertise<ChairEvent>("event", 1, true);
    if (street_) {
      TraversabilityOptions t;
      t.max_step_height = street.max_step_height;
      sim_.setTerrain(&street_->terrain(), t);
      if (!sim_.event()) {  // "no event (yet)": tells listeners that the chair drives on a street
        ChairEvent none;
        none.header.stamp = ros::Time::now();
        none.header.frame_id = odom_frame_;
        none.detail = "driving on the synthetic street of seed " + std::to_string(street.seed) + ": no event";
        event_pub_.publish(none);
      }
      if (street.markers) {
        markers_pub_ = pnh.advertise<visualization_msgs::MarkerArray>("street_markers", 1, true);
        markers_pub_.publish(street_->markers(x, street.markers_radius, odom_frame_, ros::Time::now()));
      }
    }
    sub_ = nh.subscribe("cmd_vel", 10, &SimChairNode::onCommand, this, ros::TransportHints().tcpNoDelay());
    updater_.setHardwareID("simulated chair");
    updater_.add("simulated chair", this, &SimChairNode::diagnose);
    sim_.update(ros::Time::now().toSec());
    timer_ = nh.createTimer(ros::Duration(1.0 / rate), &SimChairNode::onTimer, this);
    ROS_INFO("sim_chair: %.1f Hz, %s -> %s%s, caps %.2f m/s (reverse %.2f), %.2f rad/s, accel %.2f/%.2f m/s^2, "
             "cmd_timeout %.2f s, dead band %.3f m/s %.3f rad/s",
             rate, odom_frame_.c_str(), base_frame_.c_str(), publish_tf_ ? " (tf)" : " (no tf)",
             options.max_linear_speed, options.max_reverse_speed, options.max_angular_speed, options.max_linear_accel,
             options.max_linear_decel, options.cmd_timeout, options.linear_dead_band, options.angular_dead_band);
    if (street_)
      ROS_INFO("sim_chair: on the synthetic street of seed %d (curb %.3f m, max step %.3f m) at (%.2f, %.2f, %.2f rad)",
               street.seed, street_->curbHeight(), street.max_step_height, x, y, yaw);
  }

 private:
  void onCommand(const geometry_msgs::Twist::ConstPtr& msg) {
    const uint64_t rejected = sim_.rejected_commands();
    sim_.command(ros::Time::now().toSec(), msg->linear.x, msg->angular.z);
    if (sim_.rejected_commands() != rejected)
      ROS_WARN_THROTTLE(1.0, "sim_chair: non-finite cmd_vel taken as a stop command");
  }

  void onTimer(const ros::TimerEvent&) {
    const ros::Time now = ros::Time::now();
    const uint64_t jumps = sim_.clock_jumps();
    const ChairState& s = sim_.update(now.toSec());
    if (sim_.clock_jumps() != jumps) ROS_WARN("sim_chair: %s", s.reason.c_str());
    if (s.commanded != was_commanded_) {
      was_commanded_ = s.commanded;
      ROS_INFO("sim_chair: %s", s.reason.c_str());
    }
    if (sim_.event() && !event_published_) publishEvent(*sim_.event());

    tf2::Quaternion q;
    q.setRPY(s.roll, s.pitch, s.yaw);
    nav_msgs::Odometry odom;
    odom.header.stamp = now;
    odom.header.frame_id = odom_frame_;
    odom.child_frame_id = base_frame_;
    odom.pose.pose.position.x = s.x;
    odom.pose.pose.position.y = s.y;
    odom.pose.pose.position.z = s.z;
    odom.pose.pose.orientation.x = q.x();
    odom.pose.pose.orientation.y = q.y();
    odom.pose.pose.orientation.z = q.z();
    odom.pose.pose.orientation.w = q.w();
    odom.twist.twist.linear.x = s.linear;
    odom.twist.twist.angular.z = s.angular;
    // The simulation is exact on every axis (z, roll and pitch are 0 on flat ground, or follow the terrain): small
    // variances everywhere. (Large "unknown" variances on z / roll / pitch made rviz draw a 1000 m ellipsoid.)
    for (int i = 0; i < 6; ++i) {
      odom.pose.covariance[i * 7] = 1e-6;
      odom.twist.covariance[i * 7] = 1e-6;
    }
    odom_pub_.publish(odom);

    if (publish_tf_ && now != last_tf_stamp_) {  // tf2 rejects repeated stamps (sim time between clock ticks)
      last_tf_stamp_ = now;
      geometry_msgs::TransformStamped tf;
      tf.header = odom.header;
      tf.child_frame_id = base_frame_;
      tf.transform.translation.x = s.x;
      tf.transform.translation.y = s.y;
      tf.transform.translation.z = s.z;
      tf.transform.rotation = odom.pose.pose.orientation;
      tf_broadcaster_.sendTransform(tf);
    }
    ++cycles_;
    updater_.update();
  }

  void publishEvent(const TerrainEvent& e) {
    event_published_ = true;
    ChairEvent msg;
    msg.header.stamp = ros::Time(e.t);
    msg.header.frame_id = odom_frame_;
    msg.kind = e.kind;
    msg.contact = e.contact;
    msg.position.x = e.x;
    msg.position.y = e.y;
    msg.position.z = street_ ? street_->terrain().at(e.x, e.y).z : 0.0;
    msg.step_height = e.step_height;
    msg.chair.x = e.chair_x;
    msg.chair.y = e.chair_y;
    msg.chair.theta = e.chair_yaw;
    msg.detail = e.detail;
    event_pub_.publish(msg);
    ROS_ERROR("sim_chair: TERRAIN EVENT (%s): %s; the chair stops here", e.kind.c_str(), e.detail.c_str());
  }

  void diagnose(diagnostic_updater::DiagnosticStatusWrapper& stat) {
    using diagnostic_msgs::DiagnosticStatus;
    const ChairState& s = sim_.state();
    const bool fault = sim_.clock_jumps() > 0 || sim_.rejected_commands() > 0;
    if (sim_.event())
      stat.summary(DiagnosticStatus::ERROR, s.reason);
    else
      stat.summary(fault ? DiagnosticStatus::WARN : DiagnosticStatus::OK, s.reason);
    stat.add("commanded", s.commanded);
    stat.addf("x (m)", "%.3f", s.x);
    stat.addf("y (m)", "%.3f", s.y);
    stat.addf("yaw (rad)", "%.3f", s.yaw);
    stat.addf("linear (m/s)", "%.3f", s.linear);
    stat.addf("angular (rad/s)", "%.3f", s.angular);
    stat.addf("target linear (m/s)", "%.3f", s.target_linear);
    stat.addf("target angular (rad/s)", "%.3f", s.target_angular);
    stat.addf("distance (m)", "%.3f", s.distance);
    stat.add("commands", sim_.commands());
    stat.add("non-finite commands", sim_.rejected_commands());
    stat.add("clock jumps backwards", sim_.clock_jumps());
    stat.add("cycles", cycles_);
    stat.add("terrain", street_ ? "synthetic street" : "flat (no street)");
    if (street_) {
      stat.addf("z (m)", "%.3f", s.z);
      stat.addf("pitch (rad)", "%.3f", s.pitch);
      stat.addf("roll (rad)", "%.3f", s.roll);
      stat.add("terrain event", sim_.event() ? sim_.event()->detail : "none");
    }
  }

  ChairSimulator sim_;
  std::unique_ptr<SimStreet> street_;
  std::string odom_frame_, base_frame_;
  bool publish_tf_;
  bool was_commanded_ = false, event_published_ = false;
  ros::Publisher odom_pub_, event_pub_, markers_pub_;
  ros::Subscriber sub_;
  ros::Timer timer_;
  ros::Time last_tf_stamp_;
  tf2_ros::TransformBroadcaster tf_broadcaster_;
  diagnostic_updater::Updater updater_;
  uint64_t cycles_ = 0;
};

}  // namespace uni_nav

int main(int argc, char** argv) {
  ros::init(argc, argv, "sim_chair");
  ros::NodeHandle nh, pnh("~");
  uni_nav::SimChairNodeOptions o;
  uni_nav::ParamReader params(pnh);
  params.allow("diagnostic_period");
  auto problems = params.readAndValidate(o);
  uni_nav::TraversabilityOptions t;
  t.max_step_height = o.street.max_step_height;
  const auto invalid_t = t.validate();
  problems.insert(problems.end(), invalid_t.begin(), invalid_t.end());
  std::unique_ptr<uni_nav::SimStreet> street;
  if (o.street.seed >= 0 && problems.empty()) {
    std::string why;
    street = uni_nav::SimStreet::create(o.street.seed, o.street.length, &why);
    if (!street) problems.push_back("~street_seed: " + why);
  }
  if (!uni_nav::reportParameterProblems(ros::this_node::getName(), problems)) return 1;

  uni_nav::SimChairNode node(nh, pnh, o.chair, o.rate, o.odom_frame, o.base_frame, o.publish_tf, o.initial_x,
                             o.initial_y, o.initial_yaw, o.street, std::move(street));
  ros::spin();
  return 0;
}
