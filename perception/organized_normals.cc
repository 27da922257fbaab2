// Organized normals: least-squares planes over pixel windows with one-sided windows at folds.

#include "perception/organized_normals.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <pcl/common/eigen.h>
#include <pcl/features/integral_image2D.h>

namespace glide::internal {
namespace {

struct WindowFit {
  bool ok = false;
  double residual = std::numeric_limits<double>::infinity();  // lambda0: mean squared distance to the plane [m^2]
  double variation = 0.0;                                      // lambda0 / trace
  double offset2 = 0.0;  // squared distance of the pixel itself from the plane [m^2]
  Eigen::Vector3f normal = Eigen::Vector3f::Zero();
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();  // centroid of the window's pixels [m]
};

// Covariance of `count` points from their mean and the sum of their outer products.
Eigen::Matrix3f Covariance(const Eigen::Vector3d& mean, const Eigen::Matrix3d& second, unsigned count) {
  return (second / count - mean * mean.transpose()).cast<float>();
}

}  // namespace

void EstimateOrganizedNormals(const pcl::PointCloud<pcl::PointXYZ>& cloud, const OrganizedNormalOptions& options,
                              pcl::PointCloud<pcl::Normal>& normals) {
  const int w = static_cast<int>(cloud.width);
  const int h = static_cast<int>(cloud.height);
  constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
  normals = pcl::PointCloud<pcl::Normal>(cloud.width, cloud.height, pcl::Normal(kNaN, kNaN, kNaN, kNaN));
  normals.is_dense = false;
  if (w == 0 || h == 0) return;

  // PointXYZ is 4 floats (x, y, z, padding); the integral image counts finite elements only.
  constexpr unsigned kStride = sizeof(pcl::PointXYZ) / sizeof(float);
  pcl::IntegralImage2D<float, 3> integral(true);
  integral.setInput(reinterpret_cast<const float*>(cloud.data()), cloud.width, cloud.height, kStride,
                    kStride * cloud.width);

  const int r = std::max(1, options.half_window);
  const int side = 2 * r + 1;
  const unsigned min_count = std::max(6u, static_cast<unsigned>(side * side / 4));

  // Plane fit over the window of half size r centred at (cu, cv), clipped to the image.
  // Without `with_normal` only the residual (the smallest eigenvalue) is computed.
  auto fit = [&](int cu, int cv, const Eigen::Vector3d& pixel, bool with_normal) {
    WindowFit f;
    const int u0 = std::max(0, cu - r);
    const int v0 = std::max(0, cv - r);
    const int u1 = std::min(w - 1, cu + r);
    const int v1 = std::min(h - 1, cv + r);
    if (u0 > u1 || v0 > v1) return f;
    const auto uw = static_cast<unsigned>(u1 - u0 + 1);
    const auto vh = static_cast<unsigned>(v1 - v0 + 1);
    const unsigned count = integral.getFiniteElementsCount(u0, v0, uw, vh);
    if (count < min_count) return f;
    const Eigen::Vector3d mean = integral.getFirstOrderSum(u0, v0, uw, vh) / count;
    const auto s = integral.getSecondOrderSum(u0, v0, uw, vh);  // xx xy xz yy yz zz
    Eigen::Matrix3d second;
    second << s[0], s[1], s[2], s[1], s[3], s[4], s[2], s[4], s[5];
    const Eigen::Matrix3f cov = Covariance(mean, second, count);
    const float trace = cov.trace();
    if (!(trace > 0.0f)) return f;
    float lambda0 = 0.0f;
    Eigen::Vector3f normal = Eigen::Vector3f::Zero();
    if (with_normal) {
      pcl::eigen33(cov, lambda0, normal);
      if (!normal.allFinite()) return f;
    } else {
      Eigen::Vector3f eigenvalues;
      pcl::eigen33(cov, eigenvalues);  // ascending
      lambda0 = eigenvalues.minCoeff();
      if (!std::isfinite(lambda0)) return f;
    }
    f.ok = true;
    const double offset = normal.cast<double>().dot(pixel - mean);
    f.residual = std::max(0.0f, lambda0);
    f.offset2 = offset * offset;
    f.variation = std::max(0.0f, lambda0) / trace;
    f.normal = normal;
    f.mean = mean;
    return f;
  };

  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * w + u;
      const pcl::PointXYZ& p = cloud[i];
      if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) continue;
      const Eigen::Vector3d pixel = p.getVector3fMap().cast<double>();
      const WindowFit centred = fit(u, v, pixel, true);
      // One-sided windows: shifted by half the window's half size (the pixel well inside) and
      // by the whole half size (the pixel on the border), toward each of the 8 directions.
      // The centred window straddles a fold when one of them fits far better (residuals
      // first, which is all most pixels need); the one used is then the one-sided window
      // whose plane also passes closest to the pixel.
      const int shifts[2] = {std::max(1, r / 2), r};
      auto for_each_side = [&](auto&& visit) {
        for (const int shift : shifts) {
          for (int dv = -1; dv <= 1; ++dv) {
            for (int du = -1; du <= 1; ++du) {
              if (du != 0 || dv != 0) visit(u + du * shift, v + dv * shift);
            }
          }
        }
      };
      double lowest = std::numeric_limits<double>::infinity();
      for_each_side([&](int cu, int cv) {
        const WindowFit f = fit(cu, cv, pixel, false);
        if (f.ok) lowest = std::min(lowest, f.residual);
      });
      const bool fold = !centred.ok || centred.residual > kFoldResidualRatio * lowest;
      WindowFit best_side;
      if (fold) {
        for_each_side([&](int cu, int cv) {
          const WindowFit f = fit(cu, cv, pixel, true);
          if (f.ok && (!best_side.ok || f.residual + f.offset2 < best_side.residual + best_side.offset2)) best_side = f;
        });
      }
      const bool use_centred = centred.ok && (!best_side.ok || !fold);
      const WindowFit& chosen = use_centred ? centred : best_side;
      if (!chosen.ok) continue;
      Eigen::Vector3f n = chosen.normal.normalized();
      if (!use_centred) {
        // The one-sided window's plane is the face's plane about that window's centroid, r
        // pixels away on a curved face. Refit over the pixels of the centred window that lie
        // on it (within kInlierSigmas of its rms residual): the same face, now around the
        // pixel itself.
        const double limit = kInlierSigmas * std::sqrt(chosen.residual);
        const Eigen::Vector3d plane_normal = chosen.normal.cast<double>();
        Eigen::Vector3d sum = Eigen::Vector3d::Zero();
        Eigen::Matrix3d sum2 = Eigen::Matrix3d::Zero();
        unsigned count = 0;
        for (int y = std::max(0, v - r); y <= std::min(h - 1, v + r); ++y) {
          for (int x = std::max(0, u - r); x <= std::min(w - 1, u + r); ++x) {
            const pcl::PointXYZ& q = cloud[static_cast<std::size_t>(y) * w + x];
            if (!std::isfinite(q.x) || !std::isfinite(q.y) || !std::isfinite(q.z)) continue;
            const Eigen::Vector3d qd = q.getVector3fMap().cast<double>();
            if (std::abs(plane_normal.dot(qd - chosen.mean)) > limit) continue;
            sum += qd;
            sum2 += qd * qd.transpose();
            ++count;
          }
        }
        if (count >= min_count) {
          const Eigen::Vector3d m = sum / count;
          const Eigen::Matrix3f cov = Covariance(m, sum2, count);
          float lambda0 = 0.0f;
          Eigen::Vector3f refit;
          pcl::eigen33(cov, lambda0, refit);
          if (refit.allFinite() && refit.norm() > 0.5f) n = refit.normalized();
        }
      }
      if (n.dot(-p.getVector3fMap()) < 0.0f) n = -n;  // toward the sensor at the origin
      pcl::Normal& out = normals[i];
      out.normal_x = n.x();
      out.normal_y = n.y();
      out.normal_z = n.z();
      out.curvature = static_cast<float>(chosen.variation);
    }
  }
}

}  // namespace glide::internal
