#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "uni_nav/policy/context_buffer.h"

namespace uni_nav {
namespace policy {
namespace {

struct Frame {
  int64_t id;
  double stamp;
};

// A camera stream at `rate` Hz from t0 with uniform jitter of +-jitter s (stamps stay increasing).
std::vector<Frame> stream(double rate, double t0, double duration, double jitter, uint32_t seed, int64_t first_id = 0) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-jitter, jitter);
  std::vector<Frame> out;
  const int n = static_cast<int>(duration * rate);
  for (int i = 0; i < n; ++i) out.push_back(Frame{first_id + i, t0 + i / rate + u(rng)});
  return out;
}

// The context by brute force over every frame pushed so far (no pruning): slot k is the frame closest to
// newest - k * spacing among the frames older than slot k - 1's (ties: the newer one).
struct Expected {
  bool full = false;
  std::vector<int64_t> ids;
  double max_error = 0.0;
};
Expected bruteForce(const std::vector<Frame>& history, int C, double spacing, double tolerance) {
  Expected e;
  if (history.empty()) return e;
  std::vector<int64_t> ids(static_cast<size_t>(C) + 1);
  ids[static_cast<size_t>(C)] = history.back().id;
  double upper_stamp = history.back().stamp;
  for (int k = 1; k <= C; ++k) {
    const double target = history.back().stamp - k * spacing;
    const Frame* best = nullptr;
    for (const Frame& f : history) {
      if (f.stamp >= upper_stamp) continue;
      if (best == nullptr || std::abs(f.stamp - target) < std::abs(best->stamp - target) ||
          (std::abs(f.stamp - target) == std::abs(best->stamp - target) && f.stamp > best->stamp))
        best = &f;
    }
    if (best == nullptr || std::abs(best->stamp - target) > tolerance) return e;
    ids[static_cast<size_t>(C - k)] = best->id;
    e.max_error = std::max(e.max_error, std::abs(best->stamp - target));
    upper_stamp = best->stamp;
  }
  e.full = true;
  e.ids = ids;
  return e;
}

void checkStreamAgainstBruteForce(double rate, double jitter, int C, double max_expected_error, uint32_t seed) {
  ContextBufferOptions o;
  o.context_size = C;
  ContextBuffer buffer(o);
  const std::vector<Frame> frames = stream(rate, 100.0, 6.0, jitter, seed);
  std::vector<Frame> history;
  int full_count = 0;
  double worst = 0.0;  // once the history covers the context by a frame period (before, the oldest slot may be
                       // anywhere within the tolerance of its target)
  for (const Frame& f : frames) {
    const PushResult r = buffer.push(f.id, f.stamp);
    ASSERT_EQ(r.status, PushStatus::kAdded);
    history.push_back(f);
    const Context c = buffer.context();
    const Expected e = bruteForce(history, C, 0.25, 0.125);
    ASSERT_EQ(c.full, e.full) << "at " << f.stamp << ": " << c.reason;
    if (!c.full) {
      // Only while the history is shorter than C * spacing.
      EXPECT_LT(f.stamp - frames.front().stamp, C * 0.25 + 0.125 + 1e-9) << c.reason;
      EXPECT_NE(c.reason.find("history too short"), std::string::npos) << c.reason;
      continue;
    }
    ++full_count;
    EXPECT_TRUE(c.reason.empty());
    EXPECT_EQ(c.frame_ids, e.ids);
    ASSERT_EQ(c.frame_ids.size(), static_cast<size_t>(C) + 1);
    EXPECT_EQ(c.frame_ids.back(), f.id);  // the newest slot is the latest arrival
    for (size_t k = 1; k < c.stamps.size(); ++k) EXPECT_LT(c.stamps[k - 1], c.stamps[k]);
    EXPECT_DOUBLE_EQ(c.max_slot_error, e.max_error);
    for (size_t k = 0; k < c.stamps.size(); ++k) {
      EXPECT_NEAR(c.targets[k], f.stamp - (C - static_cast<double>(k)) * 0.25, 1e-9);
      EXPECT_LE(std::abs(c.stamps[k] - c.targets[k]), c.max_slot_error + 1e-12);
    }
    if (f.stamp - frames.front().stamp > C * 0.25 + 2.0 / rate) worst = std::max(worst, c.max_slot_error);
  }
  EXPECT_GT(full_count, static_cast<int>(frames.size()) * 2 / 3);
  EXPECT_LE(worst, max_expected_error);
  // Bounded memory: only about C * spacing + tolerance of frames are kept.
  EXPECT_LE(buffer.size(), static_cast<size_t>(std::ceil((C * 0.25 + 0.125) * rate)) + 3);
}

TEST(PolicyContext, FourHzFrom30HzWithJitter) {
  // Half the worst inter-frame gap: (1/30 + 2 * 4 ms) / 2.
  checkStreamAgainstBruteForce(30.0, 0.004, 5, (1.0 / 30.0 + 0.008) / 2.0 + 1e-9, 1);
  checkStreamAgainstBruteForce(30.0, 0.004, 3, (1.0 / 30.0 + 0.008) / 2.0 + 1e-9, 2);
}

TEST(PolicyContext, FourHzFrom9HzWithJitter) {
  checkStreamAgainstBruteForce(9.0, 0.01, 3, (1.0 / 9.0 + 0.02) / 2.0 + 1e-9, 3);
  checkStreamAgainstBruteForce(9.0, 0.01, 5, (1.0 / 9.0 + 0.02) / 2.0 + 1e-9, 4);
}

TEST(PolicyContext, ExactFourHzStreamUsesEveryFrame) {
  ContextBufferOptions o;
  o.context_size = 3;
  ContextBuffer b(o);
  for (int i = 0; i < 4; ++i) b.push(i, 10.0 + 0.25 * i);
  const Context c = b.context();
  ASSERT_TRUE(c.full) << c.reason;
  EXPECT_EQ(c.frame_ids, (std::vector<int64_t>{0, 1, 2, 3}));
  EXPECT_NEAR(c.max_slot_error, 0.0, 1e-12);
}

TEST(PolicyContext, NotFullReasons) {
  ContextBufferOptions o;
  o.context_size = 5;
  ContextBuffer b(o);
  Context c = b.context();
  EXPECT_FALSE(c.full);
  EXPECT_EQ(c.reason, "no frames yet");
  for (const Frame& f : stream(30.0, 0.0, 0.5, 0.0, 1)) b.push(f.id, f.stamp);
  c = b.context();
  EXPECT_FALSE(c.full);
  EXPECT_NE(c.reason.find("history too short"), std::string::npos) << c.reason;
  EXPECT_NE(c.reason.find("1.250 s needed"), std::string::npos) << c.reason;
  EXPECT_TRUE(c.frame_ids.empty());
}

TEST(PolicyContext, DroppedFramesMakeAGap) {
  ContextBufferOptions o;
  o.context_size = 3;
  ContextBuffer b(o);
  // 30 Hz for 4 s, with no frames in [2.0, 2.3): a 0.3 s hole (> 2 x tolerance).
  bool saw_gap = false;
  bool full_after_gap = false;
  for (const Frame& f : stream(30.0, 0.0, 4.0, 0.0, 1)) {
    if (f.stamp >= 2.0 && f.stamp < 2.3) continue;
    b.push(f.id, f.stamp);
    const Context c = b.context();
    if (f.stamp > 1.0 && !c.full) {
      EXPECT_NE(c.reason.find("no frame within 0.125 s of slot"), std::string::npos) << c.reason;
      // Only while some slot target is more than the tolerance from both sides of the hole.
      bool target_in_hole = false;
      for (int k = 0; k <= 3; ++k) {
        const double t = f.stamp - 0.25 * k;
        if (t > 2.0 - 1.0 / 30.0 + 0.125 && t < 2.3 - 0.125) target_in_hole = true;
      }
      EXPECT_TRUE(target_in_hole) << f.stamp;
      saw_gap = true;
    }
    if (saw_gap && c.full) full_after_gap = true;
  }
  EXPECT_TRUE(saw_gap);
  EXPECT_TRUE(full_after_gap);
}

TEST(PolicyContext, CameraRateModeIsTheReferenceQueue) {
  ContextBufferOptions o;
  o.context_size = 3;
  o.mode = ContextMode::kCameraRate;
  ContextBuffer b(o);
  const std::vector<Frame> frames = stream(9.0, 5.0, 1.0, 0.0, 1);
  for (size_t i = 0; i < 3; ++i) b.push(frames[i].id, frames[i].stamp);
  Context c = b.context();
  EXPECT_FALSE(c.full);
  EXPECT_NE(c.reason.find("3 of 4"), std::string::npos) << c.reason;
  std::vector<int64_t> dropped;
  for (size_t i = 3; i < frames.size(); ++i) {
    const PushResult r = b.push(frames[i].id, frames[i].stamp);
    dropped.insert(dropped.end(), r.dropped.begin(), r.dropped.end());
  }
  c = b.context();
  ASSERT_TRUE(c.full);
  const size_t n = frames.size();
  EXPECT_EQ(c.frame_ids,
            (std::vector<int64_t>{frames[n - 4].id, frames[n - 3].id, frames[n - 2].id, frames[n - 1].id}));
  // The last 4 of 9 Hz frames span 0.333 s, not 0.75 s: the oldest slot is 0.75 - 3/9 s off.
  EXPECT_NEAR(c.max_slot_error, 0.75 - 3.0 / 9.0, 1e-9);
  EXPECT_EQ(dropped.size(), n - 4);
  // Stamps are not checked: a frame from the past is simply the newest arrival.
  const PushResult r = b.push(1000, 1.0);
  EXPECT_EQ(r.status, PushStatus::kAdded);
  c = b.context();
  ASSERT_TRUE(c.full);
  EXPECT_EQ(c.frame_ids.back(), 1000);
  EXPECT_EQ(b.size(), 4u);
}

TEST(PolicyContext, ClockJumpBackResets) {
  ContextBufferOptions o;
  o.context_size = 3;
  ContextBuffer b(o);
  const std::vector<Frame> frames = stream(30.0, 50.0, 2.0, 0.0, 1);
  for (const Frame& f : frames) b.push(f.id, f.stamp);
  ASSERT_TRUE(b.context().full);
  const std::vector<int64_t> kept = b.frameIds();
  const PushResult r = b.push(999, 3.0);  // a restarted bag: 49 s back
  EXPECT_EQ(r.status, PushStatus::kReset);
  EXPECT_EQ(r.dropped, kept);
  EXPECT_NE(r.reason.find("jumped back"), std::string::npos) << r.reason;
  EXPECT_EQ(b.frameIds(), (std::vector<int64_t>{999}));
  const Context c = b.context();
  EXPECT_FALSE(c.full);
  EXPECT_NE(c.reason.find("history too short"), std::string::npos);
  // The new history fills again.
  for (const Frame& f : stream(30.0, 3.0 + 1.0 / 30.0, 1.0, 0.0, 2, 2000)) b.push(f.id, f.stamp);
  EXPECT_TRUE(b.context().full) << b.context().reason;
  // backward_reset 0: any step back resets.
  o.backward_reset = 0.0;
  ContextBuffer strict(o);
  strict.push(1, 1.0);
  EXPECT_EQ(strict.push(2, 0.999).status, PushStatus::kReset);
}

TEST(PolicyContext, OutOfOrderAndDuplicateStamps) {
  ContextBufferOptions o;
  o.context_size = 2;
  ContextBuffer b(o);
  b.push(1, 1.00);
  b.push(2, 1.25);
  PushResult r = b.push(3, 1.20);  // 50 ms late: rejected
  EXPECT_EQ(r.status, PushStatus::kRejected);
  EXPECT_EQ(r.dropped, (std::vector<int64_t>{3}));
  EXPECT_NE(r.reason.find("out of order"), std::string::npos) << r.reason;
  EXPECT_EQ(b.frameIds(), (std::vector<int64_t>{1, 2}));
  r = b.push(4, 1.25);  // same capture stamp: the newer delivery replaces the older
  EXPECT_EQ(r.status, PushStatus::kReplaced);
  EXPECT_EQ(r.dropped, (std::vector<int64_t>{2}));
  EXPECT_EQ(b.newestId(), 4);
  EXPECT_EQ(b.frameIds(), (std::vector<int64_t>{1, 4}));
  b.push(5, 1.50);
  const Context c = b.context();
  ASSERT_TRUE(c.full) << c.reason;
  EXPECT_EQ(c.frame_ids, (std::vector<int64_t>{1, 4, 5}));
  EXPECT_THROW(b.push(5, 2.0), std::invalid_argument);  // id already kept
  EXPECT_THROW(b.push(6, std::numeric_limits<double>::quiet_NaN()), std::invalid_argument);
  EXPECT_THROW(b.push(7, std::numeric_limits<double>::infinity()), std::invalid_argument);
}

TEST(PolicyContext, PruningReportsEveryFrameExactlyOnce) {
  ContextBufferOptions o;
  o.context_size = 5;
  ContextBuffer b(o);
  std::multiset<int64_t> gone;
  const std::vector<Frame> frames = stream(30.0, 0.0, 10.0, 0.003, 9);
  size_t max_size = 0;
  for (const Frame& f : frames) {
    const PushResult r = b.push(f.id, f.stamp);
    for (int64_t id : r.dropped) {
      gone.insert(id);
      EXPECT_LT(id, f.id);
    }
    max_size = std::max(max_size, b.size());
    // Every kept frame is still usable by a future context.
    EXPECT_GE(b.frameIds().size(), 1u);
  }
  for (int64_t id : b.frameIds()) gone.insert(id);
  ASSERT_EQ(gone.size(), frames.size());
  for (const Frame& f : frames) EXPECT_EQ(gone.count(f.id), 1u) << f.id;
  EXPECT_LE(max_size, 45u);  // (5 * 0.25 + 0.125) s at 30 Hz = 41 frames, plus jitter
  const size_t kept = b.size();
  EXPECT_EQ(b.clear().size(), kept);  // clear() returns the kept ids
  EXPECT_TRUE(b.empty());
}

TEST(PolicyContext, MaxFramesCapsMemory) {
  ContextBufferOptions o;
  o.context_size = 1;
  o.max_frames = 4;
  ContextBuffer b(o);
  for (const Frame& f : stream(1000.0, 0.0, 0.5, 0.0, 1)) b.push(f.id, f.stamp);
  EXPECT_LE(b.size(), 4u);
}

TEST(PolicyContext, ToleranceOptionAndContextSizeZero) {
  ContextBufferOptions o;
  o.context_size = 3;
  o.tolerance = 0.02;  // tighter than half the 9 Hz period
  ContextBuffer b(o);
  int not_full = 0;
  for (const Frame& f : stream(9.0, 0.0, 5.0, 0.0, 1)) {
    b.push(f.id, f.stamp);
    if (f.stamp > 1.0 && !b.context().full) {
      ++not_full;
      EXPECT_NE(b.context().reason.find("no frame within 0.020 s"), std::string::npos) << b.context().reason;
    }
  }
  EXPECT_GT(not_full, 0);
  o.context_size = 0;
  o.tolerance = -1.0;
  ContextBuffer single(o);
  single.push(7, 3.0);
  const Context c = single.context();
  ASSERT_TRUE(c.full);
  EXPECT_EQ(c.frame_ids, (std::vector<int64_t>{7}));
  single.push(8, 3.1);
  EXPECT_EQ(single.frameIds(), (std::vector<int64_t>{8}));
}

TEST(PolicyContext, RejectsInvalidOptions) {
  ContextBufferOptions o;
  EXPECT_TRUE(o.validate().empty());
  EXPECT_DOUBLE_EQ(o.effectiveTolerance(), 0.125);
  o.context_size = -1;
  o.spacing = 0.0;
  o.backward_reset = -1.0;
  EXPECT_EQ(o.validate().size(), 3u);
  EXPECT_THROW(ContextBuffer{o}, std::invalid_argument);
  ContextBufferOptions t;
  t.tolerance = 0.3;  // > spacing
  EXPECT_EQ(t.validate().size(), 1u);
  t.tolerance = 0.0;
  EXPECT_EQ(t.validate().size(), 1u);
  t.tolerance = 0.1;
  t.max_frames = 3;  // < C + 1 = 6
  EXPECT_EQ(t.validate().size(), 1u);
  try {
    ContextBuffer b(t);
    ADD_FAILURE() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("max_frames"), std::string::npos) << e.what();
  }
  ContextMode m = ContextMode::kTimestamp;
  EXPECT_TRUE(parseContextMode("camera_rate", &m));
  EXPECT_EQ(m, ContextMode::kCameraRate);
  EXPECT_STREQ(toString(m), "camera_rate");
  EXPECT_FALSE(parseContextMode("4hz", &m));
}

}  // namespace
}  // namespace policy
}  // namespace uni_nav
