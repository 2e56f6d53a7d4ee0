// Frame selection and window layout of trajectory recovery: from the 30 Hz streams, the frames at a target rate
// (4 Hz) chosen by capture time, and the windows the estimators see (48 frames, 12 of them shared with the previous
// window). Streaming: a selector and a window builder hold only the current window. ROS-free.
//
// Selection rule: a grid of ticks every 1/rate_hz from the first RGB capture time; each tick takes the RGB frame
// nearest to it among those within half a period (ties: the earlier frame); a tick without such a frame is skipped
// (a gap in the recording). Window layout: window w holds selected frames [w * stride, w * stride + window_frames)
// with stride = window_frames - overlap_frames, counted from the start or from the last break; a break (two
// consecutive selected frames more than max_frame_gap_s apart) ends the current window early and starts a fresh
// layout without overlap; the last window of a run may be shorter (at least min_window_frames).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "uni_nav/trajectory/window_estimator.h"

namespace uni_nav {
namespace trajectory {

struct SelectionOptions {
  double rate_hz = 4.0;  ///< target frame rate, Hz, (0, 60]
  /// LiDAR depth, its confidence and the VIO pose belong to an RGB frame when their times differ by at most this, s,
  /// [0, 0.5]. The phone stamps them with the same ARKit frame time; 0.02 s is under one 30 Hz frame.
  double pair_tolerance_s = 0.02;
  /// Consecutive selected frames further apart than this break the window layout (a recording gap), s, > 1/rate.
  double max_frame_gap_s = 1.0;

  /// Every problem (naming the option), empty when valid.
  std::vector<std::string> validate() const;
};

struct WindowOptions {
  int window_frames = 48;      ///< frames per window (12 s at 4 Hz), [4, 1000]
  int overlap_frames = 12;     ///< frames shared with the previous window (3 s), [3, window_frames)
  int min_window_frames = 16;  ///< a shorter last window (end of recording, before a break) is dropped; (overlap, window]

  int stride() const { return window_frames - overlap_frames; }
  std::vector<std::string> validate() const;
};

/// The selection rule on capture times (see the header comment). Times in ns, increasing.
class FrameSelector {
 public:
  explicit FrameSelector(double rate_hz);
  struct Decision {
    bool emit_candidate = false;  ///< the candidate held so far is selected: emit it (before taking this frame)
    bool take = false;            ///< this frame becomes the candidate (replacing one not emitted)
  };
  Decision offer(uint64_t stamp_ns);
  /// At the end of the stream: true when a candidate is held (emit it).
  bool finish();
  uint64_t skippedTicks() const { return skipped_ticks_; }

 private:
  uint64_t tickNs() const;
  double period_ns_;
  bool started_ = false, has_candidate_ = false;
  uint64_t first_ns_ = 0, candidate_ns_ = 0, tick_index_ = 0, skipped_ticks_ = 0;
};

/// One window as handed to an estimator.
struct Window {
  int64_t index = 0;          ///< counts windows from 0 over the recording
  std::vector<Frame> frames;  ///< consecutive selected frames
  /// Number of leading frames shared with the previous window (0 for the first window and after a break).
  int overlap = 0;
};

/// Cuts the stream of selected frames into windows (see the header comment).
class WindowBuilder {
 public:
  WindowBuilder(const WindowOptions& windows, const SelectionOptions& selection);
  /// Adds the next selected frame; true (and *out filled) when a window is complete. A frame after a break first
  /// completes the window before it (returned), then starts the next one.
  bool push(Frame frame, Window* out);
  /// At the end of the stream: true (and *out) for the last, possibly short, window.
  bool finish(Window* out);
  /// Frames that ended in no window (a run shorter than min_window_frames after a break or at the end).
  int64_t droppedFrames() const { return dropped_; }
  int64_t breaks() const { return breaks_; }

 private:
  bool emit(Window* out, bool keep_overlap);
  WindowOptions w_;
  double max_gap_ns_;
  std::vector<Frame> current_;
  int current_overlap_ = 0;
  int64_t next_index_ = 0, dropped_ = 0, breaks_ = 0;
  uint64_t last_stamp_ = 0;
  bool has_last_ = false;
};

}  // namespace trajectory
}  // namespace uni_nav
