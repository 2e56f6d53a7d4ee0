#include "uni_nav/trajectory/selection.h"

#include <cmath>

namespace uni_nav {
namespace trajectory {

std::vector<std::string> SelectionOptions::validate() const {
  std::vector<std::string> p;
  if (!(rate_hz > 0.0 && rate_hz <= 60.0)) p.push_back("selection.rate_hz must be in (0, 60] Hz");
  if (!(pair_tolerance_s >= 0.0 && pair_tolerance_s <= 0.5)) p.push_back("selection.pair_tolerance_s must be in [0, 0.5] s");
  if (!(max_frame_gap_s > 0.0) || (rate_hz > 0.0 && !(max_frame_gap_s > 1.0 / rate_hz)) || !std::isfinite(max_frame_gap_s))
    p.push_back("selection.max_frame_gap_s must be finite and longer than one period (1 / rate_hz)");
  return p;
}

std::vector<std::string> WindowOptions::validate() const {
  std::vector<std::string> p;
  if (window_frames < 4 || window_frames > 1000) p.push_back("windows.window_frames must be in [4, 1000]");
  if (overlap_frames < 3 || overlap_frames >= window_frames)
    p.push_back("windows.overlap_frames must be in [3, window_frames)");
  if (min_window_frames <= overlap_frames || min_window_frames > window_frames)
    p.push_back("windows.min_window_frames must be in (overlap_frames, window_frames]");
  return p;
}

// --- FrameSelector ----------------------------------------------------------------------------------------------------

FrameSelector::FrameSelector(double rate_hz) : period_ns_(1e9 / rate_hz) {}

uint64_t FrameSelector::tickNs() const {
  return first_ns_ + static_cast<uint64_t>(std::llround(static_cast<double>(tick_index_) * period_ns_));
}

FrameSelector::Decision FrameSelector::offer(uint64_t t) {
  Decision d;
  if (!started_) {
    started_ = true;
    first_ns_ = t;
  }
  const double half = 0.5 * period_ns_;
  // Ticks this frame is past (beyond their tolerance): their candidate is final; ticks without one are skipped.
  while (static_cast<double>(t) > static_cast<double>(tickNs()) + half) {
    if (has_candidate_) {
      d.emit_candidate = true;
      has_candidate_ = false;
    } else {
      ++skipped_ticks_;
    }
    ++tick_index_;
  }
  const double dt = std::fabs(static_cast<double>(t) - static_cast<double>(tickNs()));
  if (dt <= half) {
    const double dc = std::fabs(static_cast<double>(candidate_ns_) - static_cast<double>(tickNs()));
    if (!has_candidate_ || dt < dc) {
      d.take = true;
      has_candidate_ = true;
      candidate_ns_ = t;
    }
  }
  return d;
}

bool FrameSelector::finish() {
  const bool h = has_candidate_;
  has_candidate_ = false;
  return h;
}

// --- WindowBuilder ----------------------------------------------------------------------------------------------------

WindowBuilder::WindowBuilder(const WindowOptions& windows, const SelectionOptions& selection)
    : w_(windows), max_gap_ns_(selection.max_frame_gap_s * 1e9) {}

bool WindowBuilder::emit(Window* out, bool keep_overlap) {
  const int fresh = static_cast<int>(current_.size()) - current_overlap_;
  if (fresh <= 0 || static_cast<int>(current_.size()) < w_.min_window_frames) {
    dropped_ += std::max(0, fresh);
    current_.clear();
    current_overlap_ = 0;
    return false;
  }
  out->index = next_index_++;
  out->overlap = current_overlap_;
  out->frames = current_;
  if (keep_overlap) {
    current_.erase(current_.begin(), current_.end() - w_.overlap_frames);
    current_overlap_ = w_.overlap_frames;
  } else {
    current_.clear();
    current_overlap_ = 0;
  }
  return true;
}

bool WindowBuilder::push(Frame frame, Window* out) {
  bool emitted = false;
  if (has_last_ && static_cast<double>(frame.stamp_ns) - static_cast<double>(last_stamp_) > max_gap_ns_) {
    ++breaks_;
    emitted = emit(out, false);
    current_.clear();
    current_overlap_ = 0;
  }
  has_last_ = true;
  last_stamp_ = frame.stamp_ns;
  current_.push_back(std::move(frame));
  if (!emitted && static_cast<int>(current_.size()) >= w_.window_frames) emitted = emit(out, true);
  return emitted;
}

bool WindowBuilder::finish(Window* out) { return emit(out, false); }

}  // namespace trajectory
}  // namespace uni_nav
