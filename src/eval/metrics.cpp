#include "uni_nav/eval/metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>
#include <stdexcept>

namespace uni_nav {
namespace eval {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

uint64_t fnv1a(const std::string& s, uint64_t h = 1469598103934665603ull) {
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

uint64_t mix(uint64_t a, uint64_t b) {
  // splitmix64 of the combination
  uint64_t z = a ^ (b + 0x9E3779B97F4A7C15ull + (a << 6) + (a >> 2));
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// A uniform integer in [lo, hi] from a 64-bit engine, independent of the standard library's distributions (which
// are implementation-defined): rejection sampling.
int uniformInt(std::mt19937_64& rng, int lo, int hi) {
  const uint64_t range = static_cast<uint64_t>(hi - lo) + 1;
  const uint64_t limit = std::numeric_limits<uint64_t>::max() - std::numeric_limits<uint64_t>::max() % range;
  uint64_t r;
  do {
    r = rng();
  } while (r >= limit);
  return lo + static_cast<int>(r % range);
}

double wrapPi(double a) {
  while (a > M_PI) a -= 2 * M_PI;
  while (a < -M_PI) a += 2 * M_PI;
  return a;
}

void checkSize(const Path& p, int horizon, const char* what) {
  if (static_cast<int>(p.size()) < horizon)
    throw std::invalid_argument(std::string(what) + " has " + std::to_string(p.size()) + " points, fewer than the " +
                                std::to_string(horizon) + " of the horizon");
}

}  // namespace

const char* toString(Metric m) {
  switch (m) {
    case Metric::kAde: return "ade";
    case Metric::kFde: return "fde";
    case Metric::kAdeShape: return "ade_shape";
    case Metric::kFdeShape: return "fde_shape";
    case Metric::kHeading: return "heading_deg";
  }
  return "?";
}

const char* toString(Category c) {
  switch (c) {
    case Category::kAll: return "all";
    case Category::kMoving: return "moving";
    case Category::kStationary: return "stationary";
  }
  return "?";
}

std::vector<std::string> WindowOptions::validate() const {
  std::vector<std::string> p;
  if (context_steps < 0) p.push_back("context steps must be >= 0");
  if (waypoint_spacing < 1) p.push_back("waypoint spacing must be >= 1 frame");
  if (horizon < 1) p.push_back("horizon must be >= 1");
  if (stride < 1) p.push_back("stride must be >= 1");
  if (!goal_current && (goal_min < 0 || goal_max < goal_min)) p.push_back("goal range must be 0 <= min <= max");
  if (!(stationary_path_m > 0.0)) p.push_back("stationary threshold must be > 0");
  if (max_windows_per_trajectory < 0) p.push_back("max windows per trajectory must be >= 0");
  return p;
}

std::vector<std::string> MetricOptions::validate() const {
  std::vector<std::string> p;
  if (horizon < 1) p.push_back("horizon must be >= 1");
  if (!(heading_min_m >= 0.0)) p.push_back("heading minimum displacement must be >= 0");
  if (bootstrap_samples < 0) p.push_back("bootstrap samples must be >= 0");
  if (!(confidence > 0.0 && confidence < 1.0)) p.push_back("confidence must be in (0, 1)");
  return p;
}

Point2 localPoint(const Trajectory& traj, int t, int i) {
  const double dx = traj.position[i][0] - traj.position[t][0];
  const double dy = traj.position[i][1] - traj.position[t][1];
  const double c = std::cos(traj.yaw[t]), s = std::sin(traj.yaw[t]);
  return {c * dx + s * dy, -s * dx + c * dy};
}

double pathLength(const Path& path) {
  double len = 0.0, px = 0.0, py = 0.0;
  for (const Point2& p : path) {
    len += std::hypot(p.x - px, p.y - py);
    px = p.x;
    py = p.y;
  }
  return len;
}

std::vector<Window> selectWindows(const DatasetSplit& split, const WindowOptions& o) {
  const std::vector<std::string> problems = o.validate();
  if (!problems.empty()) {
    std::string all = "invalid window options:";
    for (const auto& p : problems) all += " " + p + ";";
    throw std::invalid_argument(all);
  }
  const int s = o.waypoint_spacing;
  const int gmin = o.goal_current ? 0 : o.goal_min;
  std::vector<Window> out;
  for (size_t ti = 0; ti < split.trajectories.size(); ++ti) {
    const Trajectory& tr = split.trajectories[ti];
    const int n = tr.frames();
    const int begin = o.context_steps * s;
    const int last = n - 1 - std::max(o.horizon, gmin) * s;  // inclusive
    std::vector<int> ts;
    for (int t = begin; t <= last; t += o.stride) ts.push_back(t);
    if (o.max_windows_per_trajectory > 0 && static_cast<int>(ts.size()) > o.max_windows_per_trajectory) {
      std::vector<int> sub;
      const int m = o.max_windows_per_trajectory;
      for (int k = 0; k < m; ++k)
        sub.push_back(ts[static_cast<size_t>(std::llround(k * (ts.size() - 1) / std::max(1.0, m - 1.0)))]);
      sub.erase(std::unique(sub.begin(), sub.end()), sub.end());
      ts = sub;
    }
    for (int t : ts) {
      Window w;
      w.traj = static_cast<int>(ti);
      w.t = t;
      for (int k = 1; k <= o.horizon; ++k) w.truth.push_back(localPoint(tr, t, t + k * s));
      for (int k = o.context_steps; k >= 0; --k) w.past.push_back(localPoint(tr, t, t - k * s));
      w.path_m = pathLength(w.truth);
      w.stationary = w.path_m < o.stationary_path_m;
      if (o.goal_current) {
        w.goal_offset = 0;
      } else {
        std::mt19937_64 rng(mix(mix(o.seed, fnv1a(split.name + "/" + tr.name)), static_cast<uint64_t>(t)));
        const int hi = std::min(o.goal_max, (n - 1 - t) / s);
        w.goal_offset = uniformInt(rng, gmin, std::max(gmin, hi));
      }
      w.goal_t = t + w.goal_offset * s;
      out.push_back(std::move(w));
    }
  }
  return out;
}

double ade(const Path& p, const Path& t, int h, double scale) {
  checkSize(p, h, "prediction");
  checkSize(t, h, "truth");
  double sum = 0.0;
  for (int k = 0; k < h; ++k) sum += std::hypot(scale * p[k].x - t[k].x, scale * p[k].y - t[k].y);
  return sum / h;
}

double fde(const Path& p, const Path& t, int h, double scale) {
  checkSize(p, h, "prediction");
  checkSize(t, h, "truth");
  return std::hypot(scale * p[h - 1].x - t[h - 1].x, scale * p[h - 1].y - t[h - 1].y);
}

double headingErrorDeg(const Path& p, const Path& t, int h, double min_m) {
  checkSize(p, h, "prediction");
  checkSize(t, h, "truth");
  const Point2& tp = t[h - 1];
  if (std::hypot(tp.x, tp.y) < min_m || std::hypot(tp.x, tp.y) == 0.0) return kNaN;
  const Point2& pp = p[h - 1];
  const double pd = std::hypot(pp.x, pp.y) < 1e-9 ? 0.0 : std::atan2(pp.y, pp.x);
  return std::fabs(wrapPi(pd - std::atan2(tp.y, tp.x))) * 180.0 / M_PI;
}

double fitScale(const std::vector<const Path*>& preds, const std::vector<const Path*>& truths, int h,
                bool nonnegative) {
  if (preds.size() != truths.size()) throw std::invalid_argument("fitScale: size mismatch");
  double num = 0.0, den = 0.0;
  for (size_t i = 0; i < preds.size(); ++i) {
    checkSize(*preds[i], h, "prediction");
    checkSize(*truths[i], h, "truth");
    for (int k = 0; k < h; ++k) {
      num += (*preds[i])[k].x * (*truths[i])[k].x + (*preds[i])[k].y * (*truths[i])[k].y;
      den += (*preds[i])[k].x * (*preds[i])[k].x + (*preds[i])[k].y * (*preds[i])[k].y;
    }
  }
  if (den < 1e-12) return 1.0;
  const double a = num / den;
  return nonnegative ? std::max(0.0, a) : a;
}

Path standStill(int h) { return Path(static_cast<size_t>(std::max(0, h))); }

Path constantVelocity(const Path& past, int steps, int h) {
  if (past.empty()) throw std::invalid_argument("constantVelocity: no past positions");
  const int n = static_cast<int>(past.size());
  if (n < 2) return standStill(h);
  steps = std::max(1, std::min(steps, n - 1));
  const Point2& a = past[n - 1 - steps];
  const Point2& b = past[n - 1];
  const double vx = (b.x - a.x) / steps, vy = (b.y - a.y) / steps;
  Path out;
  for (int k = 1; k <= h; ++k) out.push_back({b.x + k * vx, b.y + k * vy});
  return out;
}

Stat bootstrapMean(const std::vector<double>& values, int samples, double confidence, uint64_t seed) {
  std::vector<double> v;
  for (double x : values)
    if (std::isfinite(x)) v.push_back(x);
  Stat st;
  st.trajectories = static_cast<int>(v.size());
  if (v.empty()) {
    st.mean = st.lo = st.hi = kNaN;
    return st;
  }
  st.mean = std::accumulate(v.begin(), v.end(), 0.0) / v.size();
  if (samples <= 0 || v.size() < 2) {
    st.lo = st.hi = st.mean;
    return st;
  }
  std::mt19937_64 rng(seed);
  std::vector<double> means(static_cast<size_t>(samples));
  const int n = static_cast<int>(v.size());
  for (int b = 0; b < samples; ++b) {
    double sum = 0.0;
    for (int i = 0; i < n; ++i) sum += v[static_cast<size_t>(uniformInt(rng, 0, n - 1))];
    means[static_cast<size_t>(b)] = sum / n;
  }
  std::sort(means.begin(), means.end());
  const double alpha = (1.0 - confidence) / 2.0;
  auto q = [&](double p) {
    const double pos = p * (samples - 1);
    const size_t i = static_cast<size_t>(std::floor(pos));
    const double f = pos - i;
    return i + 1 < means.size() ? means[i] * (1 - f) + means[i + 1] * f : means.back();
  };
  st.lo = q(alpha);
  st.hi = q(1.0 - alpha);
  return st;
}

ModelScores scoreModel(const std::vector<Window>& windows, const std::vector<Path>& predictions, int trajectories,
                       const MetricOptions& o) {
  if (windows.size() != predictions.size())
    throw std::invalid_argument("scoreModel: " + std::to_string(predictions.size()) + " predictions for " +
                                std::to_string(windows.size()) + " windows");
  const int h = o.horizon;
  ModelScores out;
  out.trajectories.resize(static_cast<size_t>(std::max(0, trajectories)));
  // One scale per trajectory over all its windows.
  std::vector<std::vector<const Path*>> tp(out.trajectories.size()), tt(out.trajectories.size());
  for (size_t i = 0; i < windows.size(); ++i) {
    const int ti = windows[i].traj;
    if (ti < 0 || ti >= trajectories) throw std::invalid_argument("scoreModel: window of an unknown trajectory");
    tp[static_cast<size_t>(ti)].push_back(&predictions[i]);
    tt[static_cast<size_t>(ti)].push_back(&windows[i].truth);
  }
  for (size_t ti = 0; ti < out.trajectories.size(); ++ti)
    out.trajectories[ti].scale = fitScale(tp[ti], tt[ti], h, o.nonnegative_scale);
  // Window values, summed per trajectory and category.
  std::vector<std::array<std::array<double, kMetrics>, kCategories>> sums(out.trajectories.size());
  for (auto& s : sums)
    for (auto& c : s) c.fill(0.0);
  out.windows.resize(windows.size());
  for (size_t i = 0; i < windows.size(); ++i) {
    const Window& w = windows[i];
    const Path& p = predictions[i];
    TrajectoryScore& ts = out.trajectories[static_cast<size_t>(w.traj)];
    WindowScore& ws = out.windows[i];
    ws.value[static_cast<int>(Metric::kAde)] = ade(p, w.truth, h);
    ws.value[static_cast<int>(Metric::kFde)] = fde(p, w.truth, h);
    ws.value[static_cast<int>(Metric::kAdeShape)] = ade(p, w.truth, h, ts.scale);
    ws.value[static_cast<int>(Metric::kFdeShape)] = fde(p, w.truth, h, ts.scale);
    ws.value[static_cast<int>(Metric::kHeading)] = headingErrorDeg(p, w.truth, h, o.heading_min_m);
    for (int c : {static_cast<int>(Category::kAll),
                  static_cast<int>(w.stationary ? Category::kStationary : Category::kMoving)}) {
      ts.windows[c] += 1;
      for (int m = 0; m < kMetrics; ++m) {
        const double v = ws.value[m];
        if (m == static_cast<int>(Metric::kHeading)) {
          if (!std::isfinite(v)) continue;
          ts.heading_windows[c] += 1;
        }
        sums[static_cast<size_t>(w.traj)][c][m] += v;
      }
    }
  }
  for (size_t ti = 0; ti < out.trajectories.size(); ++ti) {
    TrajectoryScore& ts = out.trajectories[ti];
    for (int c = 0; c < kCategories; ++c)
      for (int m = 0; m < kMetrics; ++m) {
        const int n = m == static_cast<int>(Metric::kHeading) ? ts.heading_windows[c] : ts.windows[c];
        ts.mean[c][m] = n > 0 ? sums[ti][c][m] / n : kNaN;
      }
  }
  for (int c = 0; c < kCategories; ++c)
    for (int m = 0; m < kMetrics; ++m) {
      std::vector<double> v;
      int nw = 0;
      for (const TrajectoryScore& ts : out.trajectories) {
        v.push_back(ts.mean[c][m]);
        nw += m == static_cast<int>(Metric::kHeading) ? ts.heading_windows[c] : ts.windows[c];
      }
      out.stats[c][m] = bootstrapMean(v, o.bootstrap_samples, o.confidence, mix(o.seed, 100 * c + m));
      out.stats[c][m].windows = nw;
    }
  return out;
}

double wilcoxonSignedRank(const std::vector<double>& differences, double* w_plus) {
  std::vector<double> d;
  for (double x : differences)
    if (std::isfinite(x) && x != 0.0) d.push_back(x);
  if (w_plus) *w_plus = 0.0;
  const int n = static_cast<int>(d.size());
  if (n == 0) return 1.0;
  std::vector<int> order(static_cast<size_t>(n));
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) { return std::fabs(d[a]) < std::fabs(d[b]); });
  // Doubled ranks (integers even with ties averaged).
  std::vector<int> rank2(static_cast<size_t>(n));
  for (int i = 0; i < n;) {
    int j = i;
    while (j + 1 < n && std::fabs(d[order[j + 1]]) == std::fabs(d[order[i]])) ++j;
    const int r2 = (i + 1) + (j + 1);  // 2 * average of ranks i+1..j+1
    for (int k = i; k <= j; ++k) rank2[static_cast<size_t>(order[k])] = r2;
    i = j + 1;
  }
  int64_t wp2 = 0, total2 = 0;
  for (int i = 0; i < n; ++i) {
    total2 += rank2[static_cast<size_t>(i)];
    if (d[i] > 0) wp2 += rank2[static_cast<size_t>(i)];
  }
  if (w_plus) *w_plus = wp2 / 2.0;
  // Null distribution of the doubled W+: each rank positive with probability 1/2.
  std::vector<double> dist(static_cast<size_t>(total2 + 1), 0.0);
  dist[0] = 1.0;
  int64_t reach = 0;
  for (int i = 0; i < n; ++i) {
    const int r = rank2[static_cast<size_t>(i)];
    for (int64_t s = reach; s >= 0; --s)
      if (dist[static_cast<size_t>(s)] != 0.0) dist[static_cast<size_t>(s + r)] += dist[static_cast<size_t>(s)];
    reach += r;
    for (double& x : dist) x *= 0.5;
  }
  // Two-sided: the probability of a statistic at least as far from the centre as the observed one.
  const double centre2 = total2 / 2.0;
  const double dev = std::fabs(wp2 - centre2);
  double p = 0.0;
  for (int64_t s = 0; s <= total2; ++s)
    if (std::fabs(s - centre2) >= dev - 1e-9) p += dist[static_cast<size_t>(s)];
  return std::min(1.0, p);
}

PairedComparison comparePaired(const ModelScores& a, const ModelScores& b, Metric metric, Category category,
                               const MetricOptions& o) {
  if (a.trajectories.size() != b.trajectories.size())
    throw std::invalid_argument("comparePaired: the models were scored on different trajectories");
  PairedComparison r;
  r.metric = metric;
  r.category = category;
  const int c = static_cast<int>(category), m = static_cast<int>(metric);
  std::vector<double> diffs;
  double sa = 0.0, sb = 0.0;
  for (size_t i = 0; i < a.trajectories.size(); ++i) {
    const double va = a.trajectories[i].mean[c][m], vb = b.trajectories[i].mean[c][m];
    if (!std::isfinite(va) || !std::isfinite(vb)) continue;
    diffs.push_back(va - vb);
    sa += va;
    sb += vb;
    if (va < vb) ++r.a_lower;
    if (vb < va) ++r.b_lower;
  }
  r.trajectories = static_cast<int>(diffs.size());
  if (diffs.empty()) {
    r.mean_a = r.mean_b = r.mean_diff = r.lo = r.hi = kNaN;
    return r;
  }
  r.mean_a = sa / diffs.size();
  r.mean_b = sb / diffs.size();
  const Stat s = bootstrapMean(diffs, o.bootstrap_samples, o.confidence, mix(o.seed, 7000 + 10 * c + m));
  r.mean_diff = s.mean;
  r.lo = s.lo;
  r.hi = s.hi;
  r.p_value = wilcoxonSignedRank(diffs, &r.wilcoxon_w_plus);
  return r;
}

}  // namespace eval
}  // namespace uni_nav
