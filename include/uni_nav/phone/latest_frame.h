// A thread-safe single slot holding only the newest item: put() replaces an item not taken yet (and counts it as
// dropped), take() empties the slot. The receiver puts frames, the publisher takes them: old frames are never
// queued, and the drop count says how many the consumer was too slow for.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <utility>

namespace uni_nav {
namespace phone {

template <typename T>
class LatestFrame {
 public:
  /// Stores `item`; returns true if it replaced one that was never taken (a drop).
  bool put(T item) {
    bool dropped;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      dropped = full_;
      if (dropped) ++dropped_;
      ++put_;
      item_ = std::move(item);
      full_ = true;
    }
    cv_.notify_one();
    return dropped;
  }

  /// Moves the item out if there is one.
  bool take(T* out) {
    std::lock_guard<std::mutex> lock(mutex_);
    return takeLocked(out);
  }

  /// Waits up to `timeout` for an item (or until close()).
  template <typename Rep, typename Period>
  bool waitTake(T* out, std::chrono::duration<Rep, Period> timeout) {
    std::unique_lock<std::mutex> lock(mutex_);
    cv_.wait_for(lock, timeout, [this] { return full_ || closed_; });
    return takeLocked(out);
  }

  /// Wakes every waiter (shutdown); puts still work.
  void close() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      closed_ = true;
    }
    cv_.notify_all();
  }

  bool empty() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return !full_;
  }
  uint64_t dropped() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return dropped_;
  }
  uint64_t putCount() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return put_;
  }
  uint64_t takenCount() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return taken_;
  }

 private:
  bool takeLocked(T* out) {
    if (!full_) return false;
    *out = std::move(item_);
    item_ = T();
    full_ = false;
    ++taken_;
    return true;
  }

  mutable std::mutex mutex_;
  std::condition_variable cv_;
  T item_{};
  bool full_ = false;
  bool closed_ = false;
  uint64_t dropped_ = 0;
  uint64_t put_ = 0;
  uint64_t taken_ = 0;
};

}  // namespace phone
}  // namespace uni_nav
