#include "uni_nav/eval/report.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <set>
#include <sstream>

namespace uni_nav {
namespace eval {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct Cell {
  std::string text;
  double value = kNaN;
  bool numeric = false;
  int decimals = 3;
  bool bold = false;
};

Cell txt(std::string s) {
  Cell c;
  c.text = std::move(s);
  return c;
}
Cell num(double v, int decimals = 3) {
  Cell c;
  c.value = v;
  c.numeric = true;
  c.decimals = decimals;
  return c;
}
Cell count(int n) {
  Cell c;
  c.value = n;
  c.numeric = true;
  c.decimals = 0;
  return c;
}

std::string fixed(double v, int decimals) {
  if (!std::isfinite(v)) return "-";
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", decimals, v);
  return b;
}

std::string csvQuote(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

struct Table {
  std::vector<std::string> header;
  std::vector<std::vector<Cell>> rows;

  std::string render(TableFormat f) const {
    std::ostringstream o;
    if (f == TableFormat::kMarkdown) {
      o << "|";
      for (const auto& h : header) o << " " << h << " |";
      o << "\n|";
      for (size_t i = 0; i < header.size(); ++i) {
        const bool numeric = !rows.empty() && i < rows[0].size() && (rows[0][i].numeric ||
                                                                      (!rows[0][i].text.empty() &&
                                                                       std::isdigit(static_cast<unsigned char>(rows[0][i].text[0]))));
        o << (numeric ? " ---: |" : " --- |");
      }
      o << "\n";
      for (const auto& r : rows) {
        o << "|";
        for (const Cell& c : r) {
          std::string s = c.numeric ? fixed(c.value, c.decimals) : c.text;
          if (c.bold && s != "-") s = "**" + s + "**";
          o << " " << s << " |";
        }
        o << "\n";
      }
    } else {
      for (size_t i = 0; i < header.size(); ++i) o << (i ? "," : "") << csvQuote(header[i]);
      o << "\n";
      for (const auto& r : rows) {
        for (size_t i = 0; i < r.size(); ++i) {
          const Cell& c = r[i];
          std::string s;
          if (c.numeric) {
            if (std::isfinite(c.value)) {
              char b[64];
              std::snprintf(b, sizeof b, c.decimals == 0 ? "%.0f" : "%.6g", c.value);
              s = b;
            }
          } else {
            s = c.text;
          }
          o << (i ? "," : "") << csvQuote(s);
        }
        o << "\n";
      }
    }
    return o.str();
  }
};

void boldMin(std::vector<Cell>& row, size_t from, size_t to) {
  double best = std::numeric_limits<double>::infinity();
  for (size_t i = from; i < to && i < row.size(); ++i)
    if (row[i].numeric && std::isfinite(row[i].value)) best = std::min(best, row[i].value);
  for (size_t i = from; i < to && i < row.size(); ++i)
    if (row[i].numeric && std::isfinite(row[i].value) && row[i].value <= best + 1e-12) row[i].bold = true;
}

void boldMinColumn(Table& t, size_t col, size_t row_from, size_t row_to) {
  double best = std::numeric_limits<double>::infinity();
  for (size_t r = row_from; r < row_to; ++r)
    if (t.rows[r][col].numeric && std::isfinite(t.rows[r][col].value)) best = std::min(best, t.rows[r][col].value);
  for (size_t r = row_from; r < row_to; ++r)
    if (t.rows[r][col].numeric && std::isfinite(t.rows[r][col].value) && t.rows[r][col].value <= best + 1e-12)
      t.rows[r][col].bold = true;
}

double statMean(const EvaluatedModel& m, size_t d, Metric metric, Category c) {
  if (d >= m.scores.size()) return kNaN;
  const Stat& s = m.scores[d].stat(metric, c);
  return s.valid() ? s.mean : kNaN;
}

template <typename T>
void pushUnique(std::vector<T>& v, const T& x) {
  if (std::find(v.begin(), v.end(), x) == v.end()) v.push_back(x);
}

std::string label(const std::vector<EvaluatedModel>& models, const std::string& key) {
  for (const auto& m : models)
    if (m.key == key) return m.label;
  return key;
}

const char* metricTitle(Metric m) {
  switch (m) {
    case Metric::kAde: return "ADE (m)";
    case Metric::kFde: return "FDE (m)";
    case Metric::kAdeShape: return "ADE_shape (m)";
    case Metric::kFdeShape: return "FDE_shape (m)";
    case Metric::kHeading: return "Heading error (deg)";
  }
  return "?";
}

}  // namespace

std::string tableComparison(const std::vector<EvaluatedDataset>& data, const std::vector<EvaluatedModel>& models,
                            size_t d, TableFormat f) {
  (void)data;
  std::vector<std::string> archs, variants;
  std::vector<const EvaluatedModel*> baselines;
  for (const auto& m : models) {
    if (m.baseline) {
      baselines.push_back(&m);
    } else {
      pushUnique(archs, m.architecture);
      pushUnique(variants, m.variant);
    }
  }
  Table t;
  t.header.push_back("Model");
  for (Metric metric : {Metric::kAde, Metric::kAdeShape}) {
    const std::string name = metric == Metric::kAde ? "ADE" : "ADE_shape";
    for (const auto& v : variants) t.header.push_back(name + " " + v);
    for (const auto* b : baselines) t.header.push_back(name + " " + b->label);
  }
  const size_t group = variants.size() + baselines.size();
  auto rowFor = [&](const std::string& arch) {
    std::vector<Cell> row{txt(arch.empty() ? "(baselines only)" : arch)};
    for (Metric metric : {Metric::kAde, Metric::kAdeShape}) {
      for (const auto& v : variants) {
        double val = kNaN;
        for (const auto& m : models)
          if (!m.baseline && m.architecture == arch && m.variant == v) val = statMean(m, d, metric, Category::kAll);
        row.push_back(num(val));
      }
      for (const auto* b : baselines) row.push_back(num(statMean(*b, d, metric, Category::kAll)));
    }
    boldMin(row, 1, 1 + group);
    boldMin(row, 1 + group, 1 + 2 * group);
    return row;
  };
  for (const auto& a : archs) t.rows.push_back(rowFor(a));
  if (archs.empty()) t.rows.push_back(rowFor(""));
  return t.render(f);
}

std::string tableCrossDataset(const std::vector<EvaluatedDataset>& data, const std::vector<EvaluatedModel>& models,
                              TableFormat f) {
  Table t;
  t.header = {"Corpus", "Model", "ADE (m)", "FDE (m)", "Dir. (deg)", "Trajectories", "Windows"};
  for (size_t d = 0; d < data.size(); ++d) {
    const size_t first = t.rows.size();
    for (const auto& m : models) {
      const Stat& s = m.scores[d].stat(Metric::kAde, Category::kAll);
      t.rows.push_back({txt(data[d].split.name), txt(m.label), num(statMean(m, d, Metric::kAde, Category::kAll)),
                        num(statMean(m, d, Metric::kFde, Category::kAll)),
                        num(statMean(m, d, Metric::kHeading, Category::kAll), 2), count(s.trajectories),
                        count(s.windows)});
    }
    for (size_t c = 2; c <= 4; ++c) boldMinColumn(t, c, first, t.rows.size());
  }
  return t.render(f);
}

std::string tableStationary(const std::vector<EvaluatedDataset>& data, const std::vector<EvaluatedModel>& models,
                            size_t d, TableFormat f) {
  int moving = 0, stationary = 0;
  for (const Window& w : data[d].windows) (w.stationary ? stationary : moving) += 1;
  Table t;
  t.header = {"Policy", "ADE Moving (m) (n=" + std::to_string(moving) + ")",
              "ADE Stationary (m) (n=" + std::to_string(stationary) + ")"};
  for (const auto& m : models)
    t.rows.push_back({txt(m.label), num(statMean(m, d, Metric::kAde, Category::kMoving)),
                      num(statMean(m, d, Metric::kAde, Category::kStationary))});
  for (size_t c = 1; c <= 2; ++c) boldMinColumn(t, c, 0, t.rows.size());
  return t.render(f);
}

std::string tableShape(const std::vector<EvaluatedDataset>& data, const std::vector<EvaluatedModel>& models,
                       size_t d, TableFormat f) {
  (void)data;
  Table t;
  t.header = {"Model", "ADE_shape (m)", "FDE_shape (m)", "Heading error (deg)"};
  for (const auto& m : models)
    t.rows.push_back({txt(m.label), num(statMean(m, d, Metric::kAdeShape, Category::kAll), 4),
                      num(statMean(m, d, Metric::kFdeShape, Category::kAll), 4),
                      num(statMean(m, d, Metric::kHeading, Category::kAll), 2)});
  for (size_t c = 1; c <= 3; ++c) boldMinColumn(t, c, 0, t.rows.size());
  return t.render(f);
}

std::string tableFull(const std::vector<EvaluatedDataset>& data, const std::vector<EvaluatedModel>& models,
                      TableFormat f) {
  Table t;
  t.header = {"Dataset", "Model", "Windows"};
  const std::vector<Metric> metrics = {Metric::kAde, Metric::kFde, Metric::kAdeShape, Metric::kFdeShape,
                                       Metric::kHeading};
  for (Metric m : metrics) {
    if (f == TableFormat::kMarkdown) {
      t.header.push_back(std::string(metricTitle(m)) + " [95% CI]");
    } else {
      t.header.push_back(toString(m));
      t.header.push_back(std::string(toString(m)) + "_lo");
      t.header.push_back(std::string(toString(m)) + "_hi");
    }
  }
  t.header.push_back("Trajectories");
  for (size_t d = 0; d < data.size(); ++d)
    for (const auto& model : models)
      for (Category c : {Category::kAll, Category::kMoving, Category::kStationary}) {
        const Stat& base = model.scores[d].stat(Metric::kAde, c);
        std::vector<Cell> row{txt(data[d].split.name),
                              txt(model.label + (c == Category::kAll ? "" : std::string(" (") + toString(c) + ")")),
                              count(base.windows)};
        for (Metric m : metrics) {
          const Stat& s = model.scores[d].stat(m, c);
          const int dec = m == Metric::kHeading ? 2 : 3;
          if (f == TableFormat::kMarkdown) {
            row.push_back(txt(s.valid() ? fixed(s.mean, dec) + " [" + fixed(s.lo, dec) + ", " + fixed(s.hi, dec) + "]"
                                        : "-"));
          } else {
            row.push_back(num(s.valid() ? s.mean : kNaN));
            row.push_back(num(s.valid() ? s.lo : kNaN));
            row.push_back(num(s.valid() ? s.hi : kNaN));
          }
        }
        row.push_back(count(base.trajectories));
        t.rows.push_back(row);
      }
  return t.render(f);
}

std::string tablePerOuting(const std::vector<EvaluatedDataset>& data, const std::vector<EvaluatedModel>& models,
                           size_t d, TableFormat f) {
  const auto& trajs = data[d].split.trajectories;
  std::vector<std::string> outings;
  for (const auto& tr : trajs) pushUnique(outings, tr.outing);
  Table t;
  t.header = {"Outing", "Trajectories", "Windows"};
  for (const auto& m : models) t.header.push_back("ADE " + m.label);
  for (const auto& o : outings) {
    int nt = 0, nw = 0;
    std::vector<Cell> row{txt(o)};
    for (size_t i = 0; i < trajs.size(); ++i)
      if (trajs[i].outing == o && !models.empty() && models[0].scores[d].trajectories[i].windows[0] > 0) {
        ++nt;
        nw += models[0].scores[d].trajectories[i].windows[0];
      }
    row.push_back(count(nt));
    row.push_back(count(nw));
    for (const auto& m : models) {
      double sum = 0.0;
      int n = 0;
      for (size_t i = 0; i < trajs.size(); ++i) {
        const double v = m.scores[d].trajectories[i].mean[0][static_cast<int>(Metric::kAde)];
        if (trajs[i].outing == o && std::isfinite(v)) {
          sum += v;
          ++n;
        }
      }
      row.push_back(num(n ? sum / n : kNaN));
    }
    boldMin(row, 3, row.size());
    t.rows.push_back(row);
  }
  return t.render(f);
}

std::string tablePaired(const std::vector<EvaluatedDataset>& data, const std::vector<EvaluatedModel>& models,
                        const std::vector<NamedComparison>& comparisons, TableFormat f) {
  Table t;
  t.header = {"Dataset", "A", "B", "Metric", "Windows", "Trajectories", "Mean A", "Mean B", "A - B", "A - B lo",
              "A - B hi", "A lower", "B lower", "Wilcoxon p"};
  for (const auto& c : comparisons) {
    const PairedComparison& r = c.result;
    const int dec = r.metric == Metric::kHeading ? 2 : 3;
    t.rows.push_back({txt(data[c.dataset].split.name), txt(label(models, c.a)), txt(label(models, c.b)),
                      txt(std::string(toString(r.metric)) + " (" + toString(r.category) + ")"),
                      count(0), count(r.trajectories), num(r.mean_a, dec), num(r.mean_b, dec),
                      num(r.mean_diff, dec), num(r.lo, dec), num(r.hi, dec), count(r.a_lower), count(r.b_lower),
                      num(r.p_value, 4)});
    int nw = 0;
    for (const Window& w : data[c.dataset].windows)
      if (r.category == Category::kAll || (r.category == Category::kStationary) == w.stationary) ++nw;
    t.rows.back()[4] = count(nw);
  }
  return t.render(f);
}

namespace {

nlohmann::json statJson(const Stat& s) {
  nlohmann::json j;
  auto val = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
  j["mean"] = s.valid() ? val(s.mean) : nlohmann::json(nullptr);
  j["ci95"] = s.valid() ? nlohmann::json::array({val(s.lo), val(s.hi)}) : nlohmann::json(nullptr);
  j["trajectories"] = s.trajectories;
  j["windows"] = s.windows;
  return j;
}

nlohmann::json finite(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

}  // namespace

std::string reportJson(const std::vector<EvaluatedDataset>& data, const std::vector<EvaluatedModel>& models,
                       const std::vector<NamedComparison>& comparisons, const std::string& options_json) {
  nlohmann::json j;
  j["format"] = "uni_eval_policy report 1";
  try {
    j["options"] = nlohmann::json::parse(options_json);
  } catch (const std::exception&) {
    j["options"] = options_json;
  }
  j["datasets"] = nlohmann::json::array();
  for (const auto& d : data) {
    int st = 0;
    for (const Window& w : d.windows) st += w.stationary;
    nlohmann::json dj = {{"name", d.split.name},
                         {"folder", d.split.folder},
                         {"split", d.split.split},
                         {"split_file", d.split.split_file},
                         {"metric_waypoint_spacing", d.split.metric_waypoint_spacing},
                         {"trajectories", d.split.trajectories.size()},
                         {"frames", d.split.frames()},
                         {"windows", d.windows.size()},
                         {"stationary_windows", st},
                         {"stationary_share", d.windows.empty() ? 0.0 : static_cast<double>(st) / d.windows.size()}};
    j["datasets"].push_back(dj);
  }
  j["models"] = nlohmann::json::array();
  for (const auto& m : models) {
    nlohmann::json mj = {{"key", m.key},           {"label", m.label},     {"architecture", m.architecture},
                         {"variant", m.variant},   {"file", m.file},       {"baseline", m.baseline},
                         {"inference_seconds", m.seconds}};
    mj["datasets"] = nlohmann::json::array();
    for (size_t d = 0; d < data.size(); ++d) {
      nlohmann::json dj;
      dj["dataset"] = data[d].split.name;
      for (Category c : {Category::kAll, Category::kMoving, Category::kStationary})
        for (int k = 0; k < kMetrics; ++k)
          dj[toString(c)][toString(static_cast<Metric>(k))] = statJson(m.scores[d].stats[static_cast<int>(c)][k]);
      dj["per_trajectory"] = nlohmann::json::array();
      const auto& trajs = data[d].split.trajectories;
      for (size_t i = 0; i < trajs.size(); ++i) {
        const TrajectoryScore& ts = m.scores[d].trajectories[i];
        nlohmann::json tj = {{"name", trajs[i].name}, {"outing", trajs[i].outing}, {"scale", finite(ts.scale)}};
        for (Category c : {Category::kAll, Category::kMoving, Category::kStationary}) {
          const int ci = static_cast<int>(c);
          tj[toString(c)]["windows"] = ts.windows[ci];
          for (int k = 0; k < kMetrics; ++k) tj[toString(c)][toString(static_cast<Metric>(k))] = finite(ts.mean[ci][k]);
        }
        dj["per_trajectory"].push_back(tj);
      }
      mj["datasets"].push_back(dj);
    }
    j["models"].push_back(mj);
  }
  j["comparisons"] = nlohmann::json::array();
  for (const auto& c : comparisons) {
    const PairedComparison& r = c.result;
    j["comparisons"].push_back({{"dataset", data[c.dataset].split.name},
                                {"a", c.a},
                                {"b", c.b},
                                {"metric", toString(r.metric)},
                                {"category", toString(r.category)},
                                {"trajectories", r.trajectories},
                                {"mean_a", finite(r.mean_a)},
                                {"mean_b", finite(r.mean_b)},
                                {"mean_diff", finite(r.mean_diff)},
                                {"ci95", {finite(r.lo), finite(r.hi)}},
                                {"a_lower", r.a_lower},
                                {"b_lower", r.b_lower},
                                {"wilcoxon_w_plus", r.wilcoxon_w_plus},
                                {"wilcoxon_p", r.p_value}});
  }
  return j.dump(2);
}

// ---------------------------------------------------------------------------------------------------------------------
// Plots
// ---------------------------------------------------------------------------------------------------------------------

namespace {

const std::vector<cv::Scalar>& palette() {  // BGR
  static const std::vector<cv::Scalar> p = {{180, 119, 31}, {14, 127, 255}, {44, 160, 44}, {40, 39, 214},
                                            {189, 103, 148}, {75, 86, 140}, {194, 119, 227}, {34, 189, 188}};
  return p;
}

void dashedLine(cv::Mat& img, cv::Point2d a, cv::Point2d b, const cv::Scalar& c, int thickness) {
  const double len = std::hypot(b.x - a.x, b.y - a.y);
  const int n = std::max(1, static_cast<int>(len / 6.0));
  for (int i = 0; i < n; i += 2) {
    const double t0 = static_cast<double>(i) / n, t1 = std::min(1.0, static_cast<double>(i + 1) / n);
    cv::line(img, a + (b - a) * t0, a + (b - a) * t1, c, thickness, cv::LINE_AA);
  }
}

void putLabel(cv::Mat& img, const std::string& s, cv::Point p, double scale = 0.45, cv::Scalar c = {0, 0, 0},
              int thickness = 1) {
  cv::putText(img, s, p, cv::FONT_HERSHEY_SIMPLEX, scale, c, thickness, cv::LINE_AA);
}

cv::Mat thumbnail(const cv::Mat& rgb, int width) {
  if (rgb.empty()) return cv::Mat(width * 3 / 4, width, CV_8UC3, cv::Scalar(200, 200, 200));
  cv::Mat bgr, out;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  const int h = std::max(1, static_cast<int>(std::lround(static_cast<double>(rgb.rows) * width / rgb.cols)));
  cv::resize(bgr, out, cv::Size(width, h), 0, 0, cv::INTER_AREA);
  return out;
}

}  // namespace

cv::Mat plotWindow(const cv::Mat& current_rgb, const cv::Mat& goal_rgb, const Path& past, const Path& truth,
                   const std::vector<PlotSeries>& series, const std::string& title) {
  const int W = 1000, H = 560, thumb = 300, left = 20 + thumb + 60;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  putLabel(img, title, {20, 26}, 0.55, {0, 0, 0}, 1);
  const cv::Mat cur = thumbnail(current_rgb, thumb), goal = thumbnail(goal_rgb, thumb);
  int y = 50;
  putLabel(img, "current frame", {20, y - 6});
  cur.copyTo(img(cv::Rect(20, y, cur.cols, std::min(cur.rows, H - y - 5))));
  y += cur.rows + 30;
  if (y + goal.rows < H) {
    putLabel(img, "goal frame", {20, y - 6});
    goal.copyTo(img(cv::Rect(20, y, goal.cols, goal.rows)));
  }
  // Plot area: x forward (up), y left (to the left), equal scale.
  const cv::Rect area(left, 50, W - left - 220, H - 90);
  double fmin = 0.0, fmax = 0.5, lmax = 0.5;
  auto extend = [&](const Path& p) {
    for (const Point2& q : p) {
      fmin = std::min(fmin, q.x);
      fmax = std::max(fmax, q.x);
      lmax = std::max(lmax, std::fabs(q.y));
    }
  };
  extend(past);
  extend(truth);
  for (const auto& s : series) extend(s.path);
  const double span_f = (fmax - fmin) * 1.15 + 0.2, span_l = 2 * lmax * 1.15 + 0.2;
  const double scale = std::min(area.height / span_f, area.width / span_l);
  const cv::Point2d origin(area.x + area.width / 2.0, area.y + area.height - (0.1 - fmin * 1.07) * scale -
                                                           (area.height - span_f * scale) / 2.0);
  auto px = [&](const Point2& p) { return cv::Point2d(origin.x - p.y * scale, origin.y - p.x * scale); };
  cv::rectangle(img, area, cv::Scalar(0, 0, 0), 1);
  // grid every 0.5 m (1 m when large)
  const double step = span_f > 6 ? 1.0 : 0.5;
  for (double g = std::floor(fmin / step) * step; g <= fmax + step; g += step) {
    const double yy = origin.y - g * scale;
    if (yy < area.y || yy > area.y + area.height) continue;
    cv::line(img, {area.x, static_cast<int>(yy)}, {area.x + area.width, static_cast<int>(yy)},
             cv::Scalar(225, 225, 225), 1);
    putLabel(img, fixed(g, 1), {area.x - 34, static_cast<int>(yy) + 4}, 0.38, {90, 90, 90});
  }
  for (double g = -std::ceil(lmax / step) * step; g <= lmax + step; g += step) {
    const double xx = origin.x - g * scale;
    if (xx < area.x || xx > area.x + area.width) continue;
    cv::line(img, {static_cast<int>(xx), area.y}, {static_cast<int>(xx), area.y + area.height},
             cv::Scalar(235, 235, 235), 1);
  }
  putLabel(img, "x forward (m)", {area.x + 4, area.y + 14}, 0.4, {90, 90, 90});
  putLabel(img, "y left (m) <-", {area.x + 4, area.y + area.height - 6}, 0.4, {90, 90, 90});
  // past (grey), truth (black), series
  auto polyline = [&](const Path& p, bool from_origin, const cv::Scalar& c, int th, bool dashed) {
    Path pts = p;
    if (from_origin) pts.insert(pts.begin(), Point2{});
    for (size_t i = 1; i < pts.size(); ++i) {
      if (dashed) dashedLine(img, px(pts[i - 1]), px(pts[i]), c, th);
      else cv::line(img, px(pts[i - 1]), px(pts[i]), c, th, cv::LINE_AA);
    }
    for (size_t i = from_origin ? 1 : 0; i < pts.size(); ++i) cv::circle(img, px(pts[i]), th + 2, c, -1, cv::LINE_AA);
  };
  polyline(past, false, cv::Scalar(160, 160, 160), 1, false);
  polyline(truth, true, cv::Scalar(0, 0, 0), 3, false);
  int ly = area.y + 10;
  const int lx = area.x + area.width + 12;
  putLabel(img, "truth", {lx + 28, ly + 4});
  cv::line(img, {lx, ly}, {lx + 22, ly}, cv::Scalar(0, 0, 0), 3);
  ly += 20;
  putLabel(img, "past", {lx + 28, ly + 4});
  cv::line(img, {lx, ly}, {lx + 22, ly}, cv::Scalar(160, 160, 160), 1);
  ly += 20;
  for (size_t i = 0; i < series.size(); ++i) {
    const cv::Scalar c = series[i].baseline ? cv::Scalar(120, 120, 120) + palette()[i % palette().size()] * 0.3
                                            : palette()[i % palette().size()];
    polyline(series[i].path, true, c, 2, series[i].baseline);
    if (series[i].baseline) dashedLine(img, cv::Point2d(lx, ly), cv::Point2d(lx + 22.0, ly), c, 2);
    else cv::line(img, {lx, ly}, {lx + 22, ly}, c, 2);
    putLabel(img, series[i].label, {lx + 28, ly + 4}, 0.4);
    ly += 20;
  }
  cv::circle(img, px(Point2{}), 5, cv::Scalar(0, 0, 200), -1, cv::LINE_AA);
  return img;
}

cv::Mat plotSummary(const std::vector<EvaluatedModel>& models, size_t d, Metric metric, const std::string& title) {
  const int n = static_cast<int>(models.size());
  const int bar = 24, group = 96, left = 70, top = 50, ph = 300;
  const int W = std::max(520, left + n * group + 40), H = top + ph + 80;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  putLabel(img, title, {20, 26}, 0.55);
  double vmax = 0.0;
  for (const auto& m : models)
    for (Category c : {Category::kMoving, Category::kStationary}) {
      const double v = statMean(m, d, metric, c);
      const Stat& s = m.scores[d].stat(metric, c);
      if (std::isfinite(v)) vmax = std::max(vmax, std::max(v, s.hi));
    }
  if (!(vmax > 0)) vmax = 1.0;
  vmax *= 1.1;
  auto yOf = [&](double v) { return top + ph - static_cast<int>(v / vmax * ph); };
  cv::line(img, {left, top}, {left, top + ph}, cv::Scalar(0, 0, 0));
  cv::line(img, {left, top + ph}, {W - 20, top + ph}, cv::Scalar(0, 0, 0));
  for (int i = 0; i <= 5; ++i) {
    const double v = vmax * i / 5;
    cv::line(img, {left - 4, yOf(v)}, {W - 20, yOf(v)}, cv::Scalar(230, 230, 230));
    putLabel(img, fixed(v, 2), {8, yOf(v) + 4}, 0.4);
  }
  const cv::Scalar cm(180, 119, 31), cs(14, 127, 255);
  for (int i = 0; i < n; ++i) {
    const int x = left + 20 + i * group;
    int k = 0;
    for (Category c : {Category::kMoving, Category::kStationary}) {
      const double v = statMean(models[i], d, metric, c);
      const Stat& s = models[i].scores[d].stat(metric, c);
      const int bx = x + k * bar;
      if (std::isfinite(v)) {
        cv::rectangle(img, {bx, yOf(v)}, {bx + bar - 2, top + ph}, k == 0 ? cm : cs, -1);
        if (std::isfinite(s.lo) && std::isfinite(s.hi)) {
          const int cx = bx + bar / 2 - 1;
          cv::line(img, {cx, yOf(s.lo)}, {cx, yOf(s.hi)}, cv::Scalar(0, 0, 0), 1);
          cv::line(img, {cx - 4, yOf(s.lo)}, {cx + 4, yOf(s.lo)}, cv::Scalar(0, 0, 0), 1);
          cv::line(img, {cx - 4, yOf(s.hi)}, {cx + 4, yOf(s.hi)}, cv::Scalar(0, 0, 0), 1);
        }
      }
      ++k;
    }
    // label, word-wrapped to the group's width under the bars
    std::istringstream words(models[i].label);
    std::string w, line;
    int ly = top + ph + 18, baseline = 0;
    while (words >> w) {
      const std::string longer = line.empty() ? w : line + " " + w;
      if (!line.empty() && cv::getTextSize(longer, cv::FONT_HERSHEY_SIMPLEX, 0.38, 1, &baseline).width > group - 12) {
        putLabel(img, line, {x - 6, ly}, 0.38);
        ly += 14;
        line = w;
      } else {
        line = longer;
      }
    }
    if (!line.empty()) putLabel(img, line, {x - 6, ly}, 0.38);
  }
  cv::rectangle(img, {W - 190, 36}, {W - 176, 48}, cm, -1);
  putLabel(img, "moving", {W - 170, 47}, 0.4);
  cv::rectangle(img, {W - 110, 36}, {W - 96, 48}, cs, -1);
  putLabel(img, "stationary", {W - 90, 47}, 0.4);
  putLabel(img, metricTitle(metric) + std::string(", 95% CI over trajectories"), {left, top - 8}, 0.42);
  return img;
}

}  // namespace eval
}  // namespace uni_nav
