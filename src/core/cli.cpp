#include "uni_nav/cli.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>

namespace uni_nav {
namespace cli {

Args::Args(std::string tool, std::string help) : tool_(std::move(tool)), help_(std::move(help)) {}

Args& Args::flag(const std::string& name, bool* out, bool value) {
  specs_.push_back({name, Kind::kFlag, out, value});
  return *this;
}
Args& Args::option(const std::string& name, std::string* out) {
  specs_.push_back({name, Kind::kString, out, false});
  return *this;
}
Args& Args::option(const std::string& name, double* out) {
  specs_.push_back({name, Kind::kDouble, out, false});
  return *this;
}
Args& Args::option(const std::string& name, int* out) {
  specs_.push_back({name, Kind::kInt, out, false});
  return *this;
}
Args& Args::option(const std::string& name, int64_t* out) {
  specs_.push_back({name, Kind::kInt64, out, false});
  return *this;
}
Args& Args::repeated(const std::string& name, std::vector<std::string>* out) {
  specs_.push_back({name, Kind::kRepeated, out, false});
  return *this;
}
Args& Args::positional(const std::string& what, std::string* out, bool required) {
  positionals_.push_back({what, out, required});
  return *this;
}

Args& Args::positionals(const std::string& /*what*/, std::vector<std::string>* out) {
  rest_ = out;
  return *this;
}

bool Args::assign(const Spec& spec, const std::string& value, std::string* why) const {
  char* end = nullptr;
  errno = 0;
  switch (spec.kind) {
    case Kind::kString:
      *static_cast<std::string*>(spec.out) = value;
      return true;
    case Kind::kRepeated:
      static_cast<std::vector<std::string>*>(spec.out)->push_back(value);
      return true;
    case Kind::kDouble: {
      const double d = std::strtod(value.c_str(), &end);
      if (value.empty() || *end != '\0' || !std::isfinite(d) || errno == ERANGE) {
        *why = spec.name + " needs a number (got '" + value + "')";
        return false;
      }
      *static_cast<double*>(spec.out) = d;
      return true;
    }
    case Kind::kInt:
    case Kind::kInt64: {
      const long long n = std::strtoll(value.c_str(), &end, 10);
      const bool fits =
          spec.kind == Kind::kInt64 || (n >= std::numeric_limits<int>::min() && n <= std::numeric_limits<int>::max());
      if (value.empty() || *end != '\0' || errno == ERANGE || !fits) {
        *why = spec.name + " needs an integer (got '" + value + "')";
        return false;
      }
      if (spec.kind == Kind::kInt)
        *static_cast<int*>(spec.out) = static_cast<int>(n);
      else
        *static_cast<int64_t*>(spec.out) = static_cast<int64_t>(n);
      return true;
    }
    case Kind::kFlag:
      break;
  }
  return false;
}

std::optional<int> Args::parse(int argc, const char* const* argv) {
  std::size_t next_positional = 0;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::fputs(help_.c_str(), stdout);
      return kOk;
    }
    if (a.find(":=") != std::string::npos) continue;  // a ROS remapping argument (roslaunch, rostest)
    if (a.size() > 1 && a[0] == '-' && a != "-") {
      std::string value;
      bool has_value = false;
      const std::size_t eq = a.find('=');
      if (a.rfind("--", 0) == 0 && eq != std::string::npos) {
        value = a.substr(eq + 1);
        a = a.substr(0, eq);
        has_value = true;
      }
      const Spec* spec = nullptr;
      for (const auto& s : specs_)
        if (s.name == a) spec = &s;
      if (!spec) return usage("unknown option '" + a + "'");
      if (spec->kind == Kind::kFlag) {
        if (has_value) return usage(a + " takes no value");
        *static_cast<bool*>(spec->out) = spec->value;
        continue;
      }
      if (!has_value) {
        if (i + 1 >= argc) return usage(a + " needs a value");
        value = argv[++i];
      }
      std::string why;
      if (!assign(*spec, value, &why)) return usage(why);
      continue;
    }
    if (next_positional < positionals_.size()) {
      *positionals_[next_positional++].out = a;
    } else if (rest_) {
      rest_->push_back(a);
    } else {
      return usage("unexpected argument '" + a + "'");
    }
  }
  for (std::size_t k = next_positional; k < positionals_.size(); ++k)
    if (positionals_[k].required) return usage(positionals_[k].what + " is required");
  return std::nullopt;
}

int Args::usage(const std::string& message) const {
  std::fprintf(stderr, "%s: %s\n(%s --help)\n", tool_.c_str(), message.c_str(), tool_.c_str());
  return kUsage;
}

int Args::fail(int status, const std::string& message) const {
  std::fprintf(stderr, "%s: %s\n", tool_.c_str(), message.c_str());
  return status;
}

std::optional<int> command(const std::string& tool, const std::string& help, const std::vector<std::string>& commands,
                           int argc, const char* const* argv, std::string* command) {
  const Args reporter(tool, help);
  if (argc < 2) return reporter.usage("a command is required");
  const std::string a = argv[1];
  if (a == "--help" || a == "-h" || a == "help") {
    std::fputs(help.c_str(), stdout);
    return kOk;
  }
  for (const std::string& c : commands)
    if (c == a) {
      *command = a;
      return std::nullopt;
    }
  return reporter.usage("unknown command '" + a + "'");
}

}  // namespace cli
}  // namespace uni_nav
