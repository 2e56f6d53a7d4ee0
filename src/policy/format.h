// printf-style formatting into a std::string for the policy core's messages (internal header).
#pragma once

#include <algorithm>
#include <cstdio>
#include <string>

namespace uni_nav {
namespace policy {
namespace detail {

template <typename... Args>
std::string format(const char* fmt, Args... args) {
  char buf[320];
  const int n = std::snprintf(buf, sizeof(buf), fmt, args...);
  if (n < 0) return fmt;
  return std::string(buf, static_cast<size_t>(std::min<int>(n, static_cast<int>(sizeof(buf)) - 1)));
}

}  // namespace detail
}  // namespace policy
}  // namespace uni_nav
