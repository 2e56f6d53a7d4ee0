// Topological maps on disk: a directory of numbered images 0.png, 1.png, ... along the route (the reference's
// layout), optionally with topomap.yaml written by uni_topomap (source, spacing, capture stamps, positions).
#pragma once

#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

namespace uni_nav {
namespace policy {

/// The node images (RGB) of a map directory, node 0 first. Throws std::runtime_error naming the directory/file
/// (missing directory, no numbered images, a gap in the numbering, an unreadable image).
std::vector<cv::Mat> loadTopomap(const std::string& directory);

/// Reads an image file as RGB; throws std::runtime_error naming the file.
cv::Mat readRgb(const std::string& path);

}  // namespace policy
}  // namespace uni_nav
