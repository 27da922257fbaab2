#pragma once
// What the data behind a distance field observed (docs/method.md, "Observed space"): a voxel
// grid over the field's domain in which each voxel is
//   trusted  within `band_m` of an observed surface point p along its outward normal n and
//            within `lateral_m` of it across (|t| <= band, |d - t n| <= lateral for
//            d = x - p, t = d . n): where Gamma was learned from data;
//   free     seen to be empty: for a depth capture, nearer to the camera than the depth the
//            camera read along the same pixel (by more than `free_margin_m`), for taught
//            contacts and clouds without a camera, up to `shell_height_m` above a surface point
//            along its normal and within max(lateral, shell_lateral_m) across (the side the tool
//            came from, over the whole taught region);
//   unknown  everything else: behind the surface, beyond the silhouette, the band removed
//            with the table, outside the grid.
// Trusted wins where both hold. A third label, the seen surface, marks voxels within the lateral
// radius (at most band_m) of an observed point in every direction, a subset of trusted: where
// the data saw surface itself, what a report judges a field on. A lookup is one index computation and one
// byte: O(1).
// Thread safety: immutable after construction; Classify may be called from any thread.

#include <cstdint>
#include <optional>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "io/capture.h"
#include "io/geometry.h"
#include "surface/distance_field.h"

namespace glide {

struct ObservedSpaceOptions {
  double band_m = 0.01;             // [m] trusted band half-width along the normal
  double lateral_m = 0.0;           // [m] trusted radius across the normal; 0: 1.5 x the median point spacing
  double voxel_m = 0.0;             // [m] voxel edge; 0: max(2 mm, cbrt(domain volume / max_voxels))
  std::int64_t max_voxels = 4000000;  // the grid's size bound (memory: one byte a voxel)
  double free_margin_m = 0.0;       // [m] depth capture: free when nearer than the reading by more than
                                    //     this; 0: 2 voxels + 3 x noise_m
  double noise_m = 0.0;             // [m] the points' noise (the fit's estimate), for the default margin
  double shell_height_m = 0.10;     // [m] without a camera: free up to this above the surface
  double shell_lateral_m = 0.015;   // [m] without a camera the band and the shell reach at least this far across
                                    //     a point's normal (taught strokes lie a centimetre or so apart)

  /// @throws InputError naming the option on a non-finite or out-of-range value.
  void Validate() const;
};

/// The camera a depth capture was taken with: enough to say which surface it could see.
struct ObservingCamera {
  CameraIntrinsics camera;                                      // image size and projection
  Eigen::Isometry3d T_base_camera = Eigen::Isometry3d::Identity();
};

/// A depth frame and its camera: the rays whose free space BuildObservedSpace carves.
struct DepthView {
  const DepthMap& depth;
  ObservingCamera camera;
};

class MeshScene;  // surface/mesh_scene.h

class ObservedSpace {
 public:
  static constexpr std::uint8_t kTrustedBit = 1;
  static constexpr std::uint8_t kFreeBit = 2;
  static constexpr std::uint8_t kSurfaceBit = 4;  // within the lateral radius of an observed point

  /// origin: the grid's lower corner [m] (base frame, axis-aligned); voxel_m > 0; dims > 0;
  /// labels: dims.prod() bytes, x fastest then y then z, each a combination of kTrustedBit,
  /// kFreeBit and kSurfaceBit. @throws InputError on sizes that disagree or values out of range.
  ObservedSpace(Eigen::Vector3d origin, double voxel_m, Eigen::Vector3i dims, std::vector<std::uint8_t> labels,
                std::vector<ObservingCamera> cameras = {});

  /// The label of the voxel holding x; unknown outside the grid or for non-finite x.
  [[nodiscard]] FieldSpace Classify(const Eigen::Vector3d& x) const noexcept {
    const Eigen::Vector3d r = (x - origin_) * inverse_voxel_;
    // Written so that NaN is outside.
    if (!(r.x() >= 0.0 && r.y() >= 0.0 && r.z() >= 0.0 && r.x() < dims_d_.x() && r.y() < dims_d_.y() &&
          r.z() < dims_d_.z())) {
      return FieldSpace::kUnknown;
    }
    const std::uint8_t label = labels_[Index(r)];
    if (label & kTrustedBit) return FieldSpace::kTrusted;
    return (label & kFreeBit) ? FieldSpace::kFree : FieldSpace::kUnknown;
  }

  /// Within the lateral radius of an observed surface point (the seen surface); false outside
  /// the grid.
  [[nodiscard]] bool OnSeenSurface(const Eigen::Vector3d& x) const noexcept {
    const Eigen::Vector3d r = (x - origin_) * inverse_voxel_;
    if (!(r.x() >= 0.0 && r.y() >= 0.0 && r.z() >= 0.0 && r.x() < dims_d_.x() && r.y() < dims_d_.y() &&
          r.z() < dims_d_.z())) {
      return false;
    }
    return (labels_[Index(r)] & kSurfaceBit) != 0;
  }

  [[nodiscard]] const Eigen::Vector3d& origin() const { return origin_; }
  [[nodiscard]] double voxel() const { return voxel_; }
  [[nodiscard]] const Eigen::Vector3i& dims() const { return dims_; }
  [[nodiscard]] const std::vector<std::uint8_t>& labels() const { return labels_; }
  /// The cameras of a depth capture (one per view); empty for taught contacts and clouds.
  [[nodiscard]] const std::vector<ObservingCamera>& cameras() const { return cameras_; }
  /// The first camera (a single-view capture's), or none.
  [[nodiscard]] std::optional<ObservingCamera> camera() const {
    return cameras_.empty() ? std::nullopt : std::optional<ObservingCamera>(cameras_.front());
  }
  /// Voxels labelled `space` (trusted wins over free).
  [[nodiscard]] std::int64_t Count(FieldSpace space) const;

 private:
  // The voxel of grid coordinates r (inside the grid).
  [[nodiscard]] std::size_t Index(const Eigen::Vector3d& r) const noexcept {
    return static_cast<std::size_t>(r.x()) +
           static_cast<std::size_t>(dims_.x()) *
               (static_cast<std::size_t>(r.y()) + static_cast<std::size_t>(dims_.y()) * static_cast<std::size_t>(r.z()));
  }

  Eigen::Vector3d origin_;
  double voxel_;
  double inverse_voxel_;
  Eigen::Vector3i dims_;
  Eigen::Vector3d dims_d_;
  std::vector<std::uint8_t> labels_;
  std::vector<ObservingCamera> cameras_;
};

/// Builds the observed space of `field` from the surface points it was fitted to (base
/// frame, outward unit normals; non-finite points are skipped) over the axis-aligned box of
/// the field's domain (its box and gates). With `views` (one per camera pose of the capture:
/// free where any of them saw through) the free space is carved along each depth frame's rays (the minimum of the readings in a pixel's 3 x 3 neighbourhood, so a voxel
/// near a depth edge takes the nearer side and a scattered dropout is bridged; a pixel with
/// fewer than 5 readings among its nine frees nothing); without it, it is the shell above the
/// surface. @throws InputError on bad options, a cloud without normals or
/// no finite point.
ObservedSpace BuildObservedSpace(const SurfaceCloud& surface, const DistanceField& field,
                                 const ObservedSpaceOptions& options, const std::vector<DepthView>& views);
/// As above with one view or none.
ObservedSpace BuildObservedSpace(const SurfaceCloud& surface, const DistanceField& field,
                                 const ObservedSpaceOptions& options, const DepthView* view = nullptr);

/// Builds the observed space of `field`, fitted to `surface`, and attaches it to the field.
/// With `depth_capture` (the capture whose depth `surface` was perceived from) free space is
/// carved along its rays (T_base_camera identity when it has none): through `fused`, the
/// depth map perception fused from a multi-frame capture (PerceptionResult::depth), or the
/// capture's one frame; without a capture, it is the shell above the surface. `noise_m`:
/// the fit's noise estimate (FitStatistics::scale).
/// @throws InputError for a multi-frame capture without its fused depth map.
void AttachObservedSpace(DistanceField& field, const SurfaceCloud& surface, double noise_m,
                         const Capture* depth_capture, const DepthMap* fused = nullptr,
                         ObservedSpaceOptions options = {});
/// As above with the views given (a multi-view capture's, each with its refined pose); none:
/// the shell above the surface.
void AttachObservedSpace(DistanceField& field, const SurfaceCloud& surface, double noise_m,
                         const std::vector<DepthView>& views, ObservedSpaceOptions options = {});

/// Which of `points` (3 x M, base frame) any of `cameras` saw (VisibleFromCamera of each).
std::vector<bool> VisibleFromCameras(const std::vector<ObservingCamera>& cameras, const MeshScene& mesh,
                                     const Eigen::Matrix3Xd& points, double tolerance_m);

/// Which of `points` (3 x M, base frame) the camera saw: each projects into its image, lies
/// in front of it, and nothing of `mesh` is hit on the ray from the camera's centre toward it
/// before `tolerance_m` short of it (Embree occlusion rays).
std::vector<bool> VisibleFromCamera(const ObservingCamera& camera, const MeshScene& mesh, const Eigen::Matrix3Xd& points,
                                    double tolerance_m);

}  // namespace glide
