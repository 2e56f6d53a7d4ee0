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

#include "uni_nav/ChairEvent.h"
#include "uni_nav/chair_simulator.h"
#include "uni_nav/ros/params.h"
#include "uni_nav/synth/scene.h"
#include "uni_nav/synth/street_terrain.h"
#include "uni_nav/synth/view.h"

namespace uni_nav {

struct StreetParams {
  int seed = -1;                 ///< -1: no street (flat ground, no events)
  double length = 500.0;         ///< m of street laid out (as sim_camera_node's ~street_length)
  double max_step_height = 0.04;
  bool markers = true;
  double markers_radius = 80.0;  ///< m (in x) of street published as markers around the start
};

class SimChairNode {
 public:
  SimChairNode(ros::NodeHandle& nh, ros::NodeHandle& pnh, const ChairSimulatorOptions& options, double rate,
               const std::string& odom_frame, const std::string& base_frame, bool publish_tf, double x, double y,
               double yaw, const StreetParams& street)
      : sim_(options, x, y, yaw), odom_frame_(odom_frame), base_frame_(base_frame), publish_tf_(publish_tf) {
    odom_pub_ = nh.advertise<nav_msgs::Odometry>("odom", 10);
    event_pub_ = pnh.advertise<ChairEvent>("event", 1, true);
    if (street.seed >= 0) {
      scene_ = std::make_unique<synth::StreetScene>(static_cast<uint64_t>(street.seed), street.length);
      terrain_ = std::make_unique<synth::StreetTerrain>(*scene_);
      TraversabilityOptions t;
      t.max_step_height = street.max_step_height;
      sim_.setTerrain(terrain_.get(), t);
      if (!sim_.event()) {  // "no event (yet)": tells listeners that the chair drives on a street
        ChairEvent none;
        none.header.stamp = ros::Time::now();
        none.header.frame_id = odom_frame_;
        none.detail = "driving on the synthetic street of seed " + std::to_string(street.seed) + ": no event";
        event_pub_.publish(none);
      }
      if (street.markers) {
        markers_pub_ = pnh.advertise<visualization_msgs::MarkerArray>("street_markers", 1, true);
        publishStreet(x, street.markers_radius);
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
    if (scene_)
      ROS_INFO("sim_chair: on the synthetic street of seed %d (curb %.3f m, max step %.3f m) at (%.2f, %.2f, %.2f rad)",
               street.seed, scene_->layout().curb_height, street.max_step_height, x, y, yaw);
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
    msg.position.z = terrain_ ? terrain_->at(e.x, e.y).z : 0.0;
    msg.step_height = e.step_height;
    msg.chair.x = e.chair_x;
    msg.chair.y = e.chair_y;
    msg.chair.theta = e.chair_yaw;
    msg.detail = e.detail;
    event_pub_.publish(msg);
    ROS_ERROR("sim_chair: TERRAIN EVENT (%s): %s; the chair stops here", e.kind.c_str(), e.detail.c_str());
  }

  // The street around the start as rviz markers (latched): one box per primitive of the renderer's scene, the curb-cut
  // ramps as their sloped top surface, the road as a plane; colours by material.
  void publishStreet(double x0, double radius) {
    synth::FrameScene fs;
    scene_->frame(Eigen::Vector3d(x0, 0.0, 0.0), radius, &fs);
    visualization_msgs::MarkerArray array;
    const ros::Time stamp = ros::Time::now();
    auto base = [&](const std::string& ns, int id, int type) {
      visualization_msgs::Marker m;
      m.header.frame_id = odom_frame_;
      m.header.stamp = stamp;
      m.ns = ns;
      m.id = id;
      m.type = type;
      m.action = visualization_msgs::Marker::ADD;
      m.pose.orientation.w = 1.0;
      m.frame_locked = true;
      return m;
    };
    auto colour = [](visualization_msgs::Marker* m, double r, double g, double b, double a) {
      m->color.r = static_cast<float>(r);
      m->color.g = static_cast<float>(g);
      m->color.b = static_cast<float>(b);
      m->color.a = static_cast<float>(a);
    };
    {
      visualization_msgs::Marker road = base("road", 0, visualization_msgs::Marker::CUBE);
      road.pose.position.x = x0;
      road.pose.position.z = fs.layout.road_z() - 0.005;
      road.scale.x = 2.0 * radius;
      road.scale.y = 2.0 * fs.layout.far_y;
      road.scale.z = 0.01;
      colour(&road, 0.22, 0.22, 0.24, 1.0);
      array.markers.push_back(road);
    }
    int id = 0;
    for (const synth::Primitive& p : fs.primitives) {
      const std::string ns = synth::materialName(p.material);
      if (p.has_plane) {  // a ramp: its top surface z = (d - n.x x - n.y y) / n.z
        visualization_msgs::Marker m = base(ns, id++, visualization_msgs::Marker::TRIANGLE_LIST);
        m.scale.x = m.scale.y = m.scale.z = 1.0;
        auto corner = [&](double x, double y) {
          geometry_msgs::Point pt;
          pt.x = x;
          pt.y = y;
          pt.z = (p.plane_d - p.plane_n.x() * x - p.plane_n.y() * y) / p.plane_n.z() + 0.005;
          return pt;
        };
        const auto a = corner(p.lo.x(), p.lo.y()), b = corner(p.hi.x(), p.lo.y()), c = corner(p.hi.x(), p.hi.y()),
                   d = corner(p.lo.x(), p.hi.y());
        m.points = {a, b, c, a, c, d};
        colour(&m, 0.85, 0.75, 0.2, 1.0);
        array.markers.push_back(m);
        continue;
      }
      visualization_msgs::Marker m = base(ns, id++, visualization_msgs::Marker::CUBE);
      m.pose.position.x = 0.5 * (p.lo.x() + p.hi.x());
      m.pose.position.y = 0.5 * (p.lo.y() + p.hi.y());
      m.pose.position.z = 0.5 * (p.lo.z() + p.hi.z());
      m.scale.x = p.hi.x() - p.lo.x();
      m.scale.y = p.hi.y() - p.lo.y();
      m.scale.z = p.hi.z() - p.lo.z();
      switch (p.material) {
        case synth::Material::kSidewalk: colour(&m, 0.62, 0.62, 0.60, 1.0); break;
        case synth::Material::kCurb: colour(&m, 0.85, 0.85, 0.85, 1.0); break;
        case synth::Material::kStairs: colour(&m, 0.9, 0.35, 0.1, 1.0); break;
        case synth::Material::kPole: colour(&m, 0.15, 0.15, 0.15, 1.0); break;
        case synth::Material::kFacade: colour(&m, 0.55, 0.45, 0.40, 0.35); break;
        default: colour(&m, 0.5, 0.5, 0.5, 1.0); break;
      }
      array.markers.push_back(m);
    }
    for (const synth::CrossStreet& cs : fs.cross_streets) {  // the zebra crossings
      for (double y0 : cs.crosswalk.stripe_y0) {
        visualization_msgs::Marker m = base("crosswalk", id++, visualization_msgs::Marker::CUBE);
        m.pose.position.x = 0.5 * (cs.crosswalk.x0 + cs.crosswalk.x1);
        m.pose.position.y = y0 + 0.5 * cs.crosswalk.stripe_width;
        m.pose.position.z = cs.crosswalk.z + 0.003;
        m.scale.x = cs.crosswalk.x1 - cs.crosswalk.x0;
        m.scale.y = cs.crosswalk.stripe_width;
        m.scale.z = 0.006;
        colour(&m, 0.95, 0.95, 0.95, 1.0);
        array.markers.push_back(m);
      }
    }
    markers_pub_.publish(array);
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
    stat.add("terrain", scene_ ? "synthetic street" : "flat (no street)");
    if (scene_) {
      stat.addf("z (m)", "%.3f", s.z);
      stat.addf("pitch (rad)", "%.3f", s.pitch);
      stat.addf("roll (rad)", "%.3f", s.roll);
      stat.add("terrain event", sim_.event() ? sim_.event()->detail : "none");
    }
  }

  ChairSimulator sim_;
  std::unique_ptr<synth::StreetScene> scene_;
  std::unique_ptr<synth::StreetTerrain> terrain_;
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
  uni_nav::ChairSimulatorOptions o;
  uni_nav::StreetParams street;
  double rate = 50.0, x = 0.0, y = 0.0, yaw = 0.0;
  std::string odom_frame = "odom", base_frame = "base_link";
  bool publish_tf = true;
  uni_nav::ParamReader params(pnh);
  params.get("rate", rate);
  params.get("odom_frame", odom_frame);
  params.get("base_frame", base_frame);
  params.get("publish_tf", publish_tf);
  params.get("initial_x", x);
  params.get("initial_y", y);
  params.get("initial_yaw", yaw);
  params.get("max_linear_speed", o.max_linear_speed);
  params.get("max_reverse_speed", o.max_reverse_speed);
  params.get("max_angular_speed", o.max_angular_speed);
  params.get("max_linear_accel", o.max_linear_accel);
  params.get("max_linear_decel", o.max_linear_decel);
  params.get("max_angular_accel", o.max_angular_accel);
  params.get("max_angular_decel", o.max_angular_decel);
  params.get("cmd_timeout", o.cmd_timeout);
  params.get("linear_dead_band", o.linear_dead_band);
  params.get("angular_dead_band", o.angular_dead_band);
  params.get("max_step", o.max_step);
  params.get("street_seed", street.seed);
  params.get("street_length", street.length);
  params.get("max_step_height", street.max_step_height);
  params.get("street_markers", street.markers);
  params.get("street_markers_radius", street.markers_radius);
  params.allow("diagnostic_period");
  auto problems = params.problems();
  if (!(rate > 0.0) || !std::isfinite(rate)) problems.push_back("~rate must be a finite number > 0");
  if (odom_frame.empty()) problems.push_back("~odom_frame must not be empty");
  if (base_frame.empty()) problems.push_back("~base_frame must not be empty");
  if (odom_frame == base_frame) problems.push_back("~odom_frame and ~base_frame must differ");
  if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(yaw))
    problems.push_back("~initial_x, ~initial_y, ~initial_yaw must be finite");
  if (street.seed < -1) problems.push_back("~street_seed must be >= 0 (a street) or -1 (none)");
  if (!(street.length > 0.0) || !std::isfinite(street.length) || street.length > 1e5)
    problems.push_back("~street_length must be in (0, 100000] m");
  if (!(street.markers_radius > 0.0) || !std::isfinite(street.markers_radius) || street.markers_radius > 260.0)
    problems.push_back("~street_markers_radius must be in (0, 260] m");
  const auto invalid = o.validate();
  problems.insert(problems.end(), invalid.begin(), invalid.end());
  uni_nav::TraversabilityOptions t;
  t.max_step_height = street.max_step_height;
  const auto invalid_t = t.validate();
  problems.insert(problems.end(), invalid_t.begin(), invalid_t.end());
  if (!uni_nav::reportParameterProblems(ros::this_node::getName(), problems)) return 1;

  uni_nav::SimChairNode node(nh, pnh, o, rate, odom_frame, base_frame, publish_tf, x, y, yaw, street);
  ros::spin();
  return 0;
}
