#include "uni_nav/trajectory/npy.h"

#include <cerrno>
#include <cstdio>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

namespace uni_nav {
namespace trajectory {

using mcap::Status;
using mcap::StatusCode;

size_t NpyArray::size() const {
  size_t n = 1;
  for (size_t s : shape) n *= s;
  return n;
}

namespace {

Status bad(const std::string& path, const std::string& why) {
  return Status(StatusCode::kInvalidRecord, path + ": not a readable .npy array: " + why);
}

// The value of 'key': in the header dict, as raw text up to the next top-level ',' or '}'.
bool headerValue(const std::string& h, const std::string& key, std::string* out) {
  const std::string k1 = "'" + key + "'", k2 = "\"" + key + "\"";
  size_t p = h.find(k1);
  if (p == std::string::npos) p = h.find(k2);
  if (p == std::string::npos) return false;
  p = h.find(':', p);
  if (p == std::string::npos) return false;
  ++p;
  int depth = 0;
  size_t e = p;
  for (; e < h.size(); ++e) {
    const char c = h[e];
    if (c == '(' || c == '[') ++depth;
    if (c == ')' || c == ']') --depth;
    if (depth == 0 && (c == ',' || c == '}')) break;
    if (depth < 0) break;
  }
  std::string v = h.substr(p, e - p);
  while (!v.empty() && (v.front() == ' ')) v.erase(v.begin());
  while (!v.empty() && (v.back() == ' ')) v.pop_back();
  *out = v;
  return true;
}

}  // namespace

Status readNpy(const std::string& path, NpyArray* out) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return Status(StatusCode::kIoError, path + ": cannot open: " + std::strerror(errno));
  char magic[8];
  if (!f.read(magic, 8) || std::memcmp(magic, "\x93NUMPY", 6) != 0) return bad(path, "no NUMPY magic");
  const int major = static_cast<unsigned char>(magic[6]);
  uint32_t hlen = 0;
  if (major == 1) {
    unsigned char b[2];
    if (!f.read(reinterpret_cast<char*>(b), 2)) return bad(path, "truncated header");
    hlen = b[0] | (b[1] << 8);
  } else if (major == 2 || major == 3) {
    unsigned char b[4];
    if (!f.read(reinterpret_cast<char*>(b), 4)) return bad(path, "truncated header");
    hlen = b[0] | (b[1] << 8) | (b[2] << 16) | (static_cast<uint32_t>(b[3]) << 24);
  } else {
    return bad(path, "format version " + std::to_string(major));
  }
  if (hlen > (1u << 20)) return bad(path, "header of " + std::to_string(hlen) + " bytes");
  std::string h(hlen, '\0');
  if (!f.read(&h[0], hlen)) return bad(path, "truncated header");
  std::string descr, fortran, shape;
  if (!headerValue(h, "descr", &descr) || !headerValue(h, "fortran_order", &fortran) ||
      !headerValue(h, "shape", &shape))
    return bad(path, "header without descr / fortran_order / shape: " + h);
  if (descr.size() >= 2 && (descr.front() == '\'' || descr.front() == '"')) descr = descr.substr(1, descr.size() - 2);
  if (fortran != "False") return bad(path, "Fortran order is not supported");
  out->dtype = descr;
  out->shape.clear();
  {
    std::string s = shape;
    for (char& c : s)
      if (c == '(' || c == ')' || c == ',') c = ' ';
    std::istringstream in(s);
    long long v;
    while (in >> v) {
      if (v < 0) return bad(path, "negative dimension");
      out->shape.push_back(static_cast<size_t>(v));
    }
    if (!in.eof()) return bad(path, "unreadable shape " + shape);
  }
  size_t item = 0;
  if (descr == "<f4" || descr == "<i4" || descr == "<u4") item = 4;
  else if (descr == "<f8" || descr == "<i8" || descr == "<u8") item = 8;
  else if (descr == "<u2" || descr == "<i2" || descr == "<f2") item = 2;
  else if (descr == "|u1" || descr == "|i1" || descr == "|b1") item = 1;
  else return bad(path, "dtype " + descr + " is not supported (little-endian numbers only)");
  const size_t n = out->size();
  if (n > (size_t(1) << 32)) return bad(path, "array too large");
  std::vector<unsigned char> raw(n * item);
  if (n > 0 && !f.read(reinterpret_cast<char*>(raw.data()), static_cast<std::streamsize>(raw.size())))
    return bad(path, "data shorter than the shape (" + std::to_string(n) + " items of " + descr + ")");
  out->data.resize(n);
  for (size_t i = 0; i < n; ++i) {
    const unsigned char* p = raw.data() + i * item;
    double v = 0;
    if (descr == "<f4") { float x; std::memcpy(&x, p, 4); v = x; }
    else if (descr == "<f8") { std::memcpy(&v, p, 8); }
    else if (descr == "<i4") { int32_t x; std::memcpy(&x, p, 4); v = x; }
    else if (descr == "<u4") { uint32_t x; std::memcpy(&x, p, 4); v = x; }
    else if (descr == "<i8") { int64_t x; std::memcpy(&x, p, 8); v = static_cast<double>(x); }
    else if (descr == "<u8") { uint64_t x; std::memcpy(&x, p, 8); v = static_cast<double>(x); }
    else if (descr == "<u2") { uint16_t x; std::memcpy(&x, p, 2); v = x; }
    else if (descr == "<i2") { int16_t x; std::memcpy(&x, p, 2); v = x; }
    else if (descr == "<f2") {
      uint16_t hbits; std::memcpy(&hbits, p, 2);
      const int e = (hbits >> 10) & 0x1f, m = hbits & 0x3ff;
      const double sgn = (hbits & 0x8000) ? -1.0 : 1.0;
      v = e == 0 ? sgn * std::ldexp(m, -24) : e == 31 ? sgn * (m ? NAN : INFINITY) : sgn * std::ldexp(m + 1024, e - 25);
    }
    else if (descr == "|u1" || descr == "|b1") { v = p[0]; }
    else { v = static_cast<int8_t>(p[0]); }
    out->data[i] = v;
  }
  return Status::ok();
}

Status writeNpy(const std::string& path, const std::vector<size_t>& shape, const float* data) {
  std::string sh = "(";
  size_t n = 1;
  for (size_t i = 0; i < shape.size(); ++i) {
    sh += std::to_string(shape[i]);
    sh += (shape.size() == 1 || i + 1 < shape.size()) ? "," : "";
    if (i + 1 < shape.size()) sh += " ";
    n *= shape[i];
  }
  sh += ")";
  std::string h = "{'descr': '<f4', 'fortran_order': False, 'shape': " + sh + ", }";
  const size_t total = 10 + h.size() + 1;
  h.append((64 - total % 64) % 64, ' ');
  h += '\n';
  const std::string partial = path + ".partial";
  FILE* f = std::fopen(partial.c_str(), "wb");
  if (!f) return Status(StatusCode::kIoError, partial + ": cannot create: " + std::strerror(errno));
  const unsigned char head[10] = {0x93, 'N', 'U', 'M', 'P', 'Y', 1, 0, static_cast<unsigned char>(h.size() & 0xff),
                                  static_cast<unsigned char>(h.size() >> 8)};
  bool ok = std::fwrite(head, 1, 10, f) == 10 && std::fwrite(h.data(), 1, h.size(), f) == h.size();
  if (n > 0) ok = ok && std::fwrite(data, sizeof(float), n, f) == n;
  if (std::fclose(f) != 0 || !ok) return Status(StatusCode::kIoError, partial + ": write failed");
  if (std::rename(partial.c_str(), path.c_str()) != 0)
    return Status(StatusCode::kIoError, "cannot rename " + partial + ": " + std::strerror(errno));
  return Status::ok();
}

}  // namespace trajectory
}  // namespace uni_nav
