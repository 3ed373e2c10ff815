#pragma once
/// @file
/// @brief The stereo pipeline's point cloud (pipeline/triangulation.hpp) as PLY vertices
/// (io/ply.hpp): positions in the left rectified or the vehicle frame, grey value, and the
/// standard deviation of the frame's z coordinate from the point's covariance.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

#include <Eigen/Core>

#include "f6d/io/ply.hpp"
#include "f6d/pipeline/triangulation.hpp"

namespace f6d {

/// Frame of the coordinates written by cloudToPly().
enum class CloudFrame { kRectified, kVehicle };

/// @brief The cloud as PLY vertices (grey value; sigma_z = the standard deviation of the
/// frame's z coordinate; the disparity's confidence). `out` is resized.
inline void cloudToPly(const PointCloud& cloud, CloudFrame frame, std::vector<io::PlyPoint>& out) {
  out.resize(cloud.size());
  const Eigen::RowVector3f rz = cloud.R_vehicle_rect.row(2);
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const CloudPoint& c = cloud.points[i];
    io::PlyPoint& q = out[i];
    q.grey = c.grey;
    q.confidence = c.confidence;
    if (frame == CloudFrame::kRectified) {
      q.p = c.p_rect;
      q.sigma_z = std::sqrt(std::max(0.f, c.cov[5]));
    } else {
      q.p = c.p_vehicle;
      q.sigma_z = std::sqrt(std::max(0.f, float(rz * c.covarianceRect() * rz.transpose())));
    }
  }
}

}  // namespace f6d
