#pragma once
// perception/: from a depth frame, a cloud file or taught contacts to surface points with
// outward unit normals in the base frame (docs/perception.md).

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json_fwd.hpp>

#include "io/capture.h"
#include "io/geometry.h"
#include "perception/depth_fusion.h"

namespace glide {

/// Every option of perception, with its default. Lengths in metres, angles in degrees.
struct PerceptionOptions {
  // --- region of interest (base frame for captures, the cloud's own frame for cloud files)
  std::optional<Eigen::Vector3d> roi_min;  // [m] lower corner of an axis-aligned box; both corners or neither
  std::optional<Eigen::Vector3d> roi_max;  // [m] upper corner

  // --- multi-frame captures (depth/): per-pixel robust fusion, see perception/depth_fusion.h
  DepthFusionOptions fusion;

  // --- multi-view captures (views/): each view registered onto the ones before it
  // (point-to-plane, from the recorded extrinsics, in the directions the overlap pins down),
  // then the views merged per voxel
  double registration_max_distance = 0.01;     // [m] ICP correspondences farther apart are not the overlap
  double registration_max_correction = 0.02;   // [m] a correction moving the view's points more is refused
  double registration_max_rotation_deg = 3.0;  // [deg] ... or turning it more

  // --- flying pixels / depth edges (organized input only)
  // A pixel whose depth differs from any valid 8-neighbour by more than edge_jump_ratio * its
  // own depth is dropped (mixed pixels at silhouettes and grazing surfaces). 0 disables.
  double edge_jump_ratio = 0.02;  // [-] relative depth jump

  // --- table plane (RANSAC)
  bool remove_table = true;             // false: no plane search, every valid point is a candidate
  double plane_distance = 0.008;        // [m] inlier band of the table plane; points below it go too
  double min_plane_fraction = 0.10;     // [-] the table must hold at least this share of the points
  // Organized input: a plane holding less than this share of the points is a table only if it
  // fills the frame's bottom rows (a third of their valid pixels) seen from above (its normal
  // within 70 deg of the optical axis): a camera looks down at the table the workpiece stands
  // on. Otherwise (a tunnel's floor seen edge-on, a wall) it is part of the scene and nothing
  // is removed.
  double min_table_majority = 0.5;      // [-]
  int plane_max_iterations = 200;       // RANSAC iterations
  int plane_sample_points = 20000;      // RANSAC runs on at most this many points (a fixed stride)

  // --- workpiece selection (Euclidean clustering; organized: connected components on the pixel grid)
  std::optional<Eigen::Vector3d> seed;  // [m] pick the cluster nearest this point (same frame as roi)
  double cluster_tolerance = 0.01;      // [m] neighbour distance that joins a cluster (organized: at 1 m
                                        //     depth, growing with depth^2 as the pixel footprint does)
  int min_cluster_points = 200;         // smaller clusters are noise

  // --- filters
  int outlier_neighbours = 16;          // statistical outlier removal: k; 0 disables
  double outlier_stddev = 2.0;          // [-] keep points whose mean k-NN distance < mean + this * stddev
  double voxel_size = 0.004;            // [m] output spacing; 0 disables downsampling

  // --- normals
  double normal_smoothing_px = 10.0;        // organized: plane-fit window [px] (half size = floor(this / 2))
  int rim_px = 1;                           // organized: pixels this close (4-steps) to the workpiece's
                                            // silhouette are not output (half-empty windows; mixed
                                            // pixels); 0 keeps them
  int normal_neighbours = 20;               // unorganized: k of the k-NN PCA
  double max_surface_variation = 0.05;      // lambda0 / sum(lambda) of the fitted window (organized) or the
                                            // k-NN PCA (unorganized) above this: unreliable
  double max_view_angle_deg = 80.0;         // normals more oblique to the view ray are flagged unreliable
  std::optional<Eigen::Vector3d> viewpoint; // [m] sensor position for clouds (organized default: origin)

  // --- taught contacts
  double contact_force_threshold = 3.0;    // [N] rows with |F| at or below are out of contact
  double tool_radius = 0.0;                // [m] ball tool radius: surface = centre - radius * n
  double contact_smoothing_radius = 0.005; // [m] normals averaged over contacts this close (0: none)
  double contact_max_spread_deg = 15.0;    // neighbours' normals farther than this from the mean: unreliable

  /// Checks every option. @throws InputError naming the option and the accepted range.
  void Validate() const;
  /// Every option under its field name, in the units above (unset corners and points are
  /// null, set ones [x, y, z]): the provenance of a perception run.
  [[nodiscard]] nlohmann::json ToJson() const;
};

/// How many points one stage kept.
struct StageCount {
  std::string stage;
  long long kept = 0;
  double seconds = 0.0;  // [s] wall time of the stage (since the previous one)
};

/// The supporting plane found by RANSAC, n . x + d = 0, n pointing to the side the objects
/// are on (toward the sensor for organized input). Frame: the one the output cloud is in.
struct TablePlane {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double offset = 0.0;        // d [m]
  long long inliers = 0;
  double inlier_fraction = 0; // of the points the plane was searched among
};

/// One cluster of points above the table, before the workpiece was chosen.
struct ClusterSummary {
  long long points = 0;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();  // [m]
  Eigen::Vector3d extent = Eigen::Vector3d::Zero();    // [m] sides of its axis-aligned bounding box (output frame)
  double max_height = 0.0;   // [m] highest point above the table plane (0 without a plane)
  double min_height = 0.0;   // [m] lowest point above the table plane
};

/// One view of a multi-view capture, as perceived and registered.
struct PerceivedView {
  std::string name;                  // its folder's name
  CameraIntrinsics camera;
  Eigen::Isometry3d T_base_camera = Eigen::Isometry3d::Identity();  // refined: correction * recorded
  Eigen::Isometry3d correction = Eigen::Isometry3d::Identity();     // base frame, onto the views before it
  DepthMap depth;                    // the view's depth map (fused when it has several frames)
  long long points = 0;              // the view's perceived points
  long long overlap = 0;             // of them, within registration_max_distance of the views before it (after)
  double overlap_rms_before_m = 0.0; // point-to-plane distance to the views before it over the overlap: recorded
  double overlap_rms_after_m = 0.0;  // ... and refined pose
  double correction_m = 0.0;         // [m] how far the correction moves the view's points (RMS)
  double correction_deg = 0.0;       // [deg] its rotation angle
  int pinned_directions = 0;         // of the 6 motions, how many the overlap pinned down (the rest: recorded pose)
  bool refined = false;              // false for the first view (the reference) and where refinement was refused
  std::string note;                  // why it was refused

  [[nodiscard]] nlohmann::json ToJson() const;  // every figure above but the depth map
};

struct PerceptionResult {
  SurfaceCloud cloud;                    // unorganized, with normals and `reliable`, base frame
  std::optional<DepthMap> depth;           // multi-frame captures: the fused depth map perceived
  std::optional<DepthFusionStats> fusion;  // multi-frame captures: what the fusion did
  std::vector<PerceivedView> views;        // multi-view captures: each view, registered
  std::vector<StageCount> stages;        // in order
  std::optional<TablePlane> table;       // when a plane was searched and found
  std::vector<ClusterSummary> clusters;  // every cluster >= min_cluster_points, largest first
  int selected_cluster = -1;             // index into clusters
};

/// Depth frame to surface points in the base frame (T_base_camera; identity with a warning
/// when the capture has none). Stages, in order (docs/perception.md): the frames' fusion
/// when there are several (FuseDepthFrames with options.fusion), back-projection (io's
/// BackProjectDepth, with depth_scale, depth_offset_m and undistortion), edge removal, ROI,
/// table RANSAC, organized connected components and workpiece selection, dropout filling
/// and plane-fit normals over pixel windows of the workpiece (one-sided at folds), rim and
/// crease pixels left out, voxel grid, statistical outliers, the base frame.
/// @throws InputError (no valid depth, no plane, no cluster, bad options).
PerceptionResult PerceiveCapture(const Capture& capture, const PerceptionOptions& options);

/// A multi-view capture (capture.views) to surface points: each view perceived as a capture
/// of its own (it must have extrinsics.json); each view after the first registered onto the
/// ones before it (point-to-plane from the recorded extrinsics, correspondences within
/// registration_max_distance, only in the directions the overlap pins down; a correction
/// beyond registration_max_correction or registration_max_rotation_deg, or too little
/// overlap, is refused with a warning and the recorded pose kept); then merged per voxel
/// (docs/perception.md, "Multi-view captures").
/// PerceiveCapture calls it for a capture with views.
/// @throws InputError as PerceiveCapture, naming the view.
PerceptionResult PerceiveViews(const Capture& capture, const PerceptionOptions& options);

/// Cloud file contents to surface points. Organized clouds (height > 1) are treated as a
/// sensor frame seen from `options.viewpoint` (default the origin) and run the organized
/// chain; unorganized ones run the kd-tree chain with k-NN PCA normals, oriented away
/// from the table (outward from the foot of the selected cluster). Output frame = input's.
/// @throws InputError (no finite point, no plane, no cluster, bad options).
PerceptionResult PerceiveCloud(const SurfaceCloud& cloud, const PerceptionOptions& options);

/// Taught contacts to surface points: rows with |F| > contact_force_threshold; normal = the
/// force direction (the surface pushes the tool outward) averaged over contacts within
/// contact_smoothing_radius; point = tool centre - tool_radius * normal.
/// @throws InputError if no row is in contact.
PerceptionResult PerceiveContacts(const std::vector<ContactSample>& contacts, const PerceptionOptions& options);

}  // namespace glide
