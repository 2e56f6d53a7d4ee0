#include "uni_nav/policy/topomap_io.h"

#include <dirent.h>

#include <cctype>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace uni_nav {
namespace policy {

cv::Mat readRgb(const std::string& path) {
  cv::Mat bgr = cv::imread(path, cv::IMREAD_COLOR);
  if (bgr.empty()) throw std::runtime_error(path + ": not a readable image");
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return rgb;
}

std::vector<cv::Mat> loadTopomap(const std::string& directory) {
  DIR* dir = ::opendir(directory.c_str());
  if (!dir) throw std::runtime_error(directory + ": cannot open the topological map directory");
  std::map<long, std::string> numbered;
  while (dirent* e = ::readdir(dir)) {
    const std::string name = e->d_name;
    const size_t dot = name.rfind('.');
    if (dot == std::string::npos || dot == 0) continue;
    const std::string stem = name.substr(0, dot), ext = name.substr(dot + 1);
    if (ext != "png" && ext != "jpg" && ext != "jpeg") continue;
    bool digits = true;
    for (char c : stem) digits = digits && std::isdigit(static_cast<unsigned char>(c));
    if (!digits || stem.size() > 9) continue;
    numbered[std::stol(stem)] = name;
  }
  ::closedir(dir);
  if (numbered.empty()) throw std::runtime_error(directory + ": no numbered images (0.png, 1.png, ...)");
  std::vector<cv::Mat> nodes;
  long expected = 0;
  for (const auto& [index, name] : numbered) {
    if (index != expected)
      throw std::runtime_error(directory + ": node " + std::to_string(expected) + " is missing (next is " + name + ")");
    nodes.push_back(readRgb(directory + "/" + name));
    ++expected;
  }
  return nodes;
}

}  // namespace policy
}  // namespace uni_nav
