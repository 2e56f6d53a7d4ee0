// Camera messages to 8-bit RGB images (OpenCV), with a precise reason when they cannot be converted.
#pragma once

#include <sensor_msgs/Image.h>

#include <cstddef>
#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <string>

namespace uni_nav {

/// sensor_msgs/Image in rgb8, bgr8, rgba8, bgra8 or mono8 (any row step) as an RGB CV_8UC3 copy; empty with
/// *why set for another encoding or inconsistent sizes.
cv::Mat rosImageToRgb(const sensor_msgs::Image& msg, std::string* why);

/// A compressed image (JPEG, PNG, ...: sensor_msgs/CompressedImage data) decoded to RGB CV_8UC3; empty with *why
/// set when it does not decode.
cv::Mat compressedToRgb(const uint8_t* data, size_t size, const std::string& format, std::string* why);

}  // namespace uni_nav
