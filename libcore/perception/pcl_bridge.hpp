// The only place histpol calls PCL. Debian's PCL is built for generic x86-64, and PCL's point
// clouds carry Eigen-aligned members whose layout depends on the SIMD flags; this file is
// compiled with PCL's flags and exposes plain std types only, so the rest of histpol can use
// -march=native safely.
#pragma once

#include <array>
#include <vector>

namespace histpol::perception::pcl_bridge {

// Plane ax + by + cz + d = 0 fitted by RANSAC to xyz points (flat, 3 floats per point).
struct Plane {
  std::array<double, 4> coefficients{};
  std::vector<int> inliers;
};
Plane fit_plane_ransac(const std::vector<float>& xyz, double distance_threshold, int max_iterations);

// Euclidean clusters of xyz points: lists of point indices.
std::vector<std::vector<int>> euclidean_clusters(const std::vector<float>& xyz, double tolerance, int min_size);

// VoxelGrid downsampling of xyzrgb points (6 floats per point, rgb in [0, 1]).
std::vector<float> voxel_downsample(const std::vector<float>& xyzrgb, double leaf);

}  // namespace histpol::perception::pcl_bridge
