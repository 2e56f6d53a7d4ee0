// uni_phone_sim: plays the phone. Streams the RGB frames (original JPEG bytes) and intrinsics of an MCAP recording
// over the phone protocol (docs/phone-protocol.md) to phone_receiver_node, in real time, answering the receiver's
// clock pings from a simulated phone clock (offset, jitter). `uni_phone_sim --help`.
#include <algorithm>
#include <cinttypes>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "uni_nav/cli.h"
#include "uni_nav/phone/camera_model.h"
#include "uni_nav/phone/client.h"
#include "uni_nav/phone/jpeg.h"
#include "uni_nav/phone/sim_phone.h"
#include "uni_nav/recording/profile.h"
#include "uni_nav/recording/reader.h"

namespace {

namespace phone = uni_nav::phone;
namespace recording = uni_nav::recording;

const char* kUsage = R"(uni_phone_sim: stream an MCAP recording's RGB frames to phone_receiver_node as the phone would

usage: uni_phone_sim RECORDING.mcap --key-file FILE [options]

Reads the recording's RGB stream (JPEG) and its intrinsics through the recording profile and sends each frame over
the phone protocol (TCP, HMAC-SHA256 authenticated) at the recording's pace, with the capture time on a simulated
phone monotonic clock (this machine's CLOCK_MONOTONIC + --clock-offset, each reading with Gaussian --jitter-ms).
The receiver's clock pings are answered from that clock, so it can estimate the offset. On a lost connection it
reconnects with backoff and goes on with the frame due then (the frames in between are skipped).

options:
  --key-file FILE       pre-shared key (hex or raw bytes, as the receiver's ~key_file)          (required)
  --host HOST           receiver address                                                       (default 127.0.0.1)
  --port N              receiver port                                                          (default 5600)
  --rate R              playback speed factor                                                  (default 1)
  --start S             seconds into the recording                                             (default 0)
  --duration S          seconds to play (0: to the end)                                        (default 0)
  --loop                start again at the end
  --frames N            stop after N frames (0: no limit)                                      (default 0)
  --clock-offset S      phone clock - this machine's monotonic clock, seconds                  (default 1000)
  --jitter-ms J         standard deviation of every phone clock reading, ms                    (default 0)
  --profile P           auto | default | a recording profile YAML                              (default auto)
  --no-intrinsics       send frames without intrinsics (the receiver then needs a calibration)
  --client-id ID        sent in AUTH                                                           (default uni_phone_sim)
  --seed N              jitter random seed                                                     (default 1)
  --quiet               no progress line
  --help                this text

Exit status: 0 done, 1 failure (unreadable recording, no RGB stream, bad key file), 64 usage.
)";

volatile std::sig_atomic_t g_stop = 0;
void onSignal(int) { g_stop = 1; }

}  // namespace

int main(int argc, char** argv) {
  namespace cli = uni_nav::cli;
  std::string file, key_file, host = "127.0.0.1", profile_arg = "auto", client_id = "uni_phone_sim";
  int port = 5600;
  int64_t frames_limit = 0, seed = 1;
  double rate = 1.0, start = 0.0, duration = 0.0, offset_s = 1000.0, jitter_ms = 0.0;
  bool loop = false, intrinsics = true, quiet = false;
  cli::Args args("uni_phone_sim", kUsage);
  args.positional("RECORDING.mcap", &file).option("--key-file", &key_file).option("--host", &host);
  args.option("--port", &port).option("--rate", &rate).option("--start", &start).option("--duration", &duration);
  args.option("--frames", &frames_limit).option("--clock-offset", &offset_s).option("--jitter-ms", &jitter_ms);
  args.option("--profile", &profile_arg).option("--client-id", &client_id).option("--seed", &seed);
  args.flag("--loop", &loop).flag("--no-intrinsics", &intrinsics, false).flag("--quiet", &quiet);
  if (auto rc = args.parse(argc, argv)) return *rc;
  if (port < 1 || port > 65535) return args.usage("--port must be in [1, 65535]");
  if (!(rate > 0)) return args.usage("--rate must be > 0");
  if (start < 0 || duration < 0 || frames_limit < 0 || jitter_ms < 0)
    return args.usage("--start, --duration, --frames and --jitter-ms must be >= 0");
  if (key_file.empty()) return args.usage("--key-file is required");
  std::vector<uint8_t> key;
  {
    const phone::Status s = phone::loadKeyFile(key_file, &key);
    if (!s) {
      std::fprintf(stderr, "uni_phone_sim: %s\n", s.describe().c_str());
      return cli::kFailure;
    }
  }
  recording::RecordingProfile profile = recording::defaultProfile();
  if (profile_arg != "auto" && profile_arg != "default") {
    const auto s = recording::loadProfile(profile_arg, &profile);
    if (!s) {
      std::fprintf(stderr, "uni_phone_sim: %s\n", s.describe().c_str());
      return cli::kFailure;
    }
  }
  recording::RecordingReader reader;
  {
    const auto s = reader.open(file, profile);
    if (!s) {
      std::fprintf(stderr, "uni_phone_sim: %s\n", s.describe().c_str());
      return cli::kFailure;
    }
    if (!reader.binding(recording::Stream::kRgb)) {
      std::fprintf(stderr, "uni_phone_sim: %s: no RGB stream in profile '%s'\n", file.c_str(), profile.name.c_str());
      return cli::kFailure;
    }
  }
  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);
  std::signal(SIGPIPE, SIG_IGN);

  phone::SimulatedPhoneOptions po;
  po.client.host = host;
  po.client.port = static_cast<uint16_t>(port);
  po.client.key = key;
  po.client.client_id = client_id;
  po.clock_offset_s = offset_s;
  po.jitter_ms = jitter_ms;
  po.seed = static_cast<uint64_t>(seed);
  phone::SimulatedPhone sim(po, [quiet](const std::string& line) {
    if (!quiet || line.rfind("connected", 0) != 0) std::fprintf(stderr, "uni_phone_sim: %s\n", line.c_str());
  });
  phone::Client& client = sim.client();
  uint64_t sent = 0, skipped = 0;  // skipped: not connected, or overdue after a reconnect
  auto stop = []() { return g_stop != 0; };
  auto ensure_connected = [&]() { return g_stop ? sim.connected() : sim.ensureConnected(); };

  const recording::RecordingInfo& info = reader.info();
  recording::ReadOptions ro;
  ro.streams = {recording::Stream::kRgb, recording::Stream::kRgbCalibration};
  ro.start = info.start_log_time + static_cast<uint64_t>(std::llround(start * 1e9));
  if (duration > 0) ro.end = ro.start + static_cast<uint64_t>(std::llround(duration * 1e9));
  phone::FrameInfo fi;
  bool have_calibration = false;
  uni_nav::mcap::CameraCalibration calibration;
  int last_progress = -1;
  do {
    int64_t wall0 = 0;
    uint64_t log0 = 0;
    const auto s = reader.read(ro, [&](const recording::Sample& smp) {
      if (g_stop || (frames_limit > 0 && sent >= static_cast<uint64_t>(frames_limit))) return false;
      if (const auto* c = smp.calibration()) {
        calibration = *c;
        have_calibration = true;
        return true;
      }
      const auto* img = smp.rgb();
      if (!img) return true;
      if (wall0 == 0) {
        wall0 = phone::monotonicNs();
        log0 = smp.log_time;
      }
      const int64_t due = wall0 + static_cast<int64_t>((smp.log_time - log0) / rate);
      sim.waitUntil(due, stop);  // answering pings meanwhile
      // Frames whose time passed while (re)connecting are skipped, not sent in a burst: a camera does not queue.
      if (!ensure_connected() || phone::monotonicNs() - due > static_cast<int64_t>(50e6)) {
        ++skipped;
        return true;
      }
      fi = phone::FrameInfo();
      fi.capture_time_ns = static_cast<uint64_t>(sim.clock().now());
      int w = 0, h = 0;
      if (phone::readJpegSize(img->data.data(), img->data.size(), &w, &h)) {
        fi.width = static_cast<uint32_t>(w);
        fi.height = static_cast<uint32_t>(h);
      }
      if (intrinsics && have_calibration && calibration.K[0] > 0) {
        phone::CameraModel m = phone::modelFromIntrinsics(static_cast<int>(calibration.width),
                                                          static_cast<int>(calibration.height), calibration.K[0],
                                                          calibration.K[4], calibration.K[2], calibration.K[5]);
        if (w > 0 && (m.width != w || m.height != h)) m = m.scaledTo(w, h);
        fi.has_intrinsics = true;
        fi.intrinsics = {m.K[0], m.K[4], m.K[2], m.K[5]};
      }
      if (!sim.send(fi, img->data.data(), img->data.size())) {
        ++skipped;
        return true;
      }
      ++sent;
      const int pct = info.end_log_time > info.start_log_time
                          ? static_cast<int>(100.0 * (smp.log_time - info.start_log_time) /
                                             (info.end_log_time - info.start_log_time))
                          : 0;
      if (!quiet && pct / 10 != last_progress / 10) {
        last_progress = pct;
        std::fprintf(stderr, "uni_phone_sim: %" PRIu64 " frames sent (%d %% of the recording)\n", sent, pct);
      }
      return true;
    });
    if (!s) std::fprintf(stderr, "uni_phone_sim: %s: %s\n", file.c_str(), s.describe().c_str());
  } while (loop && !g_stop && !(frames_limit > 0 && sent >= static_cast<uint64_t>(frames_limit)));
  sim.close();
  std::fprintf(stderr, "uni_phone_sim: done: %" PRIu64 " frames sent, %" PRIu64 " skipped (not connected / overdue), %" PRIu64
               " reconnect attempts, %" PRIu64 " pings answered\n",
               sent, skipped, sim.connectFailures(), client.pingsAnswered());
  return cli::kOk;
}
