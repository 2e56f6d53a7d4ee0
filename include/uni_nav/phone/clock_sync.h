// Phone -> laptop clock offset from timestamped PING/PONG exchanges, NTP style: of the samples in a sliding window,
// the one with the smallest round trip gives the offset (its queueing delays are the smallest, so the least
// asymmetric), and half its round trip bounds the error. Time is always an argument; no clock is read here.
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>

#include "uni_nav/phone/status.h"

namespace uni_nav {
namespace phone {

/// One exchange: t1 laptop send, t2 phone receive, t3 phone send, t4 laptop receive (ns, monotonic clocks).
struct ClockSample {
  int64_t t1 = 0, t2 = 0, t3 = 0, t4 = 0;
  /// phone - laptop: ((t2 - t1) + (t3 - t4)) / 2.
  int64_t offset() const;
  /// Time on the network: (t4 - t1) - (t3 - t2).
  int64_t roundTrip() const;
};

class ClockSync {
 public:
  struct Options {
    int64_t window_ns = 30'000'000'000;    ///< samples older than this (by t4, before the newest) are forgotten
    size_t max_samples = 256;              ///< and at most this many are kept
    int64_t max_round_trip_ns = 1'000'000'000;  ///< slower exchanges are refused (useless, likely stale)
  };

  ClockSync() = default;
  explicit ClockSync(const Options& options) : options_(options) {}

  /// Adds an exchange. kInvalidArgument (sample not kept) if t4 < t1, t3 < t2, a time is negative or >= 2^62,
  /// the round trip is over the limit, or t4 goes back before the newest sample's.
  Status addSample(int64_t t1, int64_t t2, int64_t t3, int64_t t4);
  void reset();

  bool valid() const { return !samples_.empty(); }
  /// phone - laptop (ns) of the minimum round-trip sample in the window; 0 when not valid.
  int64_t offsetNs() const { return valid() ? best_.offset() : 0; }
  /// Half the round trip of that sample: |true offset - offsetNs()| <= uncertaintyNs() whatever the asymmetry.
  int64_t uncertaintyNs() const { return valid() ? (best_.roundTrip() + 1) / 2 : 0; }
  size_t sampleCount() const { return samples_.size(); }
  const ClockSample& best() const { return best_; }

  /// A phone clock time on the laptop clock (phone_ns - offset); phone_ns itself when not valid.
  int64_t toLaptopNs(int64_t phone_ns) const { return phone_ns - offsetNs(); }
  int64_t toPhoneNs(int64_t laptop_ns) const { return laptop_ns + offsetNs(); }

 private:
  void chooseBest();

  Options options_;
  std::deque<ClockSample> samples_;
  ClockSample best_;
};

}  // namespace phone
}  // namespace uni_nav
