// Reading a node's private parameters in one place, with type checks and a refusal of unknown (misspelled) keys.
#pragma once

#include <ros/node_handle.h>

#include <set>
#include <string>
#include <vector>

namespace uni_nav {

class ParamReader {
 public:
  explicit ParamReader(const ros::NodeHandle& private_nh) : nh_(private_nh) {}

  /// Reads ~name into `value` if set; leaves the default otherwise. A value of the wrong type is a problem.
  void get(const std::string& name, double& value);
  void get(const std::string& name, int& value);
  void get(const std::string& name, bool& value);
  void get(const std::string& name, std::string& value);
  void get(const std::string& name, std::vector<std::string>& value);  ///< a list of strings
  /// Reads every parameter of a node's options struct: the names and fields of its visitParams()
  /// (uni_nav/node_options.h), the one list of the node's parameters.
  template <class Options>
  void read(Options& options) {
    options.visitParams([this](const char* name, auto& field) { get(name, field); });
  }
  /// read(options), then every problem: type errors, unknown keys (problems()) and options.validate()'s.
  template <class Options>
  std::vector<std::string> readAndValidate(Options& options) {
    read(options);
    std::vector<std::string> all = problems();
    const std::vector<std::string> invalid = options.validate();
    all.insert(all.end(), invalid.begin(), invalid.end());
    return all;
  }
  /// Marks ~name as known without reading it (read elsewhere, e.g. by diagnostic_updater).
  void allow(const std::string& name) { known_.insert(name); }

  /// Type errors, and every ~parameter set on the server that this node does not know.
  std::vector<std::string> problems() const;

 private:
  bool fetch(const std::string& name, XmlRpc::XmlRpcValue& v);

  ros::NodeHandle nh_;
  std::set<std::string> known_;
  std::vector<std::string> problems_;
};

/// Logs every problem with ROS_FATAL and returns false if there is any: the node then exits with status 1.
bool reportParameterProblems(const std::string& node, const std::vector<std::string>& problems);

}  // namespace uni_nav
