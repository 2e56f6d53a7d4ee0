#include "uni_nav/cli.h"

#include <gtest/gtest.h>

#include <vector>

namespace uni_nav {
namespace cli {
namespace {

struct Parsed {
  std::string out, input, second;
  std::vector<std::string> tags;
  double rate = 4.0;
  int n = 1;
  int64_t seed = 0;
  bool quiet = false, tum = true;
};

std::optional<int> run(std::vector<const char*> argv, Parsed* p) {
  argv.insert(argv.begin(), "tool");
  Args a("tool", "usage: tool INPUT [SECOND] --out FILE\n");
  a.option("--out", &p->out).option("--rate", &p->rate).option("-n", &p->n).option("--seed", &p->seed);
  a.flag("--quiet", &p->quiet).flag("--no-tum", &p->tum, false).repeated("--tag", &p->tags);
  a.positional("INPUT", &p->input).positional("SECOND", &p->second, false);
  return a.parse(static_cast<int>(argv.size()), argv.data());
}

TEST(Cli, ParsesOptionsFlagsAndPositionals) {
  Parsed p;
  EXPECT_FALSE(run({"in.mcap", "--out", "x", "--rate=2.5", "-n", "7", "--seed", "12345678901", "--quiet", "--no-tum",
                    "__name:=ros_remap", "--tag", "a", "two", "--tag=b"},
                   &p));
  EXPECT_EQ(p.tags, (std::vector<std::string>{"a", "b"}));
  EXPECT_EQ(p.input, "in.mcap");
  EXPECT_EQ(p.second, "two");
  EXPECT_EQ(p.out, "x");
  EXPECT_DOUBLE_EQ(p.rate, 2.5);
  EXPECT_EQ(p.n, 7);
  EXPECT_EQ(p.seed, 12345678901);
  EXPECT_TRUE(p.quiet);
  EXPECT_FALSE(p.tum);
  Parsed q;
  EXPECT_FALSE(run({"in", "--rate", "-1e-3"}, &q));  // a negative value is a value
  EXPECT_DOUBLE_EQ(q.rate, -1e-3);
  EXPECT_EQ(q.second, "");  // optional positional
}

TEST(Cli, HelpIsExitZero) {
  Parsed p;
  EXPECT_EQ(run({"--help"}, &p), kOk);
  EXPECT_EQ(run({"in", "-h", "--bogus"}, &p), kOk);
}

TEST(Cli, EveryUsageErrorIs64) {
  for (const auto& argv : std::vector<std::vector<const char*>>{
           {},                           // INPUT missing
           {"in", "--bogus"},            // unknown option
           {"in", "--out"},              // missing value
           {"in", "--rate", "fast"},     // not a number
           {"in", "--rate", "inf"},      // not finite
           {"in", "--rate", "1.5x"},     // trailing garbage
           {"in", "-n", "2.5"},          // not an integer
           {"in", "-n", "99999999999"},  // out of int's range
           {"in", "--quiet=yes"},        // a flag with a value
           {"in", "two", "three"},       // an extra positional
       }) {
    Parsed p;
    EXPECT_EQ(run(argv, &p), kUsage) << (argv.empty() ? "(none)" : argv.back());
  }
}

TEST(Cli, Conventions) {
  EXPECT_EQ(kOk, 0);
  EXPECT_EQ(kFailure, 1);
  EXPECT_EQ(kBadInput, 2);
  EXPECT_EQ(kUsage, 64);
  Args a("tool", "");
  EXPECT_EQ(a.usage("--out is required"), kUsage);
  EXPECT_EQ(a.fail(kBadInput, "x: unreadable"), kBadInput);
}

TEST(Cli, RestOfThePositionals) {
  std::string first;
  std::vector<std::string> rest;
  bool quiet = false;
  Args a("tool", "usage: tool FIRST [MORE...]\n");
  a.positional("FIRST", &first).positionals("MORE", &rest).flag("--quiet", &quiet);
  std::vector<const char*> argv = {"tool", "a", "b", "--quiet", "c"};
  EXPECT_FALSE(a.parse(static_cast<int>(argv.size()), argv.data()));
  EXPECT_EQ(first, "a");
  EXPECT_EQ(rest, (std::vector<std::string>{"b", "c"}));
  EXPECT_TRUE(quiet);
  std::vector<const char*> none = {"tool", "a"};
  rest.clear();
  EXPECT_FALSE(a.parse(static_cast<int>(none.size()), none.data()));
  EXPECT_TRUE(rest.empty());
  std::vector<const char*> missing = {"tool"};
  EXPECT_EQ(a.parse(static_cast<int>(missing.size()), missing.data()), kUsage);  // FIRST is still required
}

// A tool with commands: cli::command() picks argv[1]; the command's own Args parses argv + 1.
std::optional<int> runCommand(std::vector<const char*> argv, std::string* cmd, Parsed* p) {
  argv.insert(argv.begin(), "tool");
  const int argc = static_cast<int>(argv.size());
  if (auto rc = command("tool", "usage: tool info|cat ...\n", {"info", "cat"}, argc, argv.data(), cmd)) return rc;
  Args a("tool " + *cmd, "usage: tool " + *cmd + " INPUT [--quiet]\n");
  a.flag("--quiet", &p->quiet).positional("INPUT", &p->input);
  if (*cmd == "cat") a.option("--out", &p->out);
  return a.parse(argc - 1, argv.data() + 1);
}

TEST(Cli, Commands) {
  std::string cmd;
  Parsed p;
  EXPECT_FALSE(runCommand({"cat", "in.mcap", "--out=x", "--quiet"}, &cmd, &p));
  EXPECT_EQ(cmd, "cat");
  EXPECT_EQ(p.input, "in.mcap");
  EXPECT_EQ(p.out, "x");
  EXPECT_TRUE(p.quiet);
  Parsed q;
  EXPECT_FALSE(runCommand({"info", "--quiet", "f"}, &cmd, &q));
  EXPECT_EQ(cmd, "info");
  EXPECT_EQ(q.input, "f");
  // --help of the tool and of a command: 0; a missing or unknown command, or a command's usage error: 64.
  for (const char* help : {"--help", "-h", "help"}) EXPECT_EQ(runCommand({help}, &cmd, &p), kOk) << help;
  EXPECT_EQ(runCommand({"info", "--help"}, &cmd, &p), kOk);
  EXPECT_EQ(runCommand({}, &cmd, &p), kUsage);
  EXPECT_EQ(runCommand({"frobnicate", "in"}, &cmd, &p), kUsage);
  EXPECT_EQ(runCommand({"--quiet", "info", "in"}, &cmd, &p), kUsage);  // the command comes first
  EXPECT_EQ(runCommand({"info", "in", "--out", "x"}, &cmd, &p), kUsage);  // --out is cat's only
  EXPECT_EQ(runCommand({"cat"}, &cmd, &p), kUsage);                      // INPUT missing
}

}  // namespace
}  // namespace cli
}  // namespace uni_nav
