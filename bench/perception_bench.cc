// Frame-to-normals on a 512x424 depth frame (a box on a table, 1 mm noise, made here):
// glide's organized chain (PerceiveCapture) beside the stock-PCL chain (kd-tree statistical
// outlier removal, RANSAC plane, kd-tree Euclidean clustering, voxel grid, k-NN normals,
// all at full density as in PCL's tutorials) in
// the same run. Goal: at most 15 ms per frame on one core. Per-stage times are reported as
// counters (milliseconds per frame); run with --benchmark_repetitions=N for the median.

#include <memory>

#include <benchmark/benchmark.h>

#include <pcl/features/normal_3d.h>
#include <pcl/filters/extract_indices.h>
#include <pcl/filters/statistical_outlier_removal.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/sample_consensus/method_types.h>
#include <pcl/sample_consensus/model_types.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/extract_clusters.h>
#include <pcl/segmentation/sac_segmentation.h>

#include <spdlog/spdlog.h>

#include "io/heap.h"
#include "perception/perception.h"
#include "tests/perception/perception_fixtures.h"

namespace {

const glide::Capture& Frame() {
  static const glide::Capture capture =
      glide::test::RenderBoxCapture(glide::test::BoxOnTable{}, glide::test::LookDown(0.8, 0.35), 0.001, 2024);
  return capture;
}

void BM_GlideOrganizedChain(benchmark::State& state) {
  glide::KeepFreedMemory();  // as glide does
  spdlog::set_level(spdlog::level::warn);
  const glide::Capture& capture = Frame();
  const glide::PerceptionOptions options;
  std::map<std::string, double> stage_seconds;
  long long points = 0;
  for (auto _ : state) {
    const glide::PerceptionResult r = glide::PerceiveCapture(capture, options);
    for (const auto& s : r.stages) stage_seconds[s.stage] += s.seconds;
    points = r.cloud.size();
    benchmark::DoNotOptimize(r.cloud.points.data());
  }
  const auto n = static_cast<double>(state.iterations());
  for (const auto& [stage, seconds] : stage_seconds) state.counters["ms_" + stage] = 1e3 * seconds / n;
  state.counters["points_out"] = static_cast<double>(points);
}
BENCHMARK(BM_GlideOrganizedChain)->Unit(benchmark::kMillisecond)->MinTime(2.0);

// 16 frames of the same box scene, each with its own noise (seeds 2024..2039): fused per pixel
// and perceived. BM_FuseFrames is the fusion alone; BM_GlideOrganizedChain is one frame's chain.
const glide::Capture& SixteenFrames() {
  static const glide::Capture capture = [] {
    glide::Capture c = Frame();
    for (unsigned seed = 2025; seed < 2040; ++seed) {
      c.frames.push_back(
          glide::test::RenderBoxCapture(glide::test::BoxOnTable{}, glide::test::LookDown(0.8, 0.35), 0.001, seed)
              .frames.front());
    }
    return c;
  }();
  return capture;
}

void BM_FuseFrames(benchmark::State& state) {
  glide::KeepFreedMemory();  // as glide does
  const glide::Capture& capture = SixteenFrames();
  for (auto _ : state) {
    const glide::FusedDepth fused = glide::FuseDepthFrames(capture.frames, capture.camera, {});
    benchmark::DoNotOptimize(fused.depth.z.data());
  }
  state.counters["frames"] = static_cast<double>(capture.frames.size());
}
BENCHMARK(BM_FuseFrames)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_GlideFuseAndPerceive16(benchmark::State& state) {
  glide::KeepFreedMemory();  // as glide does
  spdlog::set_level(spdlog::level::warn);
  const glide::Capture& capture = SixteenFrames();
  const glide::PerceptionOptions options;
  long long points = 0;
  for (auto _ : state) {
    const glide::PerceptionResult r = glide::PerceiveCapture(capture, options);
    points = r.cloud.size();
    benchmark::DoNotOptimize(r.cloud.points.data());
  }
  state.counters["points_out"] = static_cast<double>(points);
}
BENCHMARK(BM_GlideFuseAndPerceive16)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_StockPclChain(benchmark::State& state) {
  glide::KeepFreedMemory();  // as glide does
  const glide::Capture& capture = Frame();
  const glide::SurfaceCloud organized = glide::test::ToOrganizedCameraCloud(capture);
  double t_sor = 0, t_voxel = 0, t_plane = 0, t_cluster = 0, t_normals = 0;
  long long points = 0;
  using Clock = std::chrono::steady_clock;
  auto ms = [](Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double, std::milli>(b - a).count(); };
  for (auto _ : state) {
    auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
    for (Eigen::Index i = 0; i < organized.size(); ++i) {
      const Eigen::Vector3f p = organized.points.col(i).cast<float>();
      if (p.allFinite()) cloud->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
    }
    auto t0 = Clock::now();
    auto filtered = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
    pcl::StatisticalOutlierRemoval<pcl::PointXYZ> sor;
    sor.setInputCloud(cloud);
    sor.setMeanK(16);
    sor.setStddevMulThresh(2.0);
    sor.filter(*filtered);
    auto t1 = Clock::now();
    auto t2 = Clock::now();
    pcl::SACSegmentation<pcl::PointXYZ> seg;
    seg.setModelType(pcl::SACMODEL_PLANE);
    seg.setMethodType(pcl::SAC_RANSAC);
    seg.setDistanceThreshold(0.008);
    seg.setMaxIterations(200);
    seg.setInputCloud(filtered);
    auto inliers = std::make_shared<pcl::PointIndices>();
    pcl::ModelCoefficients coefficients;
    seg.segment(*inliers, coefficients);
    auto objects = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
    pcl::ExtractIndices<pcl::PointXYZ> extract;
    extract.setInputCloud(filtered);
    extract.setIndices(inliers);
    extract.setNegative(true);
    extract.filter(*objects);
    auto t3 = Clock::now();
    std::vector<pcl::PointIndices> clusters;
    pcl::EuclideanClusterExtraction<pcl::PointXYZ> ec;
    ec.setInputCloud(objects);
    ec.setSearchMethod(std::make_shared<pcl::search::KdTree<pcl::PointXYZ>>());
    ec.setClusterTolerance(0.01);
    ec.setMinClusterSize(50);
    ec.extract(clusters);
    auto t4 = Clock::now();
    pcl::PointCloud<pcl::Normal> normals;
    if (!clusters.empty()) {
      auto workpiece = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>(*objects, clusters.front().indices);
      auto voxels = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
      pcl::VoxelGrid<pcl::PointXYZ> grid;
      grid.setInputCloud(workpiece);
      grid.setLeafSize(0.004f, 0.004f, 0.004f);
      grid.filter(*voxels);
      t_voxel += ms(t4, Clock::now());
      pcl::NormalEstimation<pcl::PointXYZ, pcl::Normal> ne;
      ne.setInputCloud(voxels);
      ne.setSearchSurface(workpiece);
      ne.setSearchMethod(std::make_shared<pcl::search::KdTree<pcl::PointXYZ>>());
      ne.setKSearch(20);
      ne.compute(normals);
    }
    auto t5 = Clock::now();
    t_sor += ms(t0, t1);
    t_plane += ms(t2, t3);
    t_cluster += ms(t3, t4);
    t_normals += ms(t4, t5);
    points = static_cast<long long>(normals.size());
    benchmark::DoNotOptimize(normals.data());
  }
  const auto n = static_cast<double>(state.iterations());
  state.counters["ms_sor_kdtree"] = t_sor / n;
  state.counters["ms_voxel_grid"] = t_voxel / n;
  state.counters["ms_plane_ransac"] = t_plane / n;
  state.counters["ms_euclidean_kdtree"] = t_cluster / n;
  state.counters["ms_voxel_and_normals_knn"] = t_normals / n;
  state.counters["points_out"] = static_cast<double>(points);
}
BENCHMARK(BM_StockPclChain)->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace
