#include "uni_nav/synth/scene.h"

#include <algorithm>
#include <cmath>

#include "uni_nav/synth/random.h"

namespace uni_nav {
namespace synth {

using json = nlohmann::ordered_json;

const char* materialName(Material m) {
  switch (m) {
    case Material::kRoad: return "road";
    case Material::kSidewalk: return "sidewalk";
    case Material::kCurb: return "curb";
    case Material::kRamp: return "ramp";
    case Material::kFacade: return "facade";
    case Material::kStairs: return "stairs";
    case Material::kPole: return "pole";
    case Material::kPedestrian: return "pedestrian";
  }
  return "?";
}

void FrameScene::clear() {
  primitives.clear();
  buildings.clear();
  pedestrians.clear();
  cross_streets.clear();
}

namespace {

constexpr double kBlock0Start = -8.0;  // block 0's sidewalk starts behind the camera's start (x = 0)

// RGB albedos of facade materials.
const double kFacadePalette[][3] = {
    {0.56, 0.27, 0.21},  // red brick
    {0.62, 0.36, 0.26},  // orange brick
    {0.78, 0.71, 0.57},  // beige stone
    {0.62, 0.62, 0.60},  // grey concrete
    {0.86, 0.85, 0.80},  // white plaster
    {0.40, 0.30, 0.24},  // dark brown
    {0.50, 0.55, 0.60},  // blue-grey panels
    {0.80, 0.74, 0.62},  // sandstone
};
const bool kFacadeBrick[] = {true, true, false, false, false, true, false, false};

BuildingStyle drawStyle(Rng& rng, double u_origin) {
  BuildingStyle s;
  const int p = rng.uniformInt(0, 7);
  const double tint = rng.uniform(0.9, 1.1);
  for (int c = 0; c < 3; ++c) s.colour[c] = std::min(1.0, kFacadePalette[p][c] * tint);
  s.brick = kFacadeBrick[p];
  s.floor_height = rng.uniform(3.0, 3.6);
  s.window_spacing = rng.uniform(2.2, 3.2);
  s.window_width = std::min(s.window_spacing - 0.6, rng.uniform(0.9, 1.5));
  s.window_height = rng.uniform(1.3, 1.8);
  s.sill_height = std::min(s.floor_height - s.window_height - 0.25, rng.uniform(0.8, 1.0));
  s.shopfront = rng.bernoulli(0.4);
  s.u_origin = u_origin;
  s.seed = static_cast<uint32_t>(rng.next());
  return s;
}

// Splits [x0, x1] into buildings 7-18 m wide.
std::vector<std::pair<double, double>> splitFacades(Rng& rng, double x0, double x1) {
  std::vector<std::pair<double, double>> out;
  double x = x0;
  while (x1 - x > 1e-9) {
    double w = rng.uniform(7.0, 18.0);
    if (x1 - (x + w) < 7.0) w = x1 - x;
    out.emplace_back(x, x + w);
    x += w;
  }
  return out;
}

// Adds a box, split into pieces at most 12 m long in x and y: tighter screen bounds for the ray caster.
void addBox(FrameScene* out, Material m, double x0, double x1, double y0, double y1, double z0, double z1,
            int32_t style = -1) {
  if (x1 - x0 <= 1e-9 || y1 - y0 <= 1e-9 || z1 - z0 <= 1e-9) return;
  constexpr double kPiece = 12.0;
  const int nx = std::max(1, static_cast<int>(std::ceil((x1 - x0) / kPiece - 1e-9)));
  const int ny = std::max(1, static_cast<int>(std::ceil((y1 - y0) / kPiece - 1e-9)));
  for (int i = 0; i < nx; ++i) {
    for (int j = 0; j < ny; ++j) {
      Primitive p;
      p.lo = Eigen::Vector3d(i == 0 ? x0 : x0 + (x1 - x0) * i / nx, j == 0 ? y0 : y0 + (y1 - y0) * j / ny, z0);
      p.hi = Eigen::Vector3d(i + 1 == nx ? x1 : x0 + (x1 - x0) * (i + 1) / nx,
                             j + 1 == ny ? y1 : y0 + (y1 - y0) * (j + 1) / ny, z1);
      p.material = m;
      p.style = style;
      out->primitives.push_back(p);
    }
  }
}

void addRamp(FrameScene* out, const CurbCut& c) {
  Primitive p;
  p.lo = Eigen::Vector3d(c.x0, c.y0, c.z_bottom);
  p.hi = Eigen::Vector3d(c.x1, c.y1, c.z_top);
  p.material = Material::kRamp;
  p.has_plane = true;
  const double k = c.slope();  // the surface: z = z_top - k (x - x0) (descending) or z_bottom + k (x - x0)
  Eigen::Vector3d n;
  double d;
  if (c.descends_towards_positive_x) {
    n = Eigen::Vector3d(k, 0, 1);
    d = c.z_top + k * c.x0;
  } else {
    n = Eigen::Vector3d(-k, 0, 1);
    d = c.z_bottom - k * c.x0;
  }
  const double len = n.norm();
  p.plane_n = n / len;
  p.plane_d = d / len;
  out->primitives.push_back(p);
}

json vec2(double a, double b) { return json::array({a, b}); }
json vec3(double a, double b, double c) { return json::array({a, b, c}); }

}  // namespace

StreetScene::StreetScene(uint64_t seed, double length_m) : seed_(seed) {
  Rng rng(seed, Stream::kScene);
  layout_.curb_height = rng.uniform(0.12, 0.15);
  layout_.ramp_length = 12.0 * layout_.curb_height;  // 1:12, the usual maximum slope of a curb ramp
  sun_.elevation_deg = rng.uniform(28.0, 58.0);
  sun_.azimuth_deg = rng.uniform(0.0, 360.0);
  const double e = sun_.elevation_deg * M_PI / 180.0, a = sun_.azimuth_deg * M_PI / 180.0;
  sun_.direction = Eigen::Vector3d(std::cos(e) * std::cos(a), std::cos(e) * std::sin(a), std::sin(e));

  const StreetLayout& L = layout_;
  auto makeBlock = [&](int k, double x_start, double length, double cross_width) {
    Rng r(seed, Stream::kScene, static_cast<uint64_t>(k + 1000));
    Block b;
    b.index = k;
    b.x_start = x_start;
    b.x_end = x_start + length;
    b.cross_width = cross_width;
    const double h = L.curb_height;
    b.cut_start = CurbCut{b.x_start, b.x_start + L.ramp_length, L.cut_y0, L.cut_y1, 0.0, -h, false, 0.6};
    b.cut_end = CurbCut{b.x_end - L.ramp_length, b.x_end, L.cut_y0, L.cut_y1, 0.0, -h, true, 0.6};
    // Near buildings; corner buildings reach back to the closing buildings of the cross streets.
    const auto near = splitFacades(r, b.x_start + L.corner_setback, b.x_end - L.corner_setback);
    for (size_t i = 0; i < near.size(); ++i) {
      Building bd;
      const double depth = (i == 0 || i + 1 == near.size()) ? L.far_y - L.facade_y : r.uniform(12.0, 18.0);
      bd.lo = Eigen::Vector3d(near[i].first, L.facade_y, 0.0);
      bd.hi = Eigen::Vector3d(near[i].second, L.facade_y + depth, r.uniform(6.0, 22.0));
      bd.style = drawStyle(r, near[i].first);
      b.buildings.push_back(bd);
    }
    const auto far = splitFacades(r, b.x_start + L.corner_setback, b.x_end - L.corner_setback);
    for (size_t i = 0; i < far.size(); ++i) {
      Building bd;
      const double depth = (i == 0 || i + 1 == far.size()) ? L.far_y + L.far_facade_y() : r.uniform(12.0, 18.0);
      bd.lo = Eigen::Vector3d(far[i].first, L.far_facade_y() - std::abs(depth), 0.0);
      bd.hi = Eigen::Vector3d(far[i].second, L.far_facade_y(), r.uniform(6.0, 22.0));
      bd.style = drawStyle(r, far[i].first);
      b.buildings.push_back(bd);
    }
    // Buildings closing the cross street after this block (both ends).
    for (int side = 0; side < 2; ++side) {
      Building bd;
      const double y0 = side == 0 ? L.far_y : -L.far_y - 12.0;
      bd.lo = Eigen::Vector3d(b.x_end - 6.0, y0, 0.0);
      bd.hi = Eigen::Vector3d(b.x_end + cross_width + 6.0, y0 + 12.0, r.uniform(8.0, 20.0));
      bd.style = drawStyle(r, b.x_end - 6.0);
      b.buildings.push_back(bd);
    }
    return std::make_pair(b, r);
  };

  auto placeStaircase = [&](Block* b, Rng& r, double x0_wanted) {
    Staircase s;
    s.steps = r.uniformInt(3, 4);
    s.rise = r.uniform(0.15, 0.17);
    s.tread = r.uniform(0.28, 0.30);
    const double width = r.uniform(2.0, 2.6);
    s.y_back = L.facade_y;
    s.y_front = L.facade_y - s.steps * s.tread;
    s.z_base = 0.0;
    // Inside one near building, at least 0.5 m from its ends.
    for (Building& bd : b->buildings) {
      if (bd.lo.y() != L.facade_y) continue;
      if (x0_wanted < bd.lo.x() - 1e-9 || x0_wanted >= bd.hi.x()) continue;
      double x0 = std::max(x0_wanted, bd.lo.x() + 0.5);
      if (x0 + width > bd.hi.x() - 0.5) x0 = bd.hi.x() - 0.5 - width;
      if (x0 < bd.lo.x() + 0.5) return;  // building too narrow: no staircase
      s.x0 = x0;
      s.x1 = x0 + width;
      bd.style.has_door = true;
      bd.style.door_x0 = s.x0 + 0.35;
      bd.style.door_x1 = s.x1 - 0.35;
      bd.style.door_z0 = s.steps * s.rise;
      bd.style.door_z1 = s.steps * s.rise + 2.15;
      b->has_staircase = true;
      b->staircase = s;
      return;
    }
  };

  auto addLampPosts = [&](Block* b) {
    for (double x = b->x_start + 6.0; x < b->x_end - 4.0; x += 22.0) {
      if (b->curb_approach && x > b->approach_x - 3.0 && x < b->approach_x + 14.0) continue;
      b->lamp_posts.emplace_back(x, L.curb_y + 0.45);
    }
  };

  // Block -1 (behind the start), never walked.
  {
    auto br = makeBlock(-1, kBlock0Start - 8.0 - 50.0, 50.0, 8.0);
    addLampPosts(&br.first);
    blocks_.push_back(br.first);
  }
  // Block 0: every feature within the first minute: staircase, uncut-curb approach, crossing wait.
  double x = kBlock0Start;
  for (int k = 0;; ++k) {
    const double length = k == 0 ? 38.0 : Rng(seed, Stream::kScene, 5000 + k).uniform(45.0, 90.0);
    const double cross = k == 0 ? 8.0 : Rng(seed, Stream::kScene, 6000 + k).uniform(7.0, 11.0);
    auto br = makeBlock(k, x, length, cross);
    Block& b = br.first;
    Rng& r = br.second;
    if (k == 0) {
      placeStaircase(&b, r, r.uniform(3.5, 5.0));
      b.curb_approach = true;
      b.approach_x = 10.0;
      b.approach_clearance = r.uniform(0.4, 0.6);
      b.approach_pause_s = r.uniform(1.0, 2.0);
      b.crossing_wait = true;
      b.wait_s = r.uniform(5.0, 12.0);  // short enough that the crossing ends within the default 60 s
    } else {
      if (r.bernoulli(0.6)) placeStaircase(&b, r, r.uniform(b.x_start + 6.0, b.x_end - 12.0));
      b.curb_approach = r.bernoulli(0.4);
      b.approach_x = r.uniform(b.x_start + 5.0, b.x_end - 20.0);
      b.approach_clearance = r.uniform(0.4, 0.6);
      b.approach_pause_s = r.uniform(1.0, 2.0);
      b.crossing_wait = r.bernoulli(0.7);
      b.wait_s = r.uniform(5.0, 20.0);
    }
    addLampPosts(&b);
    blocks_.push_back(b);
    x = b.x_end + b.cross_width;
    if (x > length_m + 320.0) break;
  }
}

const Block& StreetScene::blockAt(double x) const {
  for (const Block& b : blocks_) {
    if (x < b.x_end + b.cross_width) return b;
  }
  return blocks_.back();
}

CrossStreet StreetScene::crossStreet(const Block& b) const {
  CrossStreet c;
  c.x0 = b.x_end;
  c.x1 = b.x_end + b.cross_width;
  c.crosswalk.x0 = c.x0 + 0.5;
  c.crosswalk.x1 = c.x1 - 0.5;
  c.crosswalk.stripe_width = 0.4;
  c.crosswalk.z = layout_.road_z();
  for (double y : {-1.4, -0.6, 0.2, 1.0}) c.crosswalk.stripe_y0.push_back(y);
  return c;
}

double StreetScene::groundHeight(double x, double y) const {
  const StreetLayout& L = layout_;
  const Block& b = blockAt(x);
  if (x >= b.x_start && x <= b.x_end) {
    if (y >= L.curb_y) {
      for (const CurbCut* c : {&b.cut_start, &b.cut_end}) {
        if (x >= c->x0 && x <= c->x1 && y >= c->y0 && y <= c->y1) {
          const double k = c->slope();
          return c->descends_towards_positive_x ? c->z_top - k * (x - c->x0) : c->z_bottom + k * (x - c->x0);
        }
      }
      return 0.0;
    }
    if (y <= L.far_curb_y()) return 0.0;
  }
  return L.road_z();
}

void StreetScene::addBlockPrimitives(const Block& b, FrameScene* out) const {
  const StreetLayout& L = layout_;
  const double h = L.curb_height, zr = -h, cw = L.curb_width, lr = L.ramp_length;
  const double cy = L.curb_y, fy = L.facade_y;
  // Near sidewalk: main strip, the strips beside the ramps, the corners along the cross streets.
  addBox(out, Material::kSidewalk, b.x_start + lr, b.x_end - lr, cy + cw, fy, zr, 0.0);
  for (int end = 0; end < 2; ++end) {
    const double xa = end == 0 ? b.x_start + cw : b.x_end - lr;
    const double xb = end == 0 ? b.x_start + lr : b.x_end - cw;
    addBox(out, Material::kSidewalk, xa, xb, cy + cw, L.cut_y0, zr, 0.0);
    addBox(out, Material::kSidewalk, xa, xb, L.cut_y1, fy, zr, 0.0);
    const double ca = end == 0 ? b.x_start + cw : b.x_end - L.corner_setback;
    const double cb = end == 0 ? b.x_start + L.corner_setback : b.x_end - cw;
    addBox(out, Material::kSidewalk, ca, cb, fy, L.far_y, zr, 0.0);
    // Cross-street curb stones, interrupted by the ramp.
    const double ka = end == 0 ? b.x_start : b.x_end - cw, kb = ka + cw;
    addBox(out, Material::kCurb, ka, kb, cy, L.cut_y0, zr, 0.0);
    addBox(out, Material::kCurb, ka, kb, L.cut_y1, L.far_y, zr, 0.0);
  }
  addBox(out, Material::kCurb, b.x_start, b.x_end, cy, cy + cw, zr, 0.0);  // the uncut main curb
  addRamp(out, b.cut_start);
  addRamp(out, b.cut_end);
  // Far sidewalk (no curb cuts).
  const double fcy = L.far_curb_y(), ffy = L.far_facade_y();
  addBox(out, Material::kSidewalk, b.x_start + cw, b.x_end - cw, ffy, fcy - cw, zr, 0.0);
  addBox(out, Material::kCurb, b.x_start, b.x_end, fcy - cw, fcy, zr, 0.0);
  for (int end = 0; end < 2; ++end) {
    const double ka = end == 0 ? b.x_start : b.x_end - cw, kb = ka + cw;
    addBox(out, Material::kCurb, ka, kb, -L.far_y, fcy, zr, 0.0);
    const double ca = end == 0 ? b.x_start + cw : b.x_end - L.corner_setback;
    const double cb = end == 0 ? b.x_start + L.corner_setback : b.x_end - cw;
    addBox(out, Material::kSidewalk, ca, cb, -L.far_y, ffy, zr, 0.0);
  }
  // Buildings.
  for (const Building& bd : b.buildings) {
    out->buildings.push_back(bd.style);
    addBox(out, Material::kFacade, bd.lo.x(), bd.hi.x(), bd.lo.y(), bd.hi.y(), bd.lo.z(), bd.hi.z(),
           static_cast<int32_t>(out->buildings.size() - 1));
  }
  // Staircase: step i (0 = bottom) spans from its front edge back to the facade.
  if (b.has_staircase) {
    const Staircase& s = b.staircase;
    for (int i = 0; i < s.steps; ++i) {
      addBox(out, Material::kStairs, s.x0, s.x1, s.y_back - (s.steps - i) * s.tread, s.y_back, s.z_base,
             s.z_base + (i + 1) * s.rise);
    }
  }
  for (const Eigen::Vector2d& p : b.lamp_posts) {
    addBox(out, Material::kPole, p.x() - 0.07, p.x() + 0.07, p.y() - 0.07, p.y() + 0.07, 0.0, 4.5);
    addBox(out, Material::kPole, p.x() - 0.07, p.x() + 0.07, p.y() - 0.9, p.y() + 0.07, 4.4, 4.52);  // arm
  }
}

void StreetScene::frame(const Eigen::Vector3d& camera, double radius, FrameScene* out) const {
  out->clear();
  out->layout = layout_;
  out->sun = sun_;
  out->max_distance = radius;
  for (const Block& b : blocks_) {
    if (b.x_end + b.cross_width + 10.0 < camera.x() - radius || b.x_start - 10.0 > camera.x() + radius) continue;
    addBlockPrimitives(b, out);
    out->cross_streets.push_back(crossStreet(b));
  }
}

json StreetScene::describe(double x_min, double x_max) const {
  const StreetLayout& L = layout_;
  json street;
  street["curb_height_m"] = L.curb_height;
  street["road_z_m"] = L.road_z();
  street["sidewalk_z_m"] = 0.0;
  street["near_curb_edge_y_m"] = L.curb_y;
  street["curb_stone_width_m"] = L.curb_width;
  street["near_facade_y_m"] = L.facade_y;
  street["main_road_y_m"] = vec2(L.far_curb_y(), L.curb_y);
  street["far_sidewalk_y_m"] = vec2(L.far_facade_y(), L.far_curb_y());
  street["walker_lane_y_m"] = L.lane_y;
  street["ramp_slope"] = L.curb_height / L.ramp_length;
  json sun;
  sun["elevation_deg"] = sun_.elevation_deg;
  sun["azimuth_deg"] = sun_.azimuth_deg;
  sun["direction"] = vec3(sun_.direction.x(), sun_.direction.y(), sun_.direction.z());
  street["sun"] = sun;
  json blocks = json::array();
  for (const Block& b : blocks_) {
    if (b.x_end + b.cross_width < x_min || b.x_start > x_max) continue;
    json jb;
    jb["index"] = b.index;
    jb["sidewalk_x_m"] = vec2(b.x_start, b.x_end);
    jb["cross_street_x_m"] = vec2(b.x_end, b.x_end + b.cross_width);
    json cuts = json::array();
    for (const CurbCut* c : {&b.cut_start, &b.cut_end}) {
      json jc;
      jc["x_m"] = vec2(c->x0, c->x1);
      jc["y_m"] = vec2(c->y0, c->y1);
      jc["z_top_m"] = c->z_top;
      jc["z_bottom_m"] = c->z_bottom;
      jc["foot_x_m"] = c->descends_towards_positive_x ? c->x1 : c->x0;
      jc["slope"] = c->slope();
      jc["tactile_strip_m"] = c->warning_strip;
      cuts.push_back(jc);
    }
    jb["curb_cuts"] = cuts;
    // Uncut curb: the near curb edge everywhere but at the ramps (which are on the cross-street edges), and the
    // cross-street edges outside the ramps.
    json uncut = json::array();
    auto seg = [&](double x0, double y0, double x1, double y1) {
      json s;
      s["from"] = vec2(x0, y0);
      s["to"] = vec2(x1, y1);
      s["height_m"] = L.curb_height;
      uncut.push_back(s);
    };
    seg(b.x_start, L.curb_y, b.x_end, L.curb_y);
    seg(b.x_start, L.curb_y, b.x_start, L.cut_y0);
    seg(b.x_start, L.cut_y1, b.x_start, L.far_y);
    seg(b.x_end, L.curb_y, b.x_end, L.cut_y0);
    seg(b.x_end, L.cut_y1, b.x_end, L.far_y);
    jb["uncut_curbs"] = uncut;
    if (b.has_staircase) {
      const Staircase& s = b.staircase;
      json js;
      js["x_m"] = vec2(s.x0, s.x1);
      js["y_front_m"] = s.y_front;
      js["y_back_m"] = s.y_back;
      js["steps"] = s.steps;
      js["rise_m"] = s.rise;
      js["tread_m"] = s.tread;
      js["z_base_m"] = s.z_base;
      js["z_top_m"] = s.z_base + s.steps * s.rise;
      jb["staircase"] = js;
    } else {
      jb["staircase"] = nullptr;
    }
    const CrossStreet cs = crossStreet(b);
    json cw;
    cw["x_m"] = vec2(cs.crosswalk.x0, cs.crosswalk.x1);
    cw["z_m"] = cs.crosswalk.z;
    json stripes = json::array();
    for (double y0 : cs.crosswalk.stripe_y0) {
      json st;
      st["x_m"] = vec2(cs.crosswalk.x0, cs.crosswalk.x1);
      st["y_m"] = vec2(y0, y0 + cs.crosswalk.stripe_width);
      stripes.push_back(st);
    }
    cw["stripes"] = stripes;
    jb["crosswalk"] = cw;
    json posts = json::array();
    for (const Eigen::Vector2d& p : b.lamp_posts) posts.push_back(vec2(p.x(), p.y()));
    jb["lamp_posts"] = posts;
    json buildings = json::array();
    for (const Building& bd : b.buildings) {
      json jd;
      jd["min"] = vec3(bd.lo.x(), bd.lo.y(), bd.lo.z());
      jd["max"] = vec3(bd.hi.x(), bd.hi.y(), bd.hi.z());
      buildings.push_back(jd);
    }
    jb["buildings"] = buildings;
    blocks.push_back(jb);
  }
  street["blocks"] = blocks;
  return street;
}

}  // namespace synth
}  // namespace uni_nav
