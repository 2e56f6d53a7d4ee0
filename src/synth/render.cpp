#include "uni_nav/synth/render.h"

#include <algorithm>
#include <cmath>

namespace uni_nav {
namespace synth {

namespace {

constexpr double kNear = 0.02;  // m, z-depth below which nothing is drawn
constexpr double kInf = std::numeric_limits<double>::infinity();

using Vec3 = Eigen::Vector3d;

// --- Procedural texture helpers ---------------------------------------------------------------------------------------

inline uint32_t hash32(uint32_t x) {  // a 32-bit integer mix with low bias
  x ^= x >> 16;
  x *= 0x7FEB352Du;
  x ^= x >> 15;
  x *= 0x846CA68Bu;
  x ^= x >> 16;
  return x;
}
inline uint32_t hashCell(int64_t i, int64_t j, uint32_t seed) {
  return hash32(static_cast<uint32_t>(i) * 0x8DA6B343u ^ static_cast<uint32_t>(j) * 0xD8163841u ^
                (seed * 0xCB1AB31Fu + 0x9E3779B9u));
}
/// floor() without a libm call (the x86-64 baseline has no rounding instruction); |x| < 2^62.
inline double ffloor(double x) {
  const double t = static_cast<double>(static_cast<int64_t>(x));
  return t > x ? t - 1.0 : t;
}
/// exp(-x) for x >= 0, to ~1e-3 relative: the haze only (not worth libm's exactness per pixel).
inline double expNeg(double x) {
  if (x > 30.0) return 0.0;
  // exp(-x) = (exp(-x/8))^8 with a 3rd-order Taylor series for exp(-x/8).
  const double y = x * 0.125;
  double e = 1.0 / (1.0 + y + 0.5 * y * y + y * y * y / 6.0);
  e *= e;
  e *= e;
  e *= e;
  return e;
}
inline double unit24(uint32_t h) { return (h >> 8) * (1.0 / 16777216.0); }

/// Value noise in [-0.5, 0.5], unit cells, smooth interpolation.
double valueNoise(double x, double y, uint32_t seed) {
  const double fx = ffloor(x), fy = ffloor(y);
  const int64_t ix = static_cast<int64_t>(fx), iy = static_cast<int64_t>(fy);
  double u = x - fx, v = y - fy;
  u = u * u * (3.0 - 2.0 * u);
  v = v * v * (3.0 - 2.0 * v);
  const double a = unit24(hashCell(ix, iy, seed)), b = unit24(hashCell(ix + 1, iy, seed));
  const double c = unit24(hashCell(ix, iy + 1, seed)), d = unit24(hashCell(ix + 1, iy + 1, seed));
  return (a + (b - a) * u) + ((c + (d - c) * u) - (a + (b - a) * u)) * v - 0.5;
}

/// Noise of a cell size, faded out as the pixel footprint approaches the cell (no aliasing of fine detail).
inline double noiseLod(double x, double y, double cell, double footprint, uint32_t seed) {
  const double fade = 1.0 - footprint / cell;
  if (fade <= 0.0) return 0.0;
  return fade * valueNoise(x / cell, y / cell, seed);
}

/// Fraction of the window [c - f/2, c + f/2] inside [a, b] (a box filter of an interval's indicator).
inline double cover(double c, double f, double a, double b) {
  f = std::max(f, 1e-6);
  return std::clamp((std::min(c + 0.5 * f, b) - std::max(c - 0.5 * f, a)) / f, 0.0, 1.0);
}

/// Fraction of [c - f/2, c + f/2] covered by lines of width w centred at multiples of `period`.
inline double lineCover(double c, double period, double w, double f) {
  f = std::max(f, 1e-6);
  auto G = [&](double x) {
    const double y = x + 0.5 * w;
    const double k = ffloor(y / period);
    return k * w + std::min(y - k * period, w);
  };
  return std::clamp((G(c + 0.5 * f) - G(c - 0.5 * f)) / f, 0.0, 1.0);
}

inline Vec3 mix(const Vec3& a, const Vec3& b, double t) { return a + (b - a) * t; }
inline Vec3 rgb(const double c[3]) { return Vec3(c[0], c[1], c[2]); }

// A surface point: world position, face coordinates (a, b) and the footprint of one pixel along each of them.
struct Surface {
  Vec3 p, n;
  double a, b;    // face coordinates (ground: x, y; walls: horizontal, z)
  double fa, fb;  // pixel footprint along a and b (m)
  double f() const { return std::max(fa, fb); }
};

// --- Materials (RGB albedo) ------------------------------------------------------------------------------------------

Vec3 roadAlbedo(const FrameScene& s, const Surface& q) {
  const StreetLayout& L = s.layout;
  const double x = q.p.x(), y = q.p.y(), fx = q.fa, fy = q.fb, f = q.f();
  const double g = 0.27 + 0.10 * noiseLod(x, y, 0.02, f, 11) + 0.05 * noiseLod(x, y, 0.25, f, 12) +
                   0.05 * noiseLod(x, y, 3.0, f, 13);
  Vec3 c(g, g, g * 1.03);
  const CrossStreet* cs = nullptr;
  for (const CrossStreet& k : s.cross_streets) {
    if (x >= k.x0 - 1.0 && x <= k.x1 + 1.0) {
      cs = &k;
      break;
    }
  }
  // Concrete gutter pans beside the curbs.
  double gutter = cover(y, fy, L.curb_y - 0.35, L.curb_y) + cover(y, fy, L.far_curb_y(), L.far_curb_y() + 0.35);
  double in_cross = 0.0;
  if (cs) {
    in_cross = cover(x, fx, cs->x0, cs->x1);
    const double beside = 1.0 - cover(y, fy, L.far_curb_y(), L.curb_y);
    gutter += beside * (cover(x, fx, cs->x0, cs->x0 + 0.35) + cover(x, fx, cs->x1 - 0.35, cs->x1));
  }
  gutter = std::min(1.0, gutter);
  if (gutter > 0.0) c = mix(c, Vec3(0.50, 0.49, 0.47) * (1.0 + 0.15 * noiseLod(x, y, 0.05, f, 14)), gutter);
  // Paint.
  double white = 0.0, yellow = 0.0;
  if (cs) {
    const Crosswalk& w = cs->crosswalk;
    const double cx = cover(x, fx, w.x0, w.x1);
    if (cx > 0.0) {
      double sy = 0.0;
      for (double y0 : w.stripe_y0) sy += cover(y, fy, y0, y0 + w.stripe_width);
      white += cx * sy;
    }
    white += cover(y, fy, 2.0, 2.3) * cover(x, fx, cs->x0 + 0.3, 0.5 * (cs->x0 + cs->x1));
  }
  const double mid = L.curb_y - 0.5 * L.road_width;
  yellow += (cover(y, fy, mid - 0.17, mid - 0.07) + cover(y, fy, mid + 0.07, mid + 0.17)) * (1.0 - in_cross);
  if (white > 0.0 || yellow > 0.0) {
    const double wear = 0.9 + 0.2 * noiseLod(x, y, 0.15, f, 15);
    c = mix(c, Vec3(0.88, 0.88, 0.86) * wear, std::min(1.0, white));
    c = mix(c, Vec3(0.85, 0.66, 0.14) * wear, std::min(1.0, yellow));
  }
  return c;
}

Vec3 sidewalkAlbedo(const Surface& q) {
  const double x = q.p.x(), y = q.p.y(), f = q.f();
  if (std::abs(q.n.z()) < 0.5) {  // cut sides: plain concrete
    const double g = 0.52 + 0.08 * noiseLod(q.a, q.b, 0.03, f, 21);
    return Vec3(g, g, g * 0.98);
  }
  // 0.5 m slabs in running bond (rows along x), 8 mm joints.
  const double row = ffloor(y / 0.5);
  const double off = (static_cast<int64_t>(row) & 1) ? 0.25 : 0.0;
  const double col = ffloor((x + off) / 0.5);
  const double joint =
      1.0 - (1.0 - lineCover(y, 0.5, 0.008, q.fb)) * (1.0 - lineCover(x + off, 0.5, 0.008, q.fa));
  const double tint = 1.0 + 0.10 * (unit24(hashCell(static_cast<int64_t>(col), static_cast<int64_t>(row), 22)) - 0.5);
  const double g = 0.60 * tint *
                   (1.0 + 0.14 * noiseLod(x, y, 0.015, f, 23) + 0.06 * noiseLod(x, y, 0.2, f, 24) +
                    0.10 * noiseLod(x, y, 2.5, f, 25));
  const Vec3 c(g, g * 0.98, g * 0.93);
  return mix(c, c * 0.45, joint);
}

Vec3 curbAlbedo(const Primitive& pr, const Surface& q) {
  // Granite speckle; 1 m stones along the curb's long axis.
  const bool along_x = (pr.hi.x() - pr.lo.x()) >= (pr.hi.y() - pr.lo.y());
  const double len = along_x ? q.p.x() : q.p.y();
  const double flen = along_x ? q.fa : (std::abs(q.n.z()) > 0.5 ? q.fb : q.fa);
  const double f = q.f();
  const double g = 0.60 * (1.0 + 0.25 * noiseLod(q.a * 1.0, q.b * 1.0, 0.008, f, 31) +
                           0.08 * noiseLod(q.a, q.b, 0.3, f, 32));
  const double joint = lineCover(len, 1.0, 0.006, flen);
  const Vec3 c(g, g, g * 1.02);
  return mix(c, c * 0.5, joint);
}

Vec3 rampAlbedo(const Primitive& pr, const Surface& q) {
  const double x = q.p.x(), y = q.p.y(), f = q.f();
  if (std::abs(q.n.z()) < 0.5) return Vec3(0.55, 0.55, 0.53);
  // Broom-finished concrete (fine grooves across the slope).
  const double g = 0.66 * (1.0 + 0.10 * noiseLod(x * 0.08, y, 0.002, std::max(q.fa * 0.08, q.fb * 0.02), 41) +
                           0.06 * noiseLod(x, y, 0.3, f, 42));
  Vec3 c(g, g * 0.99, g * 0.96);
  const bool foot_hi = pr.plane_n.x() > 0.0;  // descends towards +x: foot at hi.x
  const double strip = 0.6;
  const double in_strip = foot_hi ? cover(x, q.fa, pr.hi.x() - strip, pr.hi.x() + 1.0)
                                  : cover(x, q.fa, pr.lo.x() - 1.0, pr.lo.x() + strip);
  if (in_strip > 0.0) {
    const double dome = lineCover(x, 0.06, 0.025, q.fa) * lineCover(y, 0.06, 0.025, q.fb);
    const Vec3 yel = Vec3(0.86, 0.70, 0.15) * (1.0 - 0.3 * dome);
    c = mix(c, yel, in_strip * cover(y, q.fb, pr.lo.y() + 0.05, pr.hi.y() - 0.05));
  }
  return c;
}

Vec3 facadeAlbedo(const BuildingStyle& st, const Surface& q, bool street_face) {
  const double u = q.a - st.u_origin, z = q.b, fu = q.fa, fz = q.fb, f = q.f();
  Vec3 wall = rgb(st.colour) * (1.0 + 0.10 * noiseLod(u, z, 1.5, f, st.seed) + 0.05 * noiseLod(u, z, 0.1, f, st.seed + 1));
  if (st.brick) {
    const double row = ffloor(z / 0.075);
    const double off = (static_cast<int64_t>(row) & 1) ? 0.115 : 0.0;
    const double mortar =
        1.0 - (1.0 - lineCover(z, 0.075, 0.011, fz)) * (1.0 - lineCover(u + off, 0.23, 0.011, fu));
    const double tint =
        1.0 + 0.12 * (unit24(hashCell(static_cast<int64_t>(ffloor((u + off) / 0.23)), static_cast<int64_t>(row),
                                      st.seed + 2)) - 0.5) * std::max(0.0, 1.0 - f / 0.075);
    wall = mix(wall * tint, Vec3(0.72, 0.70, 0.66), mortar);
  }
  // Plinth.
  wall = mix(wall, Vec3(0.35, 0.34, 0.33), cover(z, fz, -1.0, 0.35));
  // Windows: one per cell of window_spacing, per floor; a shop window on the ground floor.
  const int floor_i = static_cast<int>(ffloor(z / st.floor_height));
  const bool shop = st.shopfront && floor_i == 0;
  const double spacing = shop ? 2.0 * st.window_spacing : st.window_spacing;
  const double ww = shop ? spacing - 0.6 : st.window_width;
  const double z0 = shop ? 0.45 : st.sill_height, z1 = shop ? 2.7 : st.sill_height + st.window_height;
  const double cell = ffloor(u / spacing);
  const double uc = u - (cell + 0.5) * spacing;
  const double zc = z - floor_i * st.floor_height;
  const double frame_w = 0.06;
  const double outer = cover(uc, fu, -0.5 * ww - frame_w, 0.5 * ww + frame_w) *
                       cover(zc, fz, z0 - frame_w, z1 + frame_w);
  Vec3 c = wall;
  if (outer > 0.0) {
    const double glass = cover(uc, fu, -0.5 * ww, 0.5 * ww) * cover(zc, fz, z0, z1);
    const double refl = unit24(hashCell(static_cast<int64_t>(cell), floor_i, st.seed + 3));
    const Vec3 g = mix(Vec3(0.08, 0.10, 0.13), Vec3(0.42, 0.50, 0.60), 0.15 + 0.5 * refl + 0.1 * (zc - z0));
    c = mix(c, Vec3(0.86, 0.86, 0.84), outer - glass);
    c = mix(c, g, glass);
  }
  if (street_face && st.has_door) {
    const double door = cover(q.p.x(), fu, st.door_x0, st.door_x1) * cover(z, fz, st.door_z0, st.door_z1);
    const double door_frame =
        cover(q.p.x(), fu, st.door_x0 - 0.08, st.door_x1 + 0.08) * cover(z, fz, st.door_z0, st.door_z1 + 0.08);
    c = mix(c, Vec3(0.8, 0.8, 0.78), door_frame - door);
    c = mix(c, Vec3(0.30, 0.19, 0.11), door);
  }
  return c;
}

Vec3 stairsAlbedo(const Primitive& pr, const Surface& q) {
  const double g = 0.64 * (1.0 + 0.10 * noiseLod(q.a, q.b, 0.02, q.f(), 51) + 0.05 * noiseLod(q.a, q.b, 0.4, q.f(), 52));
  Vec3 c(g, g * 0.98, g * 0.94);
  if (q.n.z() > 0.5) {  // tread: contrasting nosing at the front edge
    c = mix(c, Vec3(0.22, 0.22, 0.22), cover(q.p.y(), q.fb, pr.lo.y() - 1.0, pr.lo.y() + 0.05));
  } else {
    c *= 0.92;
  }
  return c;
}

Vec3 pedestrianAlbedo(const PedestrianStyle& st, const Surface& q) {
  const double z = q.p.z() - st.ground_z, h = st.height;
  if (z > h - 0.06) return Vec3(0.10, 0.08, 0.06);  // hair
  if (z > h - 0.24) return rgb(st.skin);
  if (z < 0.07) return Vec3(0.08, 0.08, 0.08);  // shoes
  if (z < 0.47 * h) return rgb(st.trousers) * (1.0 + 0.1 * noiseLod(q.a, q.b, 0.05, q.f(), 61));
  return rgb(st.shirt) * (1.0 + 0.1 * noiseLod(q.a, q.b, 0.05, q.f(), 62));
}

Vec3 skyColour(const Vec3& dir_unit, const Vec3& sun) {
  const double e = dir_unit.z();
  const double k = std::pow(std::clamp(e * 2.2, 0.0, 1.0), 0.8);
  Vec3 c = mix(Vec3(0.80, 0.85, 0.92), Vec3(0.38, 0.55, 0.85), k);
  if (e > 0.02) {  // clouds on a plane high above
    const double px = dir_unit.x() / e, py = dir_unit.y() / e;
    const double n = valueNoise(px * 0.8, py * 0.8, 71) + 0.5 * valueNoise(px * 2.1, py * 2.1, 72);
    const double cloud = std::clamp((n - 0.05) * 2.5, 0.0, 1.0) * std::min(1.0, e * 6.0);
    c = mix(c, Vec3(0.93, 0.93, 0.95), cloud * 0.8);
  }
  const double sd = std::max(0.0, dir_unit.dot(sun));
  c += Vec3(1.0, 0.95, 0.85) * (0.35 * std::pow(sd, 200.0));
  return c;
}

// Face coordinates of a hit: ground-like faces (x, y); walls (horizontal coordinate, z).
inline void faceCoords(const Vec3& p, const Vec3& n, double* a, double* b, int* axis_a, int* axis_b) {
  if (std::abs(n.z()) >= 0.5) {
    *a = p.x();
    *b = p.y();
    *axis_a = 0;
    *axis_b = 1;
  } else if (std::abs(n.y()) >= std::abs(n.x())) {
    *a = p.x();
    *b = p.z();
    *axis_a = 0;
    *axis_b = 2;
  } else {
    *a = p.y();
    *b = p.z();
    *axis_a = 1;
    *axis_b = 2;
  }
}

// Box-slab intersection of a ray (relative to the camera) with one primitive; returns the entry t or +inf.
inline double intersect(const double rlo[3], const double rhi[3], bool plane, const double pn[3], double pd_rel,
                        const double d[3], const double inv[3], int* face) {
  double t0x = rlo[0] * inv[0], t1x = rhi[0] * inv[0];
  double t0y = rlo[1] * inv[1], t1y = rhi[1] * inv[1];
  double t0z = rlo[2] * inv[2], t1z = rhi[2] * inv[2];
  if (t0x > t1x) std::swap(t0x, t1x);
  if (t0y > t1y) std::swap(t0y, t1y);
  if (t0z > t1z) std::swap(t0z, t1z);
  double tn = t0x;
  int fc = 0;
  if (t0y > tn) {
    tn = t0y;
    fc = 1;
  }
  if (t0z > tn) {
    tn = t0z;
    fc = 2;
  }
  double tf = std::min(t1x, std::min(t1y, t1z));
  if (plane) {
    const double den = pn[0] * d[0] + pn[1] * d[1] + pn[2] * d[2];
    if (den > 0.0) {
      tf = std::min(tf, pd_rel / den);
    } else if (den < 0.0) {
      const double tp = pd_rel / den;
      if (tp > tn) {
        tn = tp;
        fc = 3;
      }
    } else if (pd_rel < 0.0) {
      return kInf;
    }
  }
  if (tn > tf || tn <= kNear * 0.5) return kInf;
  *face = fc;
  return tn;
}

inline Vec3 faceNormal(int face, const Primitive& p, const double d[3]) {
  switch (face) {
    case 0: return Vec3(d[0] > 0 ? -1.0 : 1.0, 0, 0);
    case 1: return Vec3(0, d[1] > 0 ? -1.0 : 1.0, 0);
    case 2: return Vec3(0, 0, d[2] > 0 ? -1.0 : 1.0);
    default: return p.plane_n;
  }
}

}  // namespace

// --- Intrinsics ------------------------------------------------------------------------------------------------------

Intrinsics Intrinsics::scaled(double sx, double sy, int w, int h) const {
  Intrinsics k;
  k.width = w;
  k.height = h;
  k.fx = fx * sx;
  k.fy = fy * sy;
  k.cx = sx * (cx + 0.5) - 0.5;
  k.cy = sy * (cy + 0.5) - 0.5;
  return k;
}

// --- Casting ---------------------------------------------------------------------------------------------------------

Hit castRay(const FrameScene& scene, const Eigen::Vector3d& origin, const Eigen::Vector3d& dir) {
  Hit best;
  double d[3] = {dir.x(), dir.y(), dir.z()}, inv[3];
  for (int i = 0; i < 3; ++i) {
    if (std::abs(d[i]) < 1e-12) d[i] = d[i] < 0 ? -1e-12 : 1e-12;
    inv[i] = 1.0 / d[i];
  }
  const double road_z = scene.layout.road_z();
  if (d[2] < 0.0 && origin.z() > road_z) {
    best.t = (road_z - origin.z()) / d[2];
    best.primitive = Hit::kRoad;
    best.normal = Vec3::UnitZ();
  }
  for (size_t i = 0; i < scene.primitives.size(); ++i) {
    const Primitive& p = scene.primitives[i];
    double rlo[3], rhi[3], pn[3] = {p.plane_n.x(), p.plane_n.y(), p.plane_n.z()};
    for (int k = 0; k < 3; ++k) {
      rlo[k] = p.lo[k] - origin[k];
      rhi[k] = p.hi[k] - origin[k];
    }
    const double pd_rel = p.plane_d - p.plane_n.dot(origin);
    int face = 0;
    const double t = intersect(rlo, rhi, p.has_plane, pn, pd_rel, d, inv, &face);
    if (t < best.t) {
      best.t = t;
      best.primitive = static_cast<int>(i);
      best.normal = faceNormal(face, p, d);
    }
  }
  return best;
}

void RayCaster::setup(const FrameScene& scene, const Eigen::Isometry3d& pose, const Intrinsics& K) {
  scene_ = &scene;
  o_ = pose.translation();
  R_ = pose.linear();
  K_ = K;
  road_rel_z_ = scene.layout.road_z() - o_.z();
  tiles_x_ = (K.width + kTile - 1) / kTile;
  tiles_y_ = (K.height + kTile - 1) / kTile;
  tiles_.resize(static_cast<size_t>(tiles_x_) * tiles_y_);
  for (auto& t : tiles_) t.clear();
  prims_.clear();
  const Eigen::Matrix3d Rt = R_.transpose();
  struct Binned {
    Prim prim;
    int u0, u1, v0, v1;
  };
  std::vector<Binned> binned;
  binned.reserve(scene.primitives.size());
  for (size_t i = 0; i < scene.primitives.size(); ++i) {
    const Primitive& p = scene.primitives[i];
    Vec3 c[8];
    double zmin = kInf, zmax = -kInf;
    for (int k = 0; k < 8; ++k) {
      const Vec3 w((k & 1) ? p.hi.x() : p.lo.x(), (k & 2) ? p.hi.y() : p.lo.y(), (k & 4) ? p.hi.z() : p.lo.z());
      c[k] = Rt * (w - o_);
      zmin = std::min(zmin, c[k].z());
      zmax = std::max(zmax, c[k].z());
    }
    if (zmax < kNear) continue;  // behind the camera
    // Screen bounds of the box clipped at the near plane: the corners in front and the edges' crossings.
    double umin = kInf, umax = -kInf, vmin = kInf, vmax = -kInf;
    auto add = [&](const Vec3& q) {
      const double u = K.fx * q.x() / q.z() + K.cx, v = K.fy * q.y() / q.z() + K.cy;
      umin = std::min(umin, u);
      umax = std::max(umax, u);
      vmin = std::min(vmin, v);
      vmax = std::max(vmax, v);
    };
    for (int k = 0; k < 8; ++k) {
      if (c[k].z() >= kNear) add(c[k]);
    }
    if (zmin < kNear) {
      for (int a = 0; a < 8; ++a) {
        for (int bit = 1; bit < 8; bit <<= 1) {
          if (a & bit) continue;
          const int b = a | bit;
          const double za = c[a].z(), zb = c[b].z();
          if ((za < kNear) != (zb < kNear)) {
            const double s = (kNear - za) / (zb - za);
            add(c[a] + s * (c[b] - c[a]));
          }
        }
      }
    }
    if (!(umin < kInf)) continue;
    Binned bn;
    bn.u0 = static_cast<int>(std::max(0.0, ffloor(umin) - 1.0));
    bn.u1 = static_cast<int>(std::min(K.width - 1.0, std::ceil(umax) + 1.0));
    bn.v0 = static_cast<int>(std::max(0.0, ffloor(vmin) - 1.0));
    bn.v1 = static_cast<int>(std::min(K.height - 1.0, std::ceil(vmax) + 1.0));
    if (bn.u0 > bn.u1 || bn.v0 > bn.v1) continue;
    Prim& q = bn.prim;
    for (int k = 0; k < 3; ++k) {
      q.rlo[k] = p.lo[k] - o_[k];
      q.rhi[k] = p.hi[k] - o_[k];
      q.pn[k] = p.plane_n[k];
    }
    q.pd_rel = p.plane_d - p.plane_n.dot(o_);
    q.plane = p.has_plane;
    q.tlow = std::max(kNear, zmin);
    q.index = static_cast<int>(i);
    binned.push_back(bn);
  }
  // Nearest lower bound first: a ray stops at the first primitive that cannot be nearer than its hit.
  std::sort(binned.begin(), binned.end(), [](const Binned& a, const Binned& b) {
    return a.prim.tlow < b.prim.tlow || (a.prim.tlow == b.prim.tlow && a.prim.index < b.prim.index);
  });
  for (size_t j = 0; j < binned.size(); ++j) {
    const Binned& bn = binned[j];
    prims_.push_back(bn.prim);
    for (int ty = bn.v0 / kTile; ty <= bn.v1 / kTile; ++ty) {
      for (int tx = bn.u0 / kTile; tx <= bn.u1 / kTile; ++tx) {
        tiles_[static_cast<size_t>(ty) * tiles_x_ + tx].push_back(static_cast<uint16_t>(j));
      }
    }
  }
}

Hit RayCaster::cast(const Eigen::Vector3d& dir, const std::vector<uint16_t>& cand) const {
  Hit best;
  double d[3] = {dir.x(), dir.y(), dir.z()}, inv[3];
  for (int i = 0; i < 3; ++i) {
    if (std::abs(d[i]) < 1e-12) d[i] = d[i] < 0 ? -1e-12 : 1e-12;
    inv[i] = 1.0 / d[i];
  }
  if (d[2] < 0.0 && road_rel_z_ < 0.0) {
    best.t = road_rel_z_ / d[2];
    best.primitive = Hit::kRoad;
  }
  int best_face = -1, best_j = -1;
  for (uint16_t j : cand) {
    const Prim& p = prims_[j];
    if (p.tlow >= best.t) break;
    int face = 0;
    const double t = intersect(p.rlo, p.rhi, p.plane, p.pn, p.pd_rel, d, inv, &face);
    if (t < best.t) {
      best.t = t;
      best_face = face;
      best_j = j;
    }
  }
  if (best_j >= 0) {
    const Primitive& p = scene_->primitives[prims_[best_j].index];
    best.primitive = prims_[best_j].index;
    best.normal = faceNormal(best_face, p, d);
  }
  return best;
}

Hit RayCaster::castPixel(int u, int v) const {
  const size_t tile = static_cast<size_t>(v / kTile) * tiles_x_ + u / kTile;
  return cast(direction(u, v), tiles_[tile]);
}

// --- RGB -------------------------------------------------------------------------------------------------------------

void renderRgb(const FrameScene& scene, const Eigen::Isometry3d& pose, const Intrinsics& K, cv::Mat* bgr,
               RayCaster* caster_in) {
  RayCaster local;
  RayCaster& caster = caster_in ? *caster_in : local;
  caster.setup(scene, pose, K);
  bgr->create(K.height, K.width, CV_8UC3);
  const Eigen::Matrix3d R = pose.linear();
  const Vec3 du = R.col(0) / K.fx, dv = R.col(1) / K.fy;  // d(direction)/du, d(direction)/dv
  const Vec3 sun = scene.sun.direction;
  const Vec3 sun_col(1.0, 0.96, 0.88), amb_col(0.92, 0.96, 1.04);
  const Vec3 haze(0.80, 0.85, 0.92);
  const double inv_w = 2.0 / K.width, inv_h = 2.0 / K.height;
  for (int v = 0; v < K.height; ++v) {
    uint8_t* row = bgr->ptr<uint8_t>(v);
    for (int u = 0; u < K.width; ++u) {
      const Vec3 d = caster.direction(u, v);
      const Hit h = caster.castPixel(u, v);
      Vec3 c;
      const double dn = d.norm();
      if (!h.hit()) {
        c = skyColour(d / dn, sun);
      } else {
        Surface q;
        q.p = caster.origin() + h.t * d;
        q.n = h.normal;
        int aa, ab;
        faceCoords(q.p, q.n, &q.a, &q.b, &aa, &ab);
        // Footprint: derivatives of the surface point with respect to the pixel coordinates.
        const double nd = q.n.dot(d);
        const double ndn = std::abs(nd) < 1e-9 ? (nd < 0 ? -1e-9 : 1e-9) : nd;
        const Vec3 pu = h.t * (du - d * (q.n.dot(du) / ndn));
        const Vec3 pv = h.t * (dv - d * (q.n.dot(dv) / ndn));
        q.fa = std::min(4.0, std::abs(pu[aa]) + std::abs(pv[aa]));
        q.fb = std::min(4.0, std::abs(pu[ab]) + std::abs(pv[ab]));
        Vec3 alb(0.5, 0.5, 0.5);
        if (h.primitive == Hit::kRoad) {
          alb = roadAlbedo(scene, q);
        } else {
          const Primitive& pr = scene.primitives[h.primitive];
          switch (pr.material) {
            case Material::kRoad: alb = roadAlbedo(scene, q); break;
            case Material::kSidewalk: alb = sidewalkAlbedo(q); break;
            case Material::kCurb: alb = curbAlbedo(pr, q); break;
            case Material::kRamp: alb = rampAlbedo(pr, q); break;
            case Material::kFacade:
              alb = facadeAlbedo(scene.buildings[pr.style], q,
                                 (q.n.y() < -0.5 && pr.lo.y() >= scene.layout.facade_y - 1e-9) ||
                                     (q.n.y() > 0.5 && pr.hi.y() <= scene.layout.far_facade_y() + 1e-9));
              break;
            case Material::kStairs: alb = stairsAlbedo(pr, q); break;
            case Material::kPole: alb = Vec3(0.22, 0.26, 0.24); break;
            case Material::kPedestrian: alb = pedestrianAlbedo(scene.pedestrians[pr.style], q); break;
          }
        }
        const double diffuse = std::max(0.0, q.n.dot(sun));
        const double ambient = 0.42 + 0.16 * std::max(0.0, q.n.z());
        c = alb.cwiseProduct(amb_col * ambient + sun_col * (0.62 * diffuse));
        const double dist = h.t * dn;
        c = mix(c, haze, 1.0 - expNeg(dist / 220.0));
      }
      const double rx = (u + 0.5) * inv_w - 1.0, ry = ((v + 0.5) * inv_h - 1.0) * (K.height / double(K.width));
      const double vig = 1.0 - 0.22 * (rx * rx + ry * ry);
      for (int ch = 0; ch < 3; ++ch) {
        const double x = c[2 - ch] * vig * 255.0;
        row[3 * u + ch] = static_cast<uint8_t>(x <= 0.0 ? 0 : (x >= 255.0 ? 255 : static_cast<int>(x + 0.5)));
      }
    }
  }
}

// --- Depth -----------------------------------------------------------------------------------------------------------

void renderDepth(const FrameScene& scene, const Eigen::Isometry3d& pose, const Intrinsics& K, cv::Mat* depth,
                 cv::Mat* incidence, RayCaster* caster_in) {
  RayCaster local;
  RayCaster& caster = caster_in ? *caster_in : local;
  caster.setup(scene, pose, K);
  depth->create(K.height, K.width, CV_32FC1);
  if (incidence) incidence->create(K.height, K.width, CV_32FC1);
  for (int v = 0; v < K.height; ++v) {
    float* drow = depth->ptr<float>(v);
    float* irow = incidence ? incidence->ptr<float>(v) : nullptr;
    for (int u = 0; u < K.width; ++u) {
      const Hit h = caster.castPixel(u, v);
      if (!h.hit()) {
        drow[u] = 0.0f;
        if (irow) irow[u] = 0.0f;
        continue;
      }
      drow[u] = static_cast<float>(h.t);
      if (irow) {
        const Vec3 d = caster.direction(u, v);
        irow[u] = static_cast<float>(std::abs(h.normal.dot(d)) / d.norm());
      }
    }
  }
}

}  // namespace synth
}  // namespace uni_nav
