// The command line of every C++ tool: one parser, one exit-status convention (README.md, "Conventions"). ROS-free.
//
//   uni_nav::cli::Args args("uni_tool", kHelp);
//   args.option("--out", &out).option("--rate", &rate).flag("--quiet", &quiet).positional("INPUT", &input);
//   if (auto rc = args.parse(argc, argv)) return *rc;   // --help (0) or a usage error (64), already reported
//   if (out.empty()) return args.usage("--out is required");
//
// A tool with commands (`uni_mcap info FILE --json`) picks the command with cli::command() and parses the rest with
// an Args of the command's own (named "tool CMD", with the command's help) from argv + 1:
//
//   std::string cmd;
//   if (auto rc = uni_nav::cli::command("uni_tool", kHelp, {"info", "cat"}, argc, argv, &cmd)) return *rc;
//   uni_nav::cli::Args args("uni_tool " + cmd, kInfoHelp);
//   ...
//   if (auto rc = args.parse(argc - 1, argv + 1)) return *rc;
//
// Options take their value as the next argument or after '=' (--rate 4, --rate=4). Numbers must parse completely
// and be finite; integers must be integers. ROS remapping arguments (name:=value, as roslaunch passes) are skipped.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace uni_nav {
namespace cli {

/// Exit status of every tool.
enum Exit : int {
  kOk = 0,        ///< done (also: the input was damaged but everything readable was processed)
  kFailure = 1,   ///< the work failed (a write error, nothing to produce, ...)
  kBadInput = 2,  ///< an input cannot be read or is not what it must be
  kUsage = 64,    ///< the command line is wrong (EX_USAGE of sysexits.h)
};

class Args {
 public:
  /// `tool` names the program in messages; `help` is printed on stdout for --help / -h.
  Args(std::string tool, std::string help);

  Args& flag(const std::string& name, bool* out, bool value = true);  ///< `name` sets *out = value
  Args& option(const std::string& name, std::string* out);
  Args& option(const std::string& name, double* out);   ///< a finite number
  Args& option(const std::string& name, int* out);      ///< an integer in int's range
  Args& option(const std::string& name, int64_t* out);  ///< an integer
  /// An option that may be given several times; every value is appended.
  Args& repeated(const std::string& name, std::vector<std::string>* out);
  /// The next positional argument; `required` ones must be present. Extra positionals are a usage error.
  Args& positional(const std::string& what, std::string* out, bool required = true);
  /// Every positional argument after those of positional(): appended to *out (none is no error; check after parse).
  Args& positionals(const std::string& what, std::vector<std::string>* out);

  /// Parses argv. std::nullopt: go on. Otherwise the exit status to return now, already reported: kOk after
  /// --help / -h (the help text on stdout), kUsage after an unknown option, a missing or malformed value, a missing
  /// or extra positional argument ("tool: why" and "(tool --help)" on stderr).
  std::optional<int> parse(int argc, const char* const* argv);
  std::optional<int> parse(int argc, char** argv) { return parse(argc, const_cast<const char* const*>(argv)); }

  /// For checks after parse(): "tool: message" and "(tool --help)" on stderr; returns kUsage.
  int usage(const std::string& message) const;
  /// "tool: message" on stderr; returns `status` (kFailure or kBadInput).
  int fail(int status, const std::string& message) const;
  const std::string& tool() const { return tool_; }

 private:
  enum class Kind { kFlag, kString, kDouble, kInt, kInt64, kRepeated };
  struct Spec {
    std::string name;
    Kind kind;
    void* out;
    bool value;
  };
  struct Positional {
    std::string what;
    std::string* out;
    bool required;
  };
  bool assign(const Spec& spec, const std::string& value, std::string* why) const;

  std::string tool_, help_;
  std::vector<Spec> specs_;
  std::vector<Positional> positionals_;
  std::vector<std::string>* rest_ = nullptr;
};

/// The command of a tool with commands: argv[1]. std::nullopt with *command set when it is one of `commands`;
/// otherwise the exit status to return now, already reported: kOk after --help / -h / help (`help` on stdout),
/// kUsage when there is no command or an unknown one ("tool: why" and "(tool --help)" on stderr).
std::optional<int> command(const std::string& tool, const std::string& help, const std::vector<std::string>& commands,
                           int argc, const char* const* argv, std::string* command);
inline std::optional<int> command(const std::string& tool, const std::string& help,
                                  const std::vector<std::string>& commands, int argc, char** argv,
                                  std::string* command) {
  return cli::command(tool, help, commands, argc, const_cast<const char* const*>(argv), command);
}

}  // namespace cli
}  // namespace uni_nav
