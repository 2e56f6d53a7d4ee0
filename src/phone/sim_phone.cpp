#include "uni_nav/phone/sim_phone.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <thread>

namespace uni_nav {
namespace phone {

SimulatedPhoneClock::SimulatedPhoneClock(double offset_s, double jitter_ms, uint64_t seed)
    : offset_ns_(static_cast<int64_t>(std::llround(offset_s * 1e9))),
      jitter_ms_(jitter_ms),
      rng_(seed),
      noise_(0.0, jitter_ms > 0 ? jitter_ms * 1e6 : 1.0) {}

int64_t SimulatedPhoneClock::now() {
  const double j = jitter_ms_ > 0 ? noise_(rng_) : 0.0;
  last_ = std::max(last_ + 1, monotonicNs() + offset_ns_ + static_cast<int64_t>(std::llround(j)));
  return last_;
}

SimulatedPhone::SimulatedPhone(const SimulatedPhoneOptions& options, std::function<void(const std::string&)> log)
    : o_(options),
      log_(std::move(log)),
      clock_(new SimulatedPhoneClock(options.clock_offset_s, options.jitter_ms, options.seed)),
      backoff_(options.backoff_min_s) {
  ClientOptions co = o_.client;
  SimulatedPhoneClock* clock = clock_.get();
  co.clock = [clock]() { return clock->now(); };
  client_.reset(new Client(co));
}

bool SimulatedPhone::ensureConnected() {
  if (client_->connected()) return true;
  const Status s = client_->connect();
  const std::string where = o_.client.host + ":" + std::to_string(o_.client.port);
  if (s) {
    log("connected to " + where);
    backoff_ = o_.backoff_min_s;
    return true;
  }
  ++connect_failures_;
  char delay[32];
  std::snprintf(delay, sizeof(delay), "%.1f", backoff_);
  log(where + ": " + s.describe() + "; retrying in " + delay + " s");
  std::this_thread::sleep_for(std::chrono::duration<double>(backoff_));
  backoff_ = std::min(o_.backoff_max_s, backoff_ * 2.0);
  return false;
}

void SimulatedPhone::waitUntil(int64_t due_ns, const std::function<bool()>& stop) {
  while (!(stop && stop())) {
    const int64_t left = due_ns - monotonicNs();
    if (left <= 0) return;
    if (client_->connected()) {
      const Status s = client_->service(static_cast<int>(std::min<int64_t>(left / 1000000 + 1, 20)));
      if (!s) log("connection lost: " + s.describe());
    } else {
      std::this_thread::sleep_for(std::chrono::nanoseconds(std::min<int64_t>(left, 20000000)));
    }
  }
}

Status SimulatedPhone::send(const FrameInfo& info, const uint8_t* jpeg, size_t size) {
  const Status s = client_->sendFrame(info, jpeg, size);
  if (!s) {
    log("frame not sent: " + s.describe());
    client_->abort();
    return s;
  }
  ++frames_sent_;
  return s;
}

void SimulatedPhone::close() {
  if (client_->connected()) client_->close();
}

}  // namespace phone
}  // namespace uni_nav
