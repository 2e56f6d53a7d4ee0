#include "uni_nav/phone/clock_sync.h"

namespace uni_nav {
namespace phone {

namespace {
constexpr int64_t kMaxTime = int64_t{1} << 62;
}

// All times are in [0, 2^62) (checked on entry), so no difference or sum below overflows.
int64_t ClockSample::offset() const {
  const int64_t sum = (t2 - t1) + (t3 - t4);
  // Round to nearest, halves away from zero, so that the result does not depend on the sign.
  return sum >= 0 ? (sum + 1) / 2 : -((-sum + 1) / 2);
}

int64_t ClockSample::roundTrip() const { return (t4 - t1) - (t3 - t2); }

Status ClockSync::addSample(int64_t t1, int64_t t2, int64_t t3, int64_t t4) {
  for (int64_t t : {t1, t2, t3, t4}) {
    if (t < 0 || t >= kMaxTime) return Status(StatusCode::kInvalidArgument, "clock sample time out of range");
  }
  if (t4 < t1) return Status(StatusCode::kInvalidArgument, "clock sample with t4 < t1");
  if (t3 < t2) return Status(StatusCode::kInvalidArgument, "clock sample with t3 < t2");
  ClockSample s{t1, t2, t3, t4};
  int64_t rtt = s.roundTrip();
  if (rtt < 0) {
    // The phone claims to have held the PING longer than the whole exchange: its clock ran faster than ours.
    return Status(StatusCode::kInvalidArgument, "clock sample with a negative round trip");
  }
  if (rtt > options_.max_round_trip_ns) {
    return Status(StatusCode::kInvalidArgument, "clock sample round trip " + std::to_string(rtt) + " ns over limit");
  }
  if (!samples_.empty() && t4 < samples_.back().t4) {
    return Status(StatusCode::kInvalidArgument, "clock sample older than the newest one");
  }
  samples_.push_back(s);
  while (samples_.size() > options_.max_samples ||
         (samples_.size() > 1 && samples_.front().t4 < t4 - options_.window_ns)) {
    samples_.pop_front();
  }
  chooseBest();
  return Status::ok();
}

void ClockSync::chooseBest() {
  const ClockSample* best = nullptr;
  for (const ClockSample& s : samples_) {
    // Ties go to the newest sample (less drift).
    if (best == nullptr || s.roundTrip() <= best->roundTrip()) best = &s;
  }
  if (best != nullptr) best_ = *best;
}

void ClockSync::reset() {
  samples_.clear();
  best_ = ClockSample{};
}

}  // namespace phone
}  // namespace uni_nav
