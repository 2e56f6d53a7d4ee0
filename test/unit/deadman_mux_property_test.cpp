// Randomised property test of the deadman mux core: >= 10^5 random sequences of Joy, policy and clock events, each with
// random valid options. Checked on every output cycle:
//  - disarmed (source none) => exactly zero; armed state equals an independent event-level model of the deadman rule;
//  - non-zero => the last Joy is fresh and valid, and (policy) the enable button is held and the policy fresh, or
//    (teleop) the teleop button is held with the stick out of the dead zone;
//  - zero on the first cycle after a release or a timeout;
//  - caps never exceeded, output finite, acceleration within the limits.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <random>

#include "mux_test_util.h"
#include "uni_nav/deadman_mux.h"

namespace uni_nav {
namespace {

struct Oracle {
  // Independent model of the rule "policy passes only after a press seen after a release since the last fault, with
  // the stick neutral and the policy fresh, and until the next fault".
  bool have_joy = false, joy_valid = false, enable = false, teleop = false, neutral = false;
  double joy_t = 0.0;
  bool have_policy = false;
  double policy_t = 0.0;
  bool released_after_fault = false;
  bool policy_armed = false;
  bool teleop_released_after_fault = false;
  bool teleop_armed = false;
  double last_t = -std::numeric_limits<double>::infinity();

  bool disarmed_armed = false;  // an armed latch was disarmed since the last cycle

  void fault() {
    disarmed_armed = disarmed_armed || policy_armed || teleop_armed;
    policy_armed = false;
    released_after_fault = false;
    teleop_armed = false;
    teleop_released_after_fault = false;
  }
};

class Rng {
 public:
  explicit Rng(uint64_t seed) : gen_(seed) {}
  double uniform(double a, double b) { return std::uniform_real_distribution<double>(a, b)(gen_); }
  bool chance(double p) { return uniform(0.0, 1.0) < p; }
  int integer(int a, int b) { return std::uniform_int_distribution<int>(a, b)(gen_); }

 private:
  std::mt19937_64 gen_;
};

DeadmanMuxOptions randomOptions(Rng& r) {
  DeadmanMuxOptions o;
  o.rate = r.uniform(10.0, 50.0);
  o.joy_timeout = r.uniform(1.0 / o.rate, 0.6);
  o.policy_timeout = r.uniform(1.0 / o.rate, 1.0);
  o.enable_button = r.integer(0, 5);
  o.teleop_enable_button = r.chance(0.2) ? -1 : o.enable_button + r.integer(1, 4);
  o.teleop_axis_linear = r.integer(0, 3);
  o.teleop_axis_angular = (o.teleop_axis_linear + r.integer(1, 3)) % 4;
  o.teleop_deadzone = r.uniform(0.0, 0.3);
  o.teleop_scale_linear = r.uniform(-1.0, 1.0);
  o.teleop_scale_angular = r.uniform(-2.0, 2.0);
  o.max_linear = r.uniform(0.0, 0.5);
  o.max_reverse = r.chance(0.5) ? 0.0 : r.uniform(0.0, 0.3);
  o.max_angular = r.uniform(0.0, 1.5);
  o.max_linear_accel = r.uniform(0.05, 3.0);
  o.max_linear_decel = r.uniform(0.05, 5.0);
  o.max_angular_accel = r.uniform(0.05, 5.0);
  o.max_angular_decel = r.uniform(0.05, 8.0);
  o.actuation_threshold = r.chance(0.3) ? 0.0 : r.uniform(0.0, 0.1);
  return o;
}

struct Stats {
  long cycles = 0, nonzero = 0, policy = 0, teleop = 0, after_release = 0, after_timeout = 0;
};

// Runs one random sequence; returns false (with a gtest failure) at the first violated property.
bool runSequence(uint64_t seed, Stats& stats) {
  Rng r(seed);
  const DeadmanMuxOptions o = randomOptions(r);
  if (!o.validate().empty()) {
    ADD_FAILURE() << "seed " << seed << ": generated invalid options: " << o.validate().front();
    return false;
  }
  DeadmanMux mux(o);
  Oracle m;
  double t = r.uniform(0.0, 1000.0);
  bool enable = false, teleop = false;
  float lin = 0.0f, ang = 0.0f;
  bool release_pending = false;  // a Joy released the enable button since the last cycle
  bool zero_forced = false;      // an armed latch was disarmed since the last cycle
  bool have_prev = false;
  Twist2D prev;
  double prev_t = 0.0;
  bool prev_active = false;
  const int n_events = r.integer(20, 300);
  const size_t max_axis = static_cast<size_t>(std::max(o.teleop_axis_linear, o.teleop_axis_angular));
  const int max_button = std::max(o.enable_button, o.teleop_enable_button);

  for (int i = 0; i < n_events; ++i) {
    // Clock: mostly small steps, sometimes a long gap, rarely a jump backwards.
    const double u = r.uniform(0.0, 1.0);
    if (u < 0.002)
      t -= r.uniform(0.01, 5.0);
    else if (u < 0.05)
      t += r.uniform(0.1, 1.5);
    else
      t += r.uniform(0.0, 0.06);
    const bool backwards = t < m.last_t;
    if (backwards) {
      m.fault();
      m.have_joy = m.have_policy = m.joy_valid = false;
      have_prev = false;
    }
    m.last_t = t;

    const double e = r.uniform(0.0, 1.0);
    if (e < 0.4) {
      // A Joy message.
      if (r.chance(0.12)) enable = !enable;
      if (r.chance(0.05)) teleop = !teleop;
      if (r.chance(0.08)) lin = r.chance(0.6) ? 0.0f : static_cast<float>(r.uniform(-1.0, 1.0));
      if (r.chance(0.05)) ang = r.chance(0.6) ? 0.0f : static_cast<float>(r.uniform(-1.0, 1.0));
      JoyInput j;
      j.axes.assign(max_axis + 1 + static_cast<size_t>(r.integer(0, 3)), 0.0f);
      j.buttons.assign(static_cast<size_t>(max_button + 1 + r.integer(0, 3)), 0);
      j.axes[static_cast<size_t>(o.teleop_axis_linear)] = lin;
      j.axes[static_cast<size_t>(o.teleop_axis_angular)] = ang;
      j.buttons[static_cast<size_t>(o.enable_button)] = enable ? 1 : 0;
      if (o.teleop_enable_button >= 0) j.buttons[static_cast<size_t>(o.teleop_enable_button)] = teleop ? 1 : 0;
      bool valid = true;
      if (r.chance(0.01)) {
        j.buttons.resize(static_cast<size_t>(r.integer(0, max_button)));
        valid = false;
      } else if (r.chance(0.01)) {
        j.axes[static_cast<size_t>(o.teleop_axis_angular)] = std::numeric_limits<float>::quiet_NaN();
        valid = false;
      }
      mux.onJoy(t, j);

      const bool neutral = valid && std::abs(lin) <= o.teleop_deadzone && std::abs(ang) <= o.teleop_deadzone;
      m.have_joy = true;
      m.joy_t = t;
      m.joy_valid = valid;
      m.enable = valid && enable;
      m.teleop = valid && teleop && o.teleop_enable_button >= 0;
      m.neutral = neutral;
      if (!valid) {
        m.fault();
      } else {
        const bool policy_fresh = m.have_policy && t - m.policy_t <= o.policy_timeout;
        if (!enable) {
          if (m.policy_armed) release_pending = m.disarmed_armed = true;
          m.policy_armed = false;
          m.released_after_fault = true;
        } else if (!m.policy_armed && m.released_after_fault) {
          m.released_after_fault = false;
          m.policy_armed = neutral && policy_fresh;
        }
        if (o.teleop_enable_button >= 0) {
          if (!teleop) {
            if (m.teleop_armed) m.disarmed_armed = true;
            m.teleop_armed = false;
            m.teleop_released_after_fault = true;
          } else if (!m.teleop_armed && m.teleop_released_after_fault) {
            m.teleop_released_after_fault = false;
            m.teleop_armed = neutral;
          }
        }
        if (!neutral && m.policy_armed) {
          m.policy_armed = false;
          m.disarmed_armed = true;
        }
      }
    } else if (e < 0.7) {
      // A policy command: sometimes huge, sometimes not finite.
      Twist2D cmd{r.uniform(-1.0, 1.0), r.uniform(-2.0, 2.0)};
      if (r.chance(0.05)) cmd.linear *= 100.0;
      const bool finite = !r.chance(0.005);
      if (!finite) cmd.angular = std::numeric_limits<double>::infinity();
      mux.onPolicy(t, cmd);
      if (finite) {
        m.have_policy = true;
        m.policy_t = t;
      } else {
        if (m.policy_armed) m.disarmed_armed = true;
        m.policy_armed = false;
        m.released_after_fault = false;
      }
    } else {
      // An output cycle.
      const MuxOutput out = mux.update(t);
      ++stats.cycles;
      const bool joy_fresh = m.have_joy && t - m.joy_t <= o.joy_timeout;
      const bool policy_fresh = m.have_policy && t - m.policy_t <= o.policy_timeout;
      bool timed_out = false;
      if (m.have_joy && !joy_fresh) {
        timed_out = m.policy_armed || m.teleop_armed;
        m.fault();
        m.joy_valid = false;
      }
      if (m.policy_armed && !policy_fresh) {
        timed_out = true;
        m.disarmed_armed = true;
        m.policy_armed = false;
        m.released_after_fault = false;
      }
      zero_forced = m.disarmed_armed;
      m.disarmed_armed = false;
      const bool teleop_active = !zero_forced && m.teleop_armed && m.joy_valid && !m.neutral;

      auto fail = [&](const std::string& what) {
        ADD_FAILURE() << "seed " << seed << " event " << i << " t=" << t << ": " << what << " (out " << out.cmd.linear
                      << ", " << out.cmd.angular << ", source " << toString(out.source) << ", reason '" << out.reason
                      << "')";
        return false;
      };
      if (!out.cmd.isFinite()) return fail("non-finite output");
      if (out.source == MuxSource::kNone && !out.cmd.isZero()) return fail("non-zero output while disarmed");
      if (out.armed != m.policy_armed) return fail(std::string("armed=") + (out.armed ? "1" : "0") + " model=" +
                                                   (m.policy_armed ? "1" : "0"));
      const MuxSource expected = zero_forced     ? MuxSource::kNone
                                 : teleop_active ? MuxSource::kTeleop
                                 : m.policy_armed ? MuxSource::kPolicy
                                                  : MuxSource::kNone;
      if (out.source != expected) return fail(std::string("source, model says ") + toString(expected));
      if (!out.cmd.isZero()) {
        ++stats.nonzero;
        if (!joy_fresh || !m.joy_valid) return fail("non-zero without a fresh valid Joy");
        if (out.source == MuxSource::kPolicy && !(m.enable && policy_fresh && m.neutral))
          return fail("policy passed without enable held, fresh policy and neutral stick");
        if (out.source == MuxSource::kTeleop && !(m.teleop && !m.neutral))
          return fail("teleop passed without its button held and the stick out of the dead zone");
      }
      if (release_pending) {
        ++stats.after_release;
        if (!out.cmd.isZero()) return fail("non-zero on the first cycle after release");
      }
      if (timed_out) {
        ++stats.after_timeout;
        if (out.source == MuxSource::kPolicy || (!joy_fresh && !out.cmd.isZero()))
          return fail("non-zero on the first cycle after a timeout");
      }
      if (out.cmd.linear > o.max_linear + 1e-12 || out.cmd.linear < -o.max_reverse - 1e-12 ||
          std::abs(out.cmd.angular) > o.max_angular + 1e-12)
        return fail("cap exceeded");
      if (out.source != MuxSource::kNone) {
        const Twist2D from = (have_prev && prev_active) ? prev : Twist2D{};
        const double dt = have_prev ? std::clamp(t - prev_t, 0.0, 2.0 / o.rate) : 1.0 / o.rate;
        // The ramp may jump across the actuation dead band (the platform does not move inside it).
        if (std::abs(out.cmd.linear - from.linear) >
            std::max(o.max_linear_accel, o.max_linear_decel) * dt + o.actuation_threshold + 1e-9)
          return fail("linear acceleration limit exceeded");
        if (out.cmd.linear != 0.0 && std::abs(out.cmd.linear) < o.actuation_threshold - 1e-12)
          return fail("linear command inside the actuation dead band");
        if (std::abs(out.cmd.angular - from.angular) >
            std::max(o.max_angular_accel, o.max_angular_decel) * dt + 1e-9)
          return fail("angular acceleration limit exceeded");
      }
      stats.policy += out.source == MuxSource::kPolicy;
      stats.teleop += out.source == MuxSource::kTeleop;
      release_pending = false;
      have_prev = true;
      prev = out.cmd;
      prev_t = t;
      prev_active = out.source != MuxSource::kNone;
    }
  }
  return true;
}

TEST(DeadmanMuxProperty, RandomSequencesNeverViolateTheSafetyRules) {
  const char* env = std::getenv("UNI_NAV_PROPERTY_SEQUENCES");
  const long n = env ? std::max(1L, std::atol(env)) : 100000L;
  Stats stats;
  long failures = 0;
  for (long s = 0; s < n && failures < 5; ++s)
    if (!runSequence(0x5eed0000ULL + static_cast<uint64_t>(s), stats)) ++failures;
  EXPECT_EQ(failures, 0);
  // The generator must actually exercise the interesting cases, or the properties above prove little.
  EXPECT_GT(stats.policy, n / 4) << "too few cycles forwarding the policy";
  EXPECT_GT(stats.teleop, n / 50) << "too few teleop cycles";
  EXPECT_GT(stats.after_release, n / 10) << "too few releases while armed";
  EXPECT_GT(stats.after_timeout, n / 20) << "too few timeouts while armed";
  std::printf("property test: %ld sequences, %ld cycles, %ld non-zero, %ld policy, %ld teleop, %ld after release, %ld "
              "after timeout\n",
              n, stats.cycles, stats.nonzero, stats.policy, stats.teleop, stats.after_release, stats.after_timeout);
}

}  // namespace
}  // namespace uni_nav
