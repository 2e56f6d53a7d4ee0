#include "uni_nav/policy/context_buffer.h"

#include "../core/format.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

namespace uni_nav {
namespace policy {

namespace {

constexpr int kMaxContextSize = 64;
constexpr double kStampEpsilon = 1e-9;  // s: rounding slack for the pruning horizon

using uni_nav::detail::format;

}  // namespace

const char* toString(ContextMode mode) { return mode == ContextMode::kCameraRate ? "camera_rate" : "timestamp"; }

bool parseContextMode(const std::string& text, ContextMode* mode) {
  if (text == "timestamp") {
    *mode = ContextMode::kTimestamp;
    return true;
  }
  if (text == "camera_rate") {
    *mode = ContextMode::kCameraRate;
    return true;
  }
  return false;
}

const char* toString(PushStatus status) {
  switch (status) {
    case PushStatus::kAdded: return "added";
    case PushStatus::kReplaced: return "replaced";
    case PushStatus::kRejected: return "rejected";
    case PushStatus::kReset: return "reset";
  }
  return "?";
}

std::vector<std::string> ContextBufferOptions::validate() const {
  std::vector<std::string> problems;
  if (context_size < 0 || context_size > kMaxContextSize)
    problems.push_back(format("context_size must be in [0, %d] (got %d)", kMaxContextSize, context_size));
  if (!(spacing > 0.0) || !std::isfinite(spacing))
    problems.push_back(format("spacing must be a finite number > 0 s (got %g)", spacing));
  if (!std::isfinite(tolerance) || (tolerance >= 0.0 && (tolerance == 0.0 || tolerance > spacing)))
    problems.push_back(
        format("tolerance must be < 0 (meaning spacing / 2) or in (0, spacing = %g] s (got %g)", spacing, tolerance));
  if (!(backward_reset >= 0.0) || !std::isfinite(backward_reset))
    problems.push_back(format("backward_reset must be a finite number >= 0 s (got %g)", backward_reset));
  if (context_size >= 0 && max_frames < static_cast<size_t>(context_size) + 1)
    problems.push_back(format("max_frames must be >= context_size + 1 = %d (got %zu)", context_size + 1, max_frames));
  return problems;
}

ContextBuffer::ContextBuffer(const ContextBufferOptions& options) : options_(options) {
  const std::vector<std::string> problems = options_.validate();
  if (!problems.empty()) {
    std::string message = "invalid ContextBufferOptions:";
    for (const std::string& p : problems) message += " " + p + ";";
    message.pop_back();
    throw std::invalid_argument(message);
  }
  tolerance_ = options_.effectiveTolerance();
}

int64_t ContextBuffer::newestId() const { return frames_.empty() ? -1 : frames_.back().id; }

double ContextBuffer::newestStamp() const {
  return frames_.empty() ? std::numeric_limits<double>::quiet_NaN() : frames_.back().stamp;
}

std::vector<int64_t> ContextBuffer::frameIds() const {
  std::vector<int64_t> ids;
  ids.reserve(frames_.size());
  for (const Entry& e : frames_) ids.push_back(e.id);
  return ids;
}

std::vector<int64_t> ContextBuffer::clear() {
  std::vector<int64_t> ids = frameIds();
  frames_.clear();
  history_start_ = std::numeric_limits<double>::quiet_NaN();
  return ids;
}

PushResult ContextBuffer::push(int64_t frame_id, double stamp) {
  if (!std::isfinite(stamp))
    throw std::invalid_argument(
        format("ContextBuffer::push: frame %lld has a non-finite stamp", static_cast<long long>(frame_id)));
  for (const Entry& e : frames_) {
    if (e.id == frame_id)
      throw std::invalid_argument(
          format("ContextBuffer::push: frame id %lld is already in the buffer", static_cast<long long>(frame_id)));
  }
  PushResult r;
  if (frames_.empty()) history_start_ = stamp;
  if (options_.mode == ContextMode::kCameraRate || frames_.empty() || stamp > frames_.back().stamp) {
    frames_.push_back(Entry{frame_id, stamp});
  } else if (stamp == frames_.back().stamp) {
    r.status = PushStatus::kReplaced;
    r.reason = format("frame %lld has the capture stamp of frame %lld (%.6f s): it replaces it",
                      static_cast<long long>(frame_id), static_cast<long long>(frames_.back().id), stamp);
    r.dropped.push_back(frames_.back().id);
    frames_.back().id = frame_id;
  } else {
    const double back = frames_.back().stamp - stamp;
    if (back > options_.backward_reset) {
      r.status = PushStatus::kReset;
      r.reason = format(
          "the clock jumped back %.3f s (frame %lld at %.6f s after frame %lld at %.6f s; more than "
          "backward_reset %.3f s): context reset",
          back, static_cast<long long>(frame_id), stamp, static_cast<long long>(frames_.back().id),
          frames_.back().stamp, options_.backward_reset);
      r.dropped = clear();
      history_start_ = stamp;
      frames_.push_back(Entry{frame_id, stamp});
    } else {
      r.status = PushStatus::kRejected;
      r.reason = format("frame %lld is out of order: captured %.3f s before the newest frame %lld; not used",
                        static_cast<long long>(frame_id), back, static_cast<long long>(frames_.back().id));
      r.dropped.push_back(frame_id);
      return r;
    }
  }
  prune(&r.dropped);
  return r;
}

void ContextBuffer::prune(std::vector<int64_t>* dropped) {
  const size_t slots = static_cast<size_t>(options_.context_size) + 1;
  if (options_.mode == ContextMode::kCameraRate) {
    while (frames_.size() > slots) {
      dropped->push_back(frames_.front().id);
      frames_.pop_front();
    }
    return;
  }
  // No future context (its newest frame is at least as new as this one) can use a frame older than this; with
  // context_size 0 only the newest frame is ever used.
  const double horizon = options_.context_size == 0 ? frames_.back().stamp
                                                    : frames_.back().stamp - options_.context_size * options_.spacing -
                                                          tolerance_ - kStampEpsilon;
  while (frames_.size() > 1 && (frames_.front().stamp < horizon || frames_.size() > options_.max_frames)) {
    dropped->push_back(frames_.front().id);
    frames_.pop_front();
  }
}

Context ContextBuffer::context() const {
  return options_.mode == ContextMode::kCameraRate ? cameraRateContext() : timestampContext();
}

Context ContextBuffer::cameraRateContext() const {
  Context c;
  const size_t slots = static_cast<size_t>(options_.context_size) + 1;
  if (frames_.size() < slots) {
    c.reason = format("camera_rate context: %zu of %zu frames received", frames_.size(), slots);
    return c;
  }
  const double newest = frames_.back().stamp;
  for (size_t i = frames_.size() - slots; i < frames_.size(); ++i) {
    const size_t k = frames_.size() - 1 - i;  // slots back from the newest
    const double target = newest - static_cast<double>(k) * options_.spacing;
    c.frame_ids.push_back(frames_[i].id);
    c.stamps.push_back(frames_[i].stamp);
    c.targets.push_back(target);
    c.max_slot_error = std::max(c.max_slot_error, std::abs(frames_[i].stamp - target));
  }
  c.full = true;
  return c;
}

Context ContextBuffer::timestampContext() const {
  Context c;
  if (frames_.empty()) {
    c.reason = "no frames yet";
    return c;
  }
  const int C = options_.context_size;
  const double newest = frames_.back().stamp;
  std::vector<int64_t> ids(static_cast<size_t>(C) + 1);
  std::vector<double> stamps(static_cast<size_t>(C) + 1);
  std::vector<double> targets(static_cast<size_t>(C) + 1);
  ids[static_cast<size_t>(C)] = frames_.back().id;
  stamps[static_cast<size_t>(C)] = newest;
  targets[static_cast<size_t>(C)] = newest;
  size_t upper = frames_.size() - 1;  // candidates for the next older slot: frames_[0, upper)
  for (int k = 1; k <= C; ++k) {
    const double target = newest - k * options_.spacing;
    const size_t slot = static_cast<size_t>(C - k);
    // Closest stamp to the target among frames_[0, upper) (sorted): the first at or after it, or the one before.
    size_t lo = 0;
    size_t hi = upper;
    while (lo < hi) {
      const size_t mid = (lo + hi) / 2;
      if (frames_[mid].stamp < target)
        lo = mid + 1;
      else
        hi = mid;
    }
    size_t best = upper;  // none
    if (lo < upper) best = lo;
    if (lo > 0 && (best == upper || std::abs(frames_[lo - 1].stamp - target) < std::abs(frames_[best].stamp - target)))
      best = lo - 1;
    const double error =
        best == upper ? std::numeric_limits<double>::infinity() : std::abs(frames_[best].stamp - target);
    if (!(error <= tolerance_)) {
      // Pruning keeps no frame older than any slot can use, so the history's start decides the wording.
      const double covered = newest - history_start_;
      const double needed = C * options_.spacing;
      if (history_start_ > target + tolerance_) {
        c.reason = format(
            "history too short: %.3f s of frames, %.3f s needed (context_size %d x spacing %.3f s, "
            "tolerance %.3f s)",
            covered, needed, C, options_.spacing, tolerance_);
      } else {
        c.reason = format(
            "no frame within %.3f s of slot %d (newest - %.3f s): the nearest is %.3f s away "
            "(dropped frames?)",
            tolerance_, C - k, k * options_.spacing, error);
      }
      return c;
    }
    ids[slot] = frames_[best].id;
    stamps[slot] = frames_[best].stamp;
    targets[slot] = target;
    c.max_slot_error = std::max(c.max_slot_error, error);
    upper = best;
  }
  c.full = true;
  c.frame_ids = std::move(ids);
  c.stamps = std::move(stamps);
  c.targets = std::move(targets);
  return c;
}

}  // namespace policy
}  // namespace uni_nav
