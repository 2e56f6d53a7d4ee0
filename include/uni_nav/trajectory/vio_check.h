// Walking plausibility of the phone's VIO over a chunk of selected frames (the paper: 34.9 % of VIO chunks moved in
// ways a person pushing a rollator cannot). Checks, on the 4 Hz VIO camera positions and orientations:
//   speed         |p[i+1] - p[i]| / dt above max_speed_mps (a jump back after a freeze, a relocalisation);
//   vertical      |dz| / dt above max_vertical_speed_mps (lifting, an elevator: not walking);
//   acceleration  |second difference| / dt^2 above max_accel_mps2 (steps in position);
//   jump          a single step longer than max_jump_m and more than jump_factor times the median step of the chunk;
//   rotation      rotation rate above max_rotation_rate_dps;
//   frozen        at least frozen_frames consecutive identical poses (within frozen_epsilon): tracking lost (a real
//                 standstill still jitters by a fraction of a millimetre).
// ROS-free.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "uni_nav/trajectory/window_estimator.h"

namespace uni_nav {
namespace trajectory {

struct VioCheckOptions {
  double max_speed_mps = 2.5;           ///< > 0; a brisk walk is 1.5 m/s
  double max_vertical_speed_mps = 0.5;  ///< > 0; 1:12 ramps give 0.1 m/s
  double max_accel_mps2 = 3.0;          ///< > 0; walking with a rollator stays under 1 m/s^2 at 4 Hz
  double max_jump_m = 0.4;              ///< > 0; one 0.25 s step
  double jump_factor = 4.0;             ///< > 1
  double max_rotation_rate_dps = 120.0; ///< > 0
  int frozen_frames = 3;                ///< >= 2 consecutive identical poses (0.5 s at 4 Hz)
  double frozen_epsilon_m = 1e-6;       ///< positions and orientation (rad) within this count as identical, >= 0
  std::vector<std::string> validate() const;
};

struct VioCheck {
  bool checked = false;    ///< at least two frames with VIO
  bool plausible = true;
  int frames = 0;          ///< frames with VIO
  std::string reason;      ///< first failing check: "speed 4.10 m/s at t=123.25 s" ("" when plausible)
  std::vector<std::string> failures;  ///< check names that failed: "speed", "vertical", "acceleration", ...
  double max_speed = 0, max_vertical_speed = 0, max_accel = 0, max_step = 0, max_rotation_rate = 0;
  int longest_frozen = 0;  ///< frames
};

/// Checks the VIO poses of the frames (those with has_vio, in time order).
VioCheck checkVio(const std::vector<Frame>& frames, const VioCheckOptions& options);

}  // namespace trajectory
}  // namespace uni_nav
