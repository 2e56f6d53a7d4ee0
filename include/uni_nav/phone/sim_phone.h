// A simulated phone, for the programs that play one (uni_phone_sim streams a recording, sim_camera_node renders the
// simulated robot's view): the phone's monotonic clock (this machine's CLOCK_MONOTONIC + an offset, Gaussian jitter on
// every reading, never going backwards, as a phone's clock), and a Client that reconnects with backoff, waits for a
// frame's time while answering the receiver's clock pings from that clock, and sends frames. One thread.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <random>
#include <string>

#include "uni_nav/phone/client.h"

namespace uni_nav {
namespace phone {

class SimulatedPhoneClock {
 public:
  /// offset_s: phone clock - this machine's monotonic clock; jitter_ms: standard deviation of each reading.
  SimulatedPhoneClock(double offset_s, double jitter_ms, uint64_t seed);
  /// A reading (ns): monotonic + offset + jitter, at least 1 ns after the previous reading.
  int64_t now();
  /// The phone-clock time of a monotonic time of this machine (no jitter).
  int64_t fromMonotonic(int64_t mono_ns) const { return mono_ns + offset_ns_; }

 private:
  int64_t offset_ns_;
  double jitter_ms_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> noise_;
  int64_t last_ = 0;
};

struct SimulatedPhoneOptions {
  ClientOptions client;         ///< host, port, key, client id, timeouts (its clock is replaced by the phone's)
  double clock_offset_s = 1000.0;
  double jitter_ms = 0.0;       ///< >= 0
  uint64_t seed = 1;            ///< jitter random stream
  double backoff_min_s = 0.2;   ///< first reconnect delay; doubles up to backoff_max_s
  double backoff_max_s = 5.0;
};

class SimulatedPhone {
 public:
  /// log: where connection news and failures go (one line each, without a newline); empty: nowhere.
  explicit SimulatedPhone(const SimulatedPhoneOptions& options, std::function<void(const std::string&)> log = {});

  /// Connected afterwards? One connection attempt if not connected; a failed one is logged and followed by the
  /// backoff delay (doubling, reset by a success).
  bool ensureConnected();
  /// Waits until this machine's monotonic clock reaches due_ns, answering pings meanwhile (a lost connection is
  /// logged); returns early when stop() says so.
  void waitUntil(int64_t due_ns, const std::function<bool()>& stop);
  /// Sends one frame (info.seq assigned by the session); a failed send is logged and the connection dropped.
  Status send(const FrameInfo& info, const uint8_t* jpeg, size_t size);
  /// Sends BYE and closes, if connected.
  void close();

  SimulatedPhoneClock& clock() { return *clock_; }
  Client& client() { return *client_; }
  bool connected() const { return client_->connected(); }
  uint64_t connectFailures() const { return connect_failures_; }
  uint64_t framesSent() const { return frames_sent_; }

 private:
  void log(const std::string& line) const {
    if (log_) log_(line);
  }

  SimulatedPhoneOptions o_;
  std::function<void(const std::string&)> log_;
  std::unique_ptr<SimulatedPhoneClock> clock_;
  std::unique_ptr<Client> client_;
  double backoff_;
  uint64_t connect_failures_ = 0, frames_sent_ = 0;
};

}  // namespace phone
}  // namespace uni_nav
