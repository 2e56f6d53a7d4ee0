#include "uni_nav/trajectory/evaluation.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <set>

namespace uni_nav {
namespace trajectory {

using json = nlohmann::ordered_json;

std::vector<std::string> EvalOptions::validate() const {
  std::vector<std::string> p;
  if (!(max_dt_s > 0.0 && max_dt_s <= 1.0)) p.push_back("max_dt must be in (0, 1] s");
  if (!(window_s > 0.0) || !std::isfinite(window_s)) p.push_back("window must be positive");
  if (!(stride_s >= 0.0) || !std::isfinite(stride_s)) p.push_back("stride must be >= 0");
  if (!(rate_hz > 0.0) || !std::isfinite(rate_hz)) p.push_back("rate must be positive");
  if (!(min_coverage > 0.0 && min_coverage <= 1.0)) p.push_back("min coverage must be in (0, 1]");
  if (!(min_motion_m >= 0.0)) p.push_back("min motion must be >= 0");
  return p;
}

std::vector<Association> associate(const std::vector<StampedPose>& est, const std::vector<StampedPose>& gt, double max_dt) {
  std::vector<Association> cand;
  for (size_t i = 0; i < est.size(); ++i) {
    const double t = est[i].seconds();
    auto lo = std::lower_bound(gt.begin(), gt.end(), t - max_dt, [](const StampedPose& p, double v) { return p.seconds() < v; });
    for (auto it = lo; it != gt.end() && it->seconds() < t + max_dt; ++it) {
      const double dt = std::fabs(it->seconds() - t);
      if (dt < max_dt) cand.push_back(Association{i, static_cast<size_t>(it - gt.begin()), dt});
    }
  }
  std::stable_sort(cand.begin(), cand.end(), [](const Association& a, const Association& b) { return a.dt < b.dt; });
  std::vector<char> used_e(est.size(), 0), used_g(gt.size(), 0);
  std::vector<Association> out;
  for (const Association& a : cand) {
    if (used_e[a.est] || used_g[a.gt]) continue;
    used_e[a.est] = used_g[a.gt] = 1;
    out.push_back(a);
  }
  std::sort(out.begin(), out.end(), [](const Association& a, const Association& b) { return a.est < b.est; });
  return out;
}

std::vector<EvalInterval> sceneIntervals(const json& scene) {
  std::vector<EvalInterval> v;
  auto add = [&](const std::string& kind, const json& e) {
    if (e.is_object() && e.contains("t_start") && e.contains("t_end") && e["t_start"].is_number())
      v.push_back(EvalInterval{kind, e["t_start"].get<double>(), e["t_end"].get<double>()});
  };
  if (scene.contains("vio")) {
    const json& vio = scene["vio"];
    if (vio.contains("failure") && vio["failure"].value("kind", std::string("none")) != "none")
      add("vio_failure", vio["failure"]);
    if (vio.contains("failures") && vio["failures"].is_array())
      for (const auto& f : vio["failures"]) add("vio_failure", f);
  }
  for (const char* k : {"occlusions", "carries"}) {
    if (scene.contains(k) && scene[k].is_array())
      for (const auto& e : scene[k]) add(std::string(k) == "occlusions" ? "occluded" : "carried", e);
  }
  return v;
}

bool alignTrajectory(const std::vector<StampedPose>& est, const std::vector<StampedPose>& gt,
                     const std::vector<Association>& pairs, bool with_scale, Sim3* out) {
  if (pairs.size() < 3) return false;
  Eigen::Matrix3Xd s(3, pairs.size()), d(3, pairs.size());
  for (size_t k = 0; k < pairs.size(); ++k) {
    s.col(static_cast<Eigen::Index>(k)) = est[pairs[k].est].position;
    d.col(static_cast<Eigen::Index>(k)) = gt[pairs[k].gt].position;
  }
  return alignPoints(s, d, with_scale, out);
}

namespace {

EvalSummary summarize(const std::vector<const WindowScore*>& w, double coverage) {
  EvalSummary s;
  s.windows = static_cast<int>(w.size());
  std::vector<double> se, ate;
  for (const WindowScore* x : w) {
    if (!x->scored) continue;
    ++s.scored;
    ate.push_back(x->ate_m);
    if (x->has_scale) se.push_back(x->scale_error_pct);
  }
  s.with_scale = static_cast<int>(se.size());
  s.median_scale_error_pct = median(se);
  s.median_ate_m = median(ate);
  s.coverage = coverage;
  return s;
}

json summaryJson(const EvalSummary& s) {
  auto num = [](double v) { return std::isfinite(v) ? json(v) : json(nullptr); };
  return {{"windows", s.windows},
          {"scored", s.scored},
          {"with_scale", s.with_scale},
          {"median_scale_error_pct", num(s.median_scale_error_pct)},
          {"median_ate_m", num(s.median_ate_m)},
          {"coverage", s.coverage}};
}

}  // namespace

EvalResult evaluate(const std::vector<std::vector<StampedPose>>& estimates, const std::vector<StampedPose>& gt,
                    const EvalOptions& o, const std::vector<EvalInterval>& intervals) {
  EvalResult r;
  if (gt.size() < 2) return r;
  std::vector<std::vector<Association>> assoc;
  size_t total_pairs = 0;
  for (const auto& e : estimates) {
    assoc.push_back(associate(e, gt, o.max_dt_s));
    total_pairs += assoc.back().size();
  }
  const double t0 = gt.front().seconds(), t1 = gt.back().seconds();
  const double stride = o.stride_s > 0.0 ? o.stride_s : o.window_s;
  const int expected = std::max(1, static_cast<int>(std::lround(o.window_s * o.rate_hz)));
  for (double ws = t0; ws + o.window_s <= t1 + 1e-9; ws += stride) {
    WindowScore w;
    w.t_start = ws;
    w.t_end = ws + o.window_s;
    w.expected = expected;
    for (const EvalInterval& iv : intervals)
      if (iv.t_end > w.t_start && iv.t_start < w.t_end &&
          std::find(w.marks.begin(), w.marks.end(), iv.kind) == w.marks.end())
        w.marks.push_back(iv.kind);
    std::vector<Association> best;
    for (size_t k = 0; k < estimates.size(); ++k) {
      std::vector<Association> in;
      for (const Association& a : assoc[k])
        if (gt[a.gt].seconds() >= w.t_start && gt[a.gt].seconds() < w.t_end) in.push_back(a);
      if (in.size() > best.size()) {
        best = in;
        w.estimate = static_cast<int>(k);
      }
    }
    w.associated = static_cast<int>(best.size());
    // The truth's motion in the window (its own samples).
    const StampedPose* prev = nullptr;
    for (const StampedPose& g : gt) {
      if (g.seconds() < w.t_start || g.seconds() >= w.t_end) continue;
      if (prev) w.gt_motion_m += (g.position - prev->position).norm();
      prev = &g;
    }
    w.scored = w.associated >= 3 && w.associated >= o.min_coverage * expected;
    if (w.scored) {
      const auto& est = estimates[static_cast<size_t>(w.estimate)];
      Sim3 T;
      if (alignTrajectory(est, gt, best, false, &T)) {
        double sq = 0.0;
        for (const Association& a : best) sq += (gt[a.gt].position - T.apply(est[a.est].position)).squaredNorm();
        w.ate_m = std::sqrt(sq / static_cast<double>(best.size()));
      } else {
        w.scored = false;
      }
      Sim3 S;
      if (w.scored && w.gt_motion_m >= o.min_motion_m && alignTrajectory(est, gt, best, true, &S)) {
        w.has_scale = true;
        w.scale = 1.0 / S.s;
        w.scale_error_pct = std::fabs(w.scale - 1.0) * 100.0;
      }
    }
    r.windows.push_back(w);
  }
  const double span_expected = std::max(1.0, (t1 - t0) * o.rate_hz);
  std::vector<const WindowScore*> all, clean;
  for (const WindowScore& w : r.windows) {
    all.push_back(&w);
    if (w.marks.empty()) clean.push_back(&w);
  }
  r.all = summarize(all, std::min(1.0, static_cast<double>(total_pairs) / span_expected));
  if (!intervals.empty()) {
    r.subsets.emplace_back("clean", summarize(clean, 0.0));
    std::set<std::string> kinds;
    for (const EvalInterval& iv : intervals) kinds.insert(iv.kind);
    for (const std::string& k : kinds) {
      std::vector<const WindowScore*> sub;
      for (const WindowScore& w : r.windows)
        if (std::find(w.marks.begin(), w.marks.end(), k) != w.marks.end()) sub.push_back(&w);
      r.subsets.emplace_back(k, summarize(sub, 0.0));
    }
  }
  return r;
}

json EvalResult::toJson(const std::vector<std::string>& names) const {
  json j;
  j["summary"] = summaryJson(all);
  json subs = json::object();
  for (const auto& s : subsets) subs[s.first] = summaryJson(s.second);
  j["subsets"] = subs;
  json ws = json::array();
  for (const WindowScore& w : windows) {
    json x;
    x["t_start"] = w.t_start;
    x["t_end"] = w.t_end;
    x["expected"] = w.expected;
    x["associated"] = w.associated;
    x["estimate"] = w.estimate >= 0 && static_cast<size_t>(w.estimate) < names.size() ? json(names[w.estimate]) : json(nullptr);
    x["scored"] = w.scored;
    x["ate_m"] = w.scored ? json(w.ate_m) : json(nullptr);
    x["scale"] = w.has_scale ? json(w.scale) : json(nullptr);
    x["scale_error_pct"] = w.has_scale ? json(w.scale_error_pct) : json(nullptr);
    x["gt_motion_m"] = w.gt_motion_m;
    x["marks"] = w.marks;
    ws.push_back(x);
  }
  j["windows"] = ws;
  return j;
}

std::string tableMarkdown(const std::vector<TableRow>& rows) {
  std::string m = "| Dataset | Method | Windows scored | Scale err. (%) | Metric ATE (m) |\n";
  m += "| --- | --- | ---: | ---: | ---: |\n";
  char buf[256];
  for (const TableRow& r : rows) {
    const std::string se = std::isfinite(r.summary.median_scale_error_pct)
                               ? (std::snprintf(buf, sizeof(buf), "%.2f", r.summary.median_scale_error_pct), buf)
                               : "-";
    const std::string ate = std::isfinite(r.summary.median_ate_m)
                                ? (std::snprintf(buf, sizeof(buf), "%.4f", r.summary.median_ate_m), buf)
                                : "-";
    std::snprintf(buf, sizeof(buf), "| %s | %s | %d/%d | ", r.dataset.c_str(), r.method.c_str(), r.summary.scored,
                  r.summary.windows);
    m += buf + se + " | " + ate + " |\n";
  }
  return m;
}

std::string tableCsv(const std::vector<TableRow>& rows) {
  std::string c = "dataset,method,windows_scored,windows,scale_error_pct,metric_ate_m,coverage\n";
  char buf[512];
  for (const TableRow& r : rows) {
    std::snprintf(buf, sizeof(buf), "%s,%s,%d,%d,%.6g,%.6g,%.6g\n", r.dataset.c_str(), r.method.c_str(), r.summary.scored,
                  r.summary.windows, r.summary.median_scale_error_pct, r.summary.median_ate_m, r.summary.coverage);
    c += buf;
  }
  return c;
}

bool plotTopView(const std::string& path, const std::vector<std::vector<StampedPose>>& estimates,
                 const std::vector<std::string>& names, const std::vector<StampedPose>& gt, double max_dt,
                 const std::string& title) {
  const int W = 1200, H = 900, margin = 60;
  std::vector<std::vector<Eigen::Vector2d>> tracks;
  for (const auto& e : estimates) {
    std::vector<Eigen::Vector2d> t;
    Sim3 T;
    const auto pairs = associate(e, gt, max_dt);
    if (alignTrajectory(e, gt, pairs, false, &T)) {
      for (const StampedPose& p : e) t.push_back(T.apply(p.position).head<2>());
    }
    tracks.push_back(t);
  }
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  auto grow = [&](const Eigen::Vector2d& p) {
    x0 = std::min(x0, p.x());
    x1 = std::max(x1, p.x());
    y0 = std::min(y0, p.y());
    y1 = std::max(y1, p.y());
  };
  for (const StampedPose& g : gt) grow(g.position.head<2>());
  for (const auto& t : tracks)
    for (const auto& p : t) grow(p);
  if (!(x1 >= x0)) return false;
  const double span = std::max({x1 - x0, (y1 - y0) * (W - 2.0 * margin) / (H - 2.0 * margin), 1.0});
  const double s = (W - 2.0 * margin) / span;
  const double cx = 0.5 * (x0 + x1), cy = 0.5 * (y0 + y1);
  auto px = [&](const Eigen::Vector2d& p) {
    return cv::Point(static_cast<int>(std::lround(W / 2.0 + (p.x() - cx) * s)),
                     static_cast<int>(std::lround(H / 2.0 - (p.y() - cy) * s)));
  };
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  for (size_t i = 1; i < gt.size(); ++i) {
    if (gt[i].seconds() - gt[i - 1].seconds() > 1.0) continue;
    cv::line(img, px(gt[i - 1].position.head<2>()), px(gt[i].position.head<2>()), cv::Scalar(150, 150, 150), 5, cv::LINE_AA);
  }
  const cv::Scalar colours[] = {{200, 90, 30}, {40, 40, 210}, {40, 160, 40}, {170, 50, 170}, {20, 150, 200},
                                {120, 120, 0}, {0, 90, 160}, {90, 0, 120}};
  for (size_t k = 0; k < tracks.size(); ++k) {
    const cv::Scalar c = colours[k % 8];
    for (size_t i = 1; i < tracks[k].size(); ++i)
      cv::line(img, px(tracks[k][i - 1]), px(tracks[k][i]), c, 2, cv::LINE_AA);
  }
  cv::putText(img, title, cv::Point(margin, 35), cv::FONT_HERSHEY_SIMPLEX, 0.8, cv::Scalar(0, 0, 0), 2, cv::LINE_AA);
  int ly = 70;
  cv::line(img, cv::Point(W - 330, ly - 6), cv::Point(W - 290, ly - 6), cv::Scalar(150, 150, 150), 5);
  cv::putText(img, "ground truth", cv::Point(W - 280, ly), cv::FONT_HERSHEY_SIMPLEX, 0.55, cv::Scalar(0, 0, 0), 1,
              cv::LINE_AA);
  for (size_t k = 0; k < tracks.size() && k < 20; ++k) {
    ly += 24;
    cv::line(img, cv::Point(W - 330, ly - 6), cv::Point(W - 290, ly - 6), colours[k % 8], 2);
    std::string n = k < names.size() ? names[k] : ("estimate " + std::to_string(k));
    if (n.size() > 34) n = "..." + n.substr(n.size() - 31);
    if (tracks[k].empty()) n += " (not aligned)";
    cv::putText(img, n, cv::Point(W - 280, ly), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  }
  // Scale bar: a round length near a fifth of the width.
  const double target = span / 5.0;
  const double p10 = std::pow(10.0, std::floor(std::log10(target)));
  double bar = p10;
  for (double m : {2.0, 5.0, 10.0})
    if (p10 * m <= target) bar = p10 * m;
  const int bx = margin, by = H - 30, bl = static_cast<int>(std::lround(bar * s));
  cv::line(img, cv::Point(bx, by), cv::Point(bx + bl, by), cv::Scalar(0, 0, 0), 3);
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%g m  (x right, y up: the truth's world from above)", bar);
  cv::putText(img, buf, cv::Point(bx, by - 10), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  const std::string partial = path + ".partial.png";
  if (!cv::imwrite(partial, img)) return false;
  return std::rename(partial.c_str(), path.c_str()) == 0;
}

}  // namespace trajectory
}  // namespace uni_nav
