#include "uni_nav/ros/params.h"

#include <ros/param.h>
#include <ros/console.h>

namespace uni_nav {

bool ParamReader::fetch(const std::string& name, XmlRpc::XmlRpcValue& v) {
  known_.insert(name);
  return nh_.getParam(name, v);
}

void ParamReader::get(const std::string& name, double& value) {
  XmlRpc::XmlRpcValue v;
  if (!fetch(name, v)) return;
  if (v.getType() == XmlRpc::XmlRpcValue::TypeDouble)
    value = static_cast<double>(v);
  else if (v.getType() == XmlRpc::XmlRpcValue::TypeInt)
    value = static_cast<int>(v);
  else
    problems_.push_back("~" + name + " must be a number");
}

void ParamReader::get(const std::string& name, int& value) {
  XmlRpc::XmlRpcValue v;
  if (!fetch(name, v)) return;
  if (v.getType() == XmlRpc::XmlRpcValue::TypeInt)
    value = static_cast<int>(v);
  else
    problems_.push_back("~" + name + " must be an integer");
}

void ParamReader::get(const std::string& name, bool& value) {
  XmlRpc::XmlRpcValue v;
  if (!fetch(name, v)) return;
  if (v.getType() == XmlRpc::XmlRpcValue::TypeBoolean)
    value = static_cast<bool>(v);
  else
    problems_.push_back("~" + name + " must be true or false");
}

void ParamReader::get(const std::string& name, std::string& value) {
  XmlRpc::XmlRpcValue v;
  if (!fetch(name, v)) return;
  if (v.getType() == XmlRpc::XmlRpcValue::TypeString)
    value = static_cast<std::string>(v);
  else
    problems_.push_back("~" + name + " must be a string");
}

void ParamReader::get(const std::string& name, std::vector<std::string>& value) {
  XmlRpc::XmlRpcValue v;
  if (!fetch(name, v)) return;
  if (v.getType() != XmlRpc::XmlRpcValue::TypeArray) {
    problems_.push_back("~" + name + " must be a list of strings");
    return;
  }
  std::vector<std::string> out;
  for (int i = 0; i < v.size(); ++i) {
    if (v[i].getType() != XmlRpc::XmlRpcValue::TypeString) {
      problems_.push_back("~" + name + "[" + std::to_string(i) + "] must be a string");
      return;
    }
    out.push_back(static_cast<std::string>(v[i]));
  }
  value = out;
}

std::vector<std::string> ParamReader::problems() const {
  std::vector<std::string> out = problems_;
  std::vector<std::string> names;
  if (!ros::param::getParamNames(names)) return out;
  const std::string prefix = nh_.getNamespace() + "/";
  std::set<std::string> reported;
  for (const auto& full : names) {
    if (full.compare(0, prefix.size(), prefix) != 0) continue;
    const std::string key = full.substr(prefix.size(), full.find('/', prefix.size()) - prefix.size());
    if (known_.count(key) == 0 && reported.insert(key).second)
      out.push_back("unknown parameter ~" + key + " (misspelled?)");
  }
  return out;
}

bool reportParameterProblems(const std::string& node, const std::vector<std::string>& problems) {
  if (problems.empty()) return true;
  for (const auto& p : problems) ROS_FATAL("%s: invalid parameter: %s", node.c_str(), p.c_str());
  ROS_FATAL("%s: refusing to start (%zu parameter problem%s)", node.c_str(), problems.size(),
            problems.size() == 1 ? "" : "s");
  return false;
}

}  // namespace uni_nav
