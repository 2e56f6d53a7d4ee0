#include "uni_nav/ros/image_conversion.h"

#include <climits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <utility>
#include <vector>

namespace uni_nav {

cv::Mat rosImageToRgb(const sensor_msgs::Image& msg, std::string* why) {
  static const std::vector<std::pair<std::string, int>> kChannels = {
      {"rgb8", 3}, {"bgr8", 3}, {"rgba8", 4}, {"bgra8", 4}, {"mono8", 1}};
  int channels = 0;
  for (const auto& [name, n] : kChannels)
    if (msg.encoding == name) channels = n;
  if (channels == 0) {
    *why = "unsupported image encoding '" + msg.encoding + "' (rgb8, bgr8, rgba8, bgra8, mono8)";
    return {};
  }
  if (msg.width == 0 || msg.height == 0 || msg.step < msg.width * channels ||
      msg.data.size() < static_cast<size_t>(msg.step) * msg.height) {
    *why = "inconsistent image: " + std::to_string(msg.width) + "x" + std::to_string(msg.height) + " step " +
           std::to_string(msg.step) + " with " + std::to_string(msg.data.size()) + " bytes";
    return {};
  }
  const cv::Mat view(static_cast<int>(msg.height), static_cast<int>(msg.width), CV_8UC(channels),
                     const_cast<uint8_t*>(msg.data.data()), msg.step);
  cv::Mat rgb;
  if (msg.encoding == "rgb8") rgb = view.clone();
  else if (msg.encoding == "bgr8") cv::cvtColor(view, rgb, cv::COLOR_BGR2RGB);
  else if (msg.encoding == "rgba8") cv::cvtColor(view, rgb, cv::COLOR_RGBA2RGB);
  else if (msg.encoding == "bgra8") cv::cvtColor(view, rgb, cv::COLOR_BGRA2RGB);
  else cv::cvtColor(view, rgb, cv::COLOR_GRAY2RGB);
  return rgb;
}

cv::Mat compressedToRgb(const uint8_t* data, size_t size, const std::string& format, std::string* why) {
  cv::Mat bgr;
  try {
    if (size > 0 && size < static_cast<size_t>(INT_MAX))
      bgr = cv::imdecode(cv::Mat(1, static_cast<int>(size), CV_8U, const_cast<uint8_t*>(data)), cv::IMREAD_COLOR);
  } catch (const cv::Exception&) {
    bgr.release();
  }
  if (bgr.empty()) {
    *why = "undecodable compressed image (format '" + format + "', " + std::to_string(size) + " bytes)";
    return {};
  }
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return rgb;
}

}  // namespace uni_nav
