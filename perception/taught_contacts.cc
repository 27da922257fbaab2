// Taught contacts to surface points (docs/perception.md, "Taught contacts").

#include <cmath>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include "io/error.h"
#include "perception/perception.h"
#include "perception/stage_log_internal.h"

namespace glide {

PerceptionResult PerceiveContacts(const std::vector<ContactSample>& contacts, const PerceptionOptions& options) {
  options.Validate();
  PerceptionResult result;
  internal::StageRecorder rec(result.stages);
  rec("contacts_read", static_cast<long long>(contacts.size()));

  // In contact: |F| above the threshold. The surface pushes the tool outward, so the force
  // direction is the outward normal.
  std::vector<Eigen::Vector3d> centres;
  std::vector<Eigen::Vector3d> directions;
  for (const auto& c : contacts) {
    if (!c.p_base_tool.allFinite() || !c.f_surface.allFinite()) {
      throw InputError(fmt::format("contacts: the row at t = {} s has a non-finite position or force", c.t));
    }
    const double force = c.f_surface.norm();
    if (force > options.contact_force_threshold) {
      centres.push_back(c.p_base_tool);
      directions.push_back(c.f_surface / force);
    }
  }
  rec("in_contact", static_cast<long long>(centres.size()));
  if (centres.empty()) {
    throw InputError(fmt::format("contacts: no row of {} is in contact (none has |F| > {} N, the contact force threshold)",
                                 contacts.size(), options.contact_force_threshold));
  }

  // Smooth the normals: Gaussian-weighted mean direction over contacts within contact_smoothing_radius of the
  // tool centre (kd-tree radius search). A contact is reliable when its neighbourhood agrees
  // (every neighbour within contact_max_spread_deg of the mean) and has at least 3 members.
  const std::size_t n = centres.size();
  std::vector<Eigen::Vector3d> smoothed = directions;
  std::vector<std::uint8_t> reliable(n, 1);
  if (options.contact_smoothing_radius > 0.0) {
    auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
    for (const auto& p : centres) cloud->push_back(pcl::PointXYZ(static_cast<float>(p.x()), static_cast<float>(p.y()),
                                                                 static_cast<float>(p.z())));
    pcl::KdTreeFLANN<pcl::PointXYZ> tree;
    tree.setInputCloud(cloud);
    const double sigma = 0.5 * options.contact_smoothing_radius;
    const double two_sigma2 = 2.0 * sigma * sigma;  // radiusSearch returns squared distances
    const double cos_spread = std::cos(options.contact_max_spread_deg * M_PI / 180.0);
    pcl::Indices neighbours;
    std::vector<float> distances;
    for (std::size_t i = 0; i < n; ++i) {
      tree.radiusSearch((*cloud)[i], options.contact_smoothing_radius, neighbours, distances);
      // Gaussian weights (sigma = radius / 2): far neighbours on a curved surface bias the mean.
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      for (std::size_t k = 0; k < neighbours.size(); ++k) {
        sum += std::exp(-distances[k] / two_sigma2) * directions[static_cast<std::size_t>(neighbours[k])];
      }
      if (sum.norm() < 1e-9) {
        reliable[i] = 0;  // opposing forces cancel: keep the raw direction, distrust it
        continue;
      }
      smoothed[i] = sum.normalized();
      bool agree = neighbours.size() >= 3;
      for (auto j : neighbours) agree = agree && directions[static_cast<std::size_t>(j)].dot(smoothed[i]) >= cos_spread;
      reliable[i] = agree ? 1 : 0;
    }
  } else {
    spdlog::debug("perceive: contact normal smoothing is off");
  }

  SurfaceCloud& out = result.cloud;
  out.points.resize(3, static_cast<Eigen::Index>(n));
  out.normals.resize(3, static_cast<Eigen::Index>(n));
  out.reliable = reliable;
  out.width = static_cast<int>(n);
  out.height = 1;
  for (std::size_t i = 0; i < n; ++i) {
    const auto k = static_cast<Eigen::Index>(i);
    out.normals.col(k) = smoothed[i];
    out.points.col(k) = centres[i] - options.tool_radius * smoothed[i];
  }
  rec("output", static_cast<long long>(n));
  return result;
}

}  // namespace glide
