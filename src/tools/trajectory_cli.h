// Value helpers shared by the trajectory tools (uni_recover, uni_eval_traj, uni_da3_synth; their command lines are
// uni_nav::cli::Args): numbers, "a,b,c" lists, NAME=VALUE pairs and the `--set NAME=VALUE` of RecoveryOptions.
#pragma once

#include "../trajectory/backend_util.h"
#include <sys/resource.h>

#include <cstdlib>
#include <string>
#include <vector>

#include "uni_nav/trajectory/pipeline.h"

namespace uni_nav {
namespace trajectory {
namespace cli {

inline bool number(const std::string& s, double* out) {
  char* end = nullptr;
  *out = std::strtod(s.c_str(), &end);
  return !s.empty() && *end == '\0';
}

inline bool integer(const std::string& s, long long* out) {
  char* end = nullptr;
  *out = std::strtoll(s.c_str(), &end, 10);
  return !s.empty() && *end == '\0';
}

/// "1,2.5,3" -> numbers; false for anything else.
inline bool numbers(const std::string& s, std::vector<double>* out) {
  out->clear();
  size_t a = 0;
  while (a <= s.size()) {
    const size_t b = std::min(s.find(',', a), s.size());
    double v;
    if (!number(s.substr(a, b - a), &v)) return false;
    out->push_back(v);
    a = b + 1;
  }
  return true;
}

/// "NAME=VALUE" -> (NAME, VALUE); false without '='.
inline bool keyValue(const std::string& s, std::string* k, std::string* v) {
  const size_t eq = s.find('=');
  if (eq == std::string::npos || eq == 0) return false;
  *k = s.substr(0, eq);
  *v = s.substr(eq + 1);
  return true;
}

/// --set NAME=VALUE into options; false with *error.
inline bool setOption(const std::string& text, RecoveryOptions* o, std::string* error) {
  std::string k, v;
  if (!keyValue(text, &k, &v)) {
    *error = "--set needs NAME=VALUE";
    return false;
  }
  return o->set(k, v, error);
}

/// Every problem of validate() as one line.
inline std::string joined(const std::vector<std::string>& v) { return joinProblems(v); }

inline long peakRssMiB() {
  struct rusage ru {};
  ::getrusage(RUSAGE_SELF, &ru);
  return ru.ru_maxrss / 1024;
}

}  // namespace cli
}  // namespace trajectory
}  // namespace uni_nav
