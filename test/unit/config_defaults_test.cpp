// Every config/*.yaml lists every parameter of its node, with the default of the node's options struct, and nothing
// else: the names and defaults come from the struct's visitParams() (uni_nav/node_options.h), the same list the node
// reads through ParamReader::read(). A new config file without an entry below fails too.
// UNI_NAV_SOURCE_DIR names the source folder. UNI_NAV_CONFIG_TEST_POLICY (the full build): policy.yaml too.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <dirent.h>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "uni_nav/node_options.h"
#ifdef UNI_NAV_CONFIG_TEST_POLICY
#include "uni_nav/policy/node_options.h"
#endif

namespace uni_nav {
namespace {

std::string sourceDir() {
  const char* d = std::getenv("UNI_NAV_SOURCE_DIR");
  return d ? d : ".";
}

/// Compares each visited field with the YAML file's value; collects every mismatch.
class YamlCheck {
 public:
  explicit YamlCheck(const YAML::Node& yaml) : yaml_(yaml) {}

  template <class T>
  void operator()(const char* name, const T& field) {
    visited_.insert(name);
    const YAML::Node v = yaml_[name];
    if (!v) {
      problems_.push_back(std::string("missing ") + name + " (default " + show(field) + ")");
      return;
    }
    std::string why;
    if (!equal(v, field, &why))
      problems_.push_back(std::string(name) + ": the file says " + YAML::Dump(v) + ", the default is " + show(field) +
                          (why.empty() ? "" : " (" + why + ")"));
  }

  /// Keys of the file the node does not read.
  std::vector<std::string> extra() const {
    std::vector<std::string> out;
    for (const auto& kv : yaml_) {
      const std::string key = kv.first.as<std::string>();
      if (!visited_.count(key)) out.push_back(key);
    }
    return out;
  }
  const std::vector<std::string>& problems() const { return problems_; }
  std::size_t visited() const { return visited_.size(); }

 private:
  static std::string show(double d) {
    std::ostringstream s;
    s << d;
    return s.str();
  }
  static std::string show(int i) { return std::to_string(i); }
  static std::string show(bool b) { return b ? "true" : "false"; }
  static std::string show(const std::string& s) { return "\"" + s + "\""; }
  static std::string show(const std::vector<std::string>& v) {
    std::string out = "[";
    for (const auto& s : v) out += (out.size() > 1 ? ", " : "") + s;
    return out + "]";
  }

  // The types as ParamReader accepts them: a double may be written as an integer; an int must be an integer.
  static bool equal(const YAML::Node& v, double d, std::string* why) {
    try {
      const double got = v.as<double>();
      return std::abs(got - d) <= 1e-12 * std::max(1.0, std::abs(d));
    } catch (const YAML::Exception&) {
      *why = "not a number";
      return false;
    }
  }
  static bool equal(const YAML::Node& v, int i, std::string* why) {
    try {
      return v.as<int>() == i;
    } catch (const YAML::Exception&) {
      *why = "not an integer";
      return false;
    }
  }
  static bool equal(const YAML::Node& v, bool b, std::string* why) {
    try {
      return v.as<bool>() == b;
    } catch (const YAML::Exception&) {
      *why = "not true or false";
      return false;
    }
  }
  static bool equal(const YAML::Node& v, const std::string& s, std::string* why) {
    if (!v.IsScalar()) {
      *why = "not a string";
      return false;
    }
    return v.as<std::string>() == s;
  }
  static bool equal(const YAML::Node& v, const std::vector<std::string>& list, std::string* why) {
    if (!v.IsSequence()) {
      *why = "not a list";
      return false;
    }
    std::vector<std::string> got;
    for (const auto& e : v) got.push_back(e.as<std::string>());
    return got == list;
  }

  YAML::Node yaml_;
  std::set<std::string> visited_;
  std::vector<std::string> problems_;
};

template <class Options>
std::function<std::vector<std::string>(const YAML::Node&)> checker() {
  return [](const YAML::Node& yaml) {
    Options defaults;
    YamlCheck check(yaml);
    defaults.visitParams(check);
    std::vector<std::string> problems = check.problems();
    for (const auto& key : check.extra()) problems.push_back(key + ": not a parameter of the node");
    if (check.visited() == 0) problems.push_back("the options struct lists no parameter");
    return problems;
  };
}

// config file -> the node's options struct; nullptr: not a node's parameter file.
const std::map<std::string, std::function<std::vector<std::string>(const YAML::Node&)>>& configs() {
  static const std::map<std::string, std::function<std::vector<std::string>(const YAML::Node&)>> m = {
      {"deadman_mux.yaml", checker<DeadmanMuxNodeOptions>()},
      {"joystick.yaml", checker<JoystickNodeOptions>()},
      {"waypoint_controller.yaml", checker<WaypointControllerNodeOptions>()},
      {"sim_chair.yaml", checker<SimChairNodeOptions>()},
      {"phone_receiver.yaml", checker<ReceiverOptions>()},
      {"sim_camera.yaml", checker<SimCameraNodeOptions>()},
#ifdef UNI_NAV_CONFIG_TEST_POLICY
      {"policy.yaml", checker<PolicyNodeOptions>()},
#else
      {"policy.yaml", nullptr},  // needs the policy library: checked by the full build
#endif
      // Recording profiles, not node parameters (recording_test checks them against defaultProfile()).
      {"recording_profile.yaml", nullptr},
      {"recording_profile_other_app.yaml", nullptr},
      // visualnav-transformer's process_bags entry for our training bags (check_training_data checks it).
      {"visualnav_process_bags_config.yaml", nullptr},
  };
  return m;
}

std::vector<std::string> yamlFiles(const std::string& dir) {
  std::vector<std::string> out;
  if (DIR* d = ::opendir(dir.c_str())) {
    while (const dirent* e = ::readdir(d)) {
      const std::string n = e->d_name;
      if (n.size() > 5 && n.compare(n.size() - 5, 5, ".yaml") == 0) out.push_back(n);
    }
    ::closedir(d);
  }
  return out;
}

TEST(ConfigDefaults, EveryConfigFileListsEveryParameterWithItsDefault) {
  const std::string dir = sourceDir() + "/config";
  const auto files = yamlFiles(dir);
  ASSERT_GE(files.size(), 6u) << "no config files in " << dir;
  int checked = 0;
  for (const auto& f : files) {
    const auto it = configs().find(f);
    ASSERT_NE(it, configs().end()) << "config/" << f << ": which node's parameters? (add it to configs())";
    if (!it->second) continue;
    const YAML::Node yaml = YAML::LoadFile(dir + "/" + f);
    ASSERT_TRUE(yaml.IsMap()) << f;
    for (const auto& p : it->second(yaml)) ADD_FAILURE() << "config/" << f << ": " << p;
    ++checked;
  }
#ifdef UNI_NAV_CONFIG_TEST_POLICY
  EXPECT_EQ(checked, 6);
#else
  EXPECT_EQ(checked, 5);
#endif
}

// The checker itself: a file that drifted from the struct (a missing key, a changed default, a stale key, a wrong
// type) is reported, each by name.
TEST(ConfigDefaults, DriftIsReported) {
  YAML::Node yaml = YAML::LoadFile(sourceDir() + "/config/deadman_mux.yaml");
  ASSERT_TRUE(checker<DeadmanMuxNodeOptions>()(yaml).empty());
  yaml.remove("joy_timeout");
  yaml["policy_timeout"] = "0.75";
  yaml["inhibit_topic"] = "";
  yaml["enable_button"] = "five";
  const auto problems = checker<DeadmanMuxNodeOptions>()(yaml);
  auto has = [&](const std::string& text) {
    for (const auto& p : problems)
      if (p.find(text) != std::string::npos) return true;
    return false;
  };
  EXPECT_TRUE(has("missing joy_timeout"));
  EXPECT_TRUE(has("policy_timeout: the file says 0.75, the default is 0.5"));
  EXPECT_TRUE(has("inhibit_topic: not a parameter"));
  EXPECT_TRUE(has("enable_button: the file says five"));
  EXPECT_EQ(problems.size(), 4u);
}

// The defaults are valid, except the parameters a user must set.
TEST(ConfigDefaults, DefaultsAreValidButForRequiredParameters) {
  EXPECT_TRUE(JoystickNodeOptions{}.validate().empty());
  EXPECT_TRUE(DeadmanMuxNodeOptions{}.validate().empty());
  EXPECT_TRUE(WaypointControllerNodeOptions{}.validate().empty());
  EXPECT_TRUE(ChairMonitorOptions{}.validate().empty());
  EXPECT_TRUE(SimChairNodeOptions{}.validate().empty());
  const auto replay = ReplayOptions{}.validate();
  ASSERT_EQ(replay.size(), 1u);
  EXPECT_NE(replay[0].find("~file"), std::string::npos);
  const auto receiver = ReceiverOptions{}.validate();
  ASSERT_EQ(receiver.size(), 1u);
  EXPECT_NE(receiver[0].find("~key_file"), std::string::npos);
#ifdef UNI_NAV_CONFIG_TEST_POLICY
  const auto policy = PolicyNodeOptions{}.validate();
  ASSERT_EQ(policy.size(), 1u) << policy.front();
  EXPECT_NE(policy[0].find("~model_file"), std::string::npos);
#endif
}

TEST(ConfigDefaults, NodeOptionsRefuseBadValuesNamingTheParameter) {
  DeadmanMuxNodeOptions mux;
  mux.inhibit_topics = {"camera/stale", ""};
  mux.joy_device = "/dev/input/js0";
  mux.joy_publishers = {"joystick"};
  const auto p = mux.validate();
  ASSERT_EQ(p.size(), 2u);
  EXPECT_NE(p[0].find("~inhibit_topics"), std::string::npos);
  EXPECT_NE(p[1].find("~joy_publishers"), std::string::npos);
  WaypointControllerNodeOptions c;
  c.mode = "pd";
  ASSERT_EQ(c.validate().size(), 1u);
  EXPECT_NE(c.validate()[0].find("~mode"), std::string::npos);
  c.mode = "reference";
  EXPECT_EQ(c.controllerOptions().mode, ControllerMode::kReference);
  JoystickNodeOptions j;
  j.autorepeat_rate = 0;
  ASSERT_EQ(j.validate().size(), 1u);
  EXPECT_NE(j.validate()[0].find("~autorepeat_rate"), std::string::npos);
}

TEST(ConfigDefaults, StopTopicsFoldTheDeprecatedKeyIn) {
  DeadmanMuxNodeOptions o;
  EXPECT_TRUE(o.stopTopics().empty());
  o.inhibit_topics = {"camera/stale", "waypoint_controller/stale", "camera/stale"};
  EXPECT_EQ(o.stopTopics(), (std::vector<std::string>{"camera/stale", "waypoint_controller/stale"}));
  EXPECT_EQ(o.stopTopics("camera/stale"), (std::vector<std::string>{"camera/stale", "waypoint_controller/stale"}));
  EXPECT_EQ(o.stopTopics("old/stop"),
            (std::vector<std::string>{"old/stop", "camera/stale", "waypoint_controller/stale"}));
}

}  // namespace
}  // namespace uni_nav
