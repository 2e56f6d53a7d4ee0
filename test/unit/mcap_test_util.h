// Small helpers shared by the MCAP tests that compare against JSON expectations written by test/mcap/js.
#pragma once

#include <nlohmann/json.hpp>

#include <cstdint>
#include <string>

namespace uni_nav {
namespace mcap {
namespace test {

/// Lowercase hex of bytes (the expectations' `data_hex`).
inline std::string hex(const uint8_t* p, uint64_t n) {
  static const char* d = "0123456789abcdef";
  std::string s(n * 2, '0');
  for (uint64_t i = 0; i < n; ++i) {
    s[2 * i] = d[p[i] >> 4];
    s[2 * i + 1] = d[p[i] & 15];
  }
  return s;
}

/// A 64-bit value written as a decimal string (times, counts above 2^53) or a JSON number.
inline uint64_t u64(const nlohmann::json& j) {
  return j.is_string() ? std::stoull(j.get<std::string>()) : j.get<uint64_t>();
}

}  // namespace test
}  // namespace mcap
}  // namespace uni_nav
