// Deadman joystick multiplexer: the last gate between the policy and the wheelchair. ROS-free; time is passed in.
//
// Policy commands pass only while the operator holds the enable button, the last Joy arrived within joy_timeout and the
// last policy command arrived within policy_timeout. Every other case is an explicit zero on every output cycle. After any
// disarm (release, Joy timeout, invalid Joy, policy timeout, teleop pre-emption, clock jump) policy commands pass again
// only after the button is seen released and pressed anew, with the stick neutral and a fresh policy command present.
// Every disarm is followed by at least one zero output cycle, however quickly the button is pressed again.
// Manual teleop (its own enable button) pre-empts the policy whenever its stick leaves the dead zone. Output caps and
// acceleration limits apply to every source; nothing upstream can exceed them.
#pragma once

#include <limits>
#include <string>
#include <vector>

#include "uni_nav/velocity.h"

namespace uni_nav {

/// Options of the deadman mux; every field is the ROS private parameter of the same name (~name).
struct DeadmanMuxOptions {
  double rate = 20.0;            ///< output rate (Hz), > 0
  double joy_timeout = 0.25;     ///< s by arrival time, > 0
  double policy_timeout = 0.5;   ///< s by arrival time, > 0
  int enable_button = 5;         ///< Joy.buttons index of the policy deadman button, >= 0
  int teleop_enable_button = 4;  ///< Joy.buttons index of the teleop deadman button; -1 disables teleop
  int teleop_axis_linear = 1;    ///< Joy.axes index of the forward stick axis (+1 = forward)
  int teleop_axis_angular = 0;   ///< Joy.axes index of the turn stick axis (+1 = left)
  double teleop_scale_linear = 0.3;   ///< m/s at full stick
  double teleop_scale_angular = 0.6;  ///< rad/s at full stick
  double teleop_deadzone = 0.15;      ///< |axis| at or below it counts as neutral, in [0, 1)
  double max_linear = 0.30;         ///< forward cap (m/s), >= 0
  double max_reverse = 0.0;         ///< reverse cap (m/s, magnitude), >= 0
  double max_angular = 0.6;         ///< turn cap (rad/s), >= 0
  double max_linear_accel = 0.5;    ///< m/s^2, > 0
  double max_linear_decel = 1.0;    ///< m/s^2, > 0 (while armed; a disarm is an immediate zero)
  double max_angular_accel = 2.0;   ///< rad/s^2, > 0
  double max_angular_decel = 3.0;   ///< rad/s^2, > 0
  /// m/s, >= 0: a linear command below it does not move the platform, so it is sent as an explicit zero (an
  /// acceleration ramp from rest starts at it); 0 disables.
  double actuation_threshold = 0.05;
  /// A stop input (e.g. camera/stale): while it reports active, has not been heard within inhibit_timeout, or was
  /// never heard, policy commands are blocked (a disarm, re-armed only by a new press once it is clear).
  bool use_inhibit = false;
  double inhibit_timeout = 1.0;  ///< s by arrival time, > 0

  /// Every problem, each naming the parameter; empty when valid.
  std::vector<std::string> validate() const;
  AxisLimits linearLimits() const;
  AxisLimits angularLimits() const;
};

/// The fields of sensor_msgs/Joy the mux reads. A non-finite axis counts as invalid (not yet initialised).
struct JoyInput {
  std::vector<float> axes;
  std::vector<int> buttons;
};

enum class MuxSource { kNone, kPolicy, kTeleop };
const char* toString(MuxSource source);

/// What one output cycle sends to the chair, and why.
struct MuxOutput {
  Twist2D cmd;
  MuxSource source = MuxSource::kNone;
  bool armed = false;        ///< policy commands may pass
  bool enable_held = false;  ///< the last valid, fresh Joy showed the enable button held
  std::string reason;
  double joy_age = std::numeric_limits<double>::quiet_NaN();     ///< s since last Joy; NaN if none
  double policy_age = std::numeric_limits<double>::quiet_NaN();  ///< s since last policy command; NaN if none
};

class DeadmanMux {
 public:
  /// `options` must be valid (validate() empty); throws std::invalid_argument otherwise.
  explicit DeadmanMux(const DeadmanMuxOptions& options);

  /// A Joy message arrived at time t (s). Returns true when it disarmed a source that was armed (a release, the
  /// stick pre-empting the policy, an invalid Joy): the caller should send a zero at once, not only on the next
  /// output cycle (which sends one too), so that the release-to-zero time does not depend on the cycle's phase.
  bool onJoy(double t, const JoyInput& joy);
  /// The joystick itself was lost at time t (a device read by the caller: unplugged, read error): disarms everything
  /// until a fresh Joy shows the button released and pressed anew. Returns true as onJoy does.
  bool onJoyLost(double t, const std::string& why);
  /// A policy command arrived at time t (s). A non-finite command disarms and counts as not received; returns true
  /// when that disarmed an armed policy (send a zero at once, as for onJoy).
  bool onPolicy(double t, const Twist2D& cmd);
  /// The stop input reported at time t (s): `active` blocks the policy; `what` names it in reasons ("camera stale").
  void onInhibit(double t, bool active, const std::string& what);
  /// One output cycle at time t (s): the command to send now.
  MuxOutput update(double t);

  bool armed() const { return policy_.armed; }
  const DeadmanMuxOptions& options() const { return options_; }

 private:
  // A deadman latch: armed on a press seen after a release, disarmed by any fault.
  struct Latch {
    bool armed = false;
    bool released_seen = false;
  };

  bool checkClock(double t);
  bool anyArmed() const { return policy_.armed || teleop_.armed; }
  void disarmAll(const std::string& why);
  void disarm(Latch& latch, const std::string& why);
  std::string joyProblem(const JoyInput& joy) const;
  bool stickNeutral() const;
  bool policyFresh(double t) const;
  std::string inhibitProblem(double t) const;  ///< why the stop input blocks the policy now; empty if it does not
  void handlePress(Latch& latch, bool held, bool needs_policy, double t, const char* name);

  DeadmanMuxOptions options_;
  AxisLimits linear_limits_;
  AxisLimits angular_limits_;

  Latch policy_;
  Latch teleop_;
  bool have_joy_ = false;
  bool joy_valid_ = false;
  JoyInput last_joy_;
  double last_joy_t_ = 0.0;
  bool have_policy_ = false;
  Twist2D last_policy_;
  double last_policy_t_ = 0.0;
  bool have_inhibit_ = false;
  bool inhibit_active_ = false;
  double last_inhibit_t_ = 0.0;
  std::string inhibit_what_;
  double last_event_t_ = -std::numeric_limits<double>::infinity();
  bool zero_pending_ = false;  ///< a latch was disarmed since the last output cycle
  bool have_output_ = false;
  double last_output_t_ = 0.0;
  Twist2D last_output_;
  std::string reason_ = "waiting for a press of the enable button";
};

}  // namespace uni_nav
