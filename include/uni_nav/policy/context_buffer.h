// The observation context of the policies: C + 1 frames, oldest first, picked by capture time at the spacing the
// models were trained with (0.25 s, 4 Hz), whatever the camera rate. Torch-free and ROS-free; time is an argument.
//
// The buffer stores frame ids and capture stamps only; the caller keeps the images / encodings keyed by frame id
// and frees those the buffer reports as dropped.
//
// kTimestamp (default): the newest slot is always the latest frame pushed. Older slot k (k = 1..C) is the kept frame
// whose stamp is closest to newest - k * spacing, searched among the frames older than the one chosen for slot k - 1
// (so the slots are distinct and ordered; on an exact tie the newer frame wins). A slot whose closest frame is more
// than `tolerance` away makes the context not full, with the reason (history too short, or a gap: dropped frames).
// Frames too old for any future context (older than newest - C * spacing - tolerance) are pruned and reported.
// Stamps must increase: a stamp equal to the newest replaces it (the old id is dropped); a stamp older than the
// newest by at most `backward_reset` is an out-of-order frame and is rejected (its id is reported dropped); a jump
// further back (a restarted bag or clock) resets the buffer: everything kept is dropped and the new frame starts a
// new history.
//
// kCameraRate: the reference deployment's queue, the last C + 1 frames pushed, in arrival order, whatever their
// stamps (no reordering, rejection or reset). The slot errors still measure how far that is from the training
// spacing.
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <string>
#include <vector>

namespace uni_nav {
namespace policy {

enum class ContextMode {
  kTimestamp,   ///< slots at the training spacing by capture time
  kCameraRate,  ///< the reference: the last C + 1 arrivals
};
const char* toString(ContextMode mode);
/// Parses "timestamp" / "camera_rate"; false on anything else.
bool parseContextMode(const std::string& text, ContextMode* mode);

struct ContextBufferOptions {
  int context_size = 5;  ///< C: the context has C + 1 frames (5 GNM/ViNT, 3 NoMaD), in [0, 64]
  ContextMode mode = ContextMode::kTimestamp;
  double spacing = 0.25;        ///< s between context slots (the policy file's frame_spacing_s), > 0
  double tolerance = -1.0;      ///< s, max |stamp - slot target|; < 0: spacing / 2. Otherwise in (0, spacing]
  double backward_reset = 1.0;  ///< s: a stamp further back than this from the newest resets the buffer, >= 0
  size_t max_frames = 512;      ///< hard cap on kept frames (the oldest go first), >= C + 1

  /// Problems with the options, one message each; empty when valid.
  std::vector<std::string> validate() const;
  /// The tolerance in effect.
  double effectiveTolerance() const { return tolerance < 0.0 ? spacing / 2.0 : tolerance; }
};

enum class PushStatus {
  kAdded,     ///< the frame is the newest
  kReplaced,  ///< same stamp as the newest: it replaced it (the old id is in dropped)
  kRejected,  ///< older than the newest (out of order): not kept, its own id is in dropped
  kReset,     ///< the clock jumped back: the buffer was cleared, then the frame added
};
const char* toString(PushStatus status);

struct PushResult {
  PushStatus status = PushStatus::kAdded;
  std::vector<int64_t> dropped;  ///< frame ids the buffer no longer holds (free their images / encodings)
  std::string reason;            ///< for kReplaced / kRejected / kReset
};

struct Context {
  bool full = false;
  std::string reason;              ///< why not full; empty when full
  std::vector<int64_t> frame_ids;  ///< C + 1 ids, oldest first (only when full)
  std::vector<double> stamps;      ///< their capture stamps
  std::vector<double> targets;     ///< the slot target times (newest - k * spacing)
  double max_slot_error = 0.0;     ///< s, max |stamp - target| over the slots (over those found when not full)
};

class ContextBuffer {
 public:
  /// Throws std::invalid_argument (every problem listed) for invalid options.
  explicit ContextBuffer(const ContextBufferOptions& options = ContextBufferOptions());

  /// A new frame captured at `stamp` (s). Throws std::invalid_argument for a non-finite stamp or an id already kept.
  PushResult push(int64_t frame_id, double stamp);
  /// The context for the frames kept now.
  Context context() const;
  /// Forget everything; returns the ids that were kept.
  std::vector<int64_t> clear();

  size_t size() const { return frames_.size(); }
  bool empty() const { return frames_.empty(); }
  /// The newest frame's id / stamp (-1 / NaN when empty).
  int64_t newestId() const;
  double newestStamp() const;
  /// Every kept frame id, oldest first.
  std::vector<int64_t> frameIds() const;
  const ContextBufferOptions& options() const { return options_; }

 private:
  struct Entry {
    int64_t id;
    double stamp;
  };
  void prune(std::vector<int64_t>* dropped);
  Context timestampContext() const;
  Context cameraRateContext() const;

  ContextBufferOptions options_;
  double tolerance_ = 0.125;
  double history_start_ = 0.0;  ///< stamp of the first frame since construction / clear() / reset
  std::deque<Entry> frames_;    ///< oldest first; strictly increasing stamps in kTimestamp mode
};

}  // namespace policy
}  // namespace uni_nav
