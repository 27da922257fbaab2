#include "surface/mesh_scene.h"

#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <unordered_map>

#include <fmt/format.h>

#include "io/error.h"
#include "io/floating_point.h"

namespace glide {
namespace internal {

TrianglePoint ClosestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                     const Eigen::Vector3d& c) noexcept {
  // Ericson, "Real-Time Collision Detection", section 5.1.5 (Voronoi regions of the triangle).
  const Eigen::Vector3d ab = b - a;
  const Eigen::Vector3d ac = c - a;
  const Eigen::Vector3d ap = p - a;
  const double d1 = ab.dot(ap);
  const double d2 = ac.dot(ap);
  if (d1 <= 0.0 && d2 <= 0.0) return {a, MeshFeature::kVertex, 0};

  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp);
  const double d4 = ac.dot(bp);
  if (d3 >= 0.0 && d4 <= d3) return {b, MeshFeature::kVertex, 1};

  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {
    const double denom = d1 - d3;
    const double v = denom > 0.0 ? d1 / denom : 0.0;
    return {a + v * ab, MeshFeature::kEdge, 0};
  }

  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp);
  const double d6 = ac.dot(cp);
  if (d6 >= 0.0 && d5 <= d6) return {c, MeshFeature::kVertex, 2};

  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {
    const double denom = d2 - d6;
    const double w = denom > 0.0 ? d2 / denom : 0.0;
    return {a + w * ac, MeshFeature::kEdge, 2};
  }

  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
    const double denom = (d4 - d3) + (d5 - d6);
    const double w = denom > 0.0 ? (d4 - d3) / denom : 0.0;
    return {b + w * (c - b), MeshFeature::kEdge, 1};
  }

  const double sum = va + vb + vc;
  if (!(sum > 0.0)) return {a, MeshFeature::kVertex, 0};  // degenerate triangle
  const double denom = 1.0 / sum;
  const double v = vb * denom;
  const double w = vc * denom;
  return {a + ab * v + ac * w, MeshFeature::kFace, 0};
}

}  // namespace internal

namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();

float ToFloatRange(double value) {
  if (!(value < 3.0e38)) return std::numeric_limits<float>::infinity();
  return static_cast<float>(value);
}

void ValidateSceneMesh(const TriangleMesh& mesh, const std::string& what) {
  if (mesh.triangles.cols() == 0 || mesh.vertices.cols() == 0) {
    throw InputError(fmt::format("{}: mesh has no triangles (expected at least one)", what));
  }
  for (Eigen::Index i = 0; i < mesh.vertices.cols(); ++i) {
    if (!mesh.vertices.col(i).allFinite()) {
      throw InputError(fmt::format("{}: vertex {} is not finite (expected finite x, y, z)", what, i));
    }
  }
  const Eigen::Index n_vertices = mesh.vertices.cols();
  for (Eigen::Index f = 0; f < mesh.triangles.cols(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int index = mesh.triangles(k, f);
      if (index < 0 || index >= n_vertices) {
        throw InputError(fmt::format("{}: triangle {} has vertex index {} (expected 0..{})", what, f, index,
                                     n_vertices - 1));
      }
    }
  }
}

void ThrowOnDeviceError(RTCDevice device, const std::string& what, const char* stage) {
  const RTCError error = rtcGetDeviceError(device);
  if (error != RTC_ERROR_NONE) {
    throw Error(fmt::format("{}: Embree failed to {} (error code {})", what, stage, static_cast<int>(error)));
  }
}

}  // namespace

struct MeshScene::Impl {
  TriangleMesh mesh;
  Eigen::Matrix3Xd face_normals;    // 3 x F
  Eigen::Matrix3Xd vertex_normals;  // 3 x V, angle-weighted pseudo-normals
  Eigen::Matrix3Xd edge_normals;    // 3 x 3F, edge k of triangle f at column 3f + k
  std::vector<double> packed;       // 12 x F: vertices a, b, c and the unit normal, contiguous per triangle
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;

  ~Impl() {
    if (scene != nullptr) rtcReleaseScene(scene);
    if (device != nullptr) rtcReleaseDevice(device);
  }

  [[nodiscard]] Eigen::Vector3d Vertex(int f, int k) const { return mesh.vertices.col(mesh.triangles(k, f)); }

  void ComputeNormals() {
    const Eigen::Index n_faces = mesh.triangles.cols();
    face_normals.setZero(3, n_faces);
    vertex_normals.setZero(3, mesh.vertices.cols());
    edge_normals.setZero(3, 3 * n_faces);
    std::unordered_map<std::uint64_t, Eigen::Vector3d> edge_sum;
    edge_sum.reserve(static_cast<std::size_t>(3 * n_faces));
    auto edge_key = [](int i, int j) {
      const auto lo = static_cast<std::uint64_t>(std::min(i, j));
      const auto hi = static_cast<std::uint64_t>(std::max(i, j));
      return (lo << 32U) | hi;
    };
    for (Eigen::Index f = 0; f < n_faces; ++f) {
      const int fi = static_cast<int>(f);
      const Eigen::Vector3d a = Vertex(fi, 0);
      const Eigen::Vector3d b = Vertex(fi, 1);
      const Eigen::Vector3d c = Vertex(fi, 2);
      const Eigen::Vector3d cross = (b - a).cross(c - a);
      const double norm = cross.norm();
      if (!(norm > 0.0)) continue;  // degenerate: contributes nothing
      const Eigen::Vector3d n = cross / norm;
      face_normals.col(f) = n;
      const Eigen::Vector3d corners[3] = {a, b, c};
      for (int k = 0; k < 3; ++k) {
        const Eigen::Vector3d e1 = corners[(k + 1) % 3] - corners[k];
        const Eigen::Vector3d e2 = corners[(k + 2) % 3] - corners[k];
        const double cosine = e1.normalized().dot(e2.normalized());
        const double angle = std::acos(std::clamp(cosine, -1.0, 1.0));
        vertex_normals.col(mesh.triangles(k, f)) += angle * n;
        // try_emplace with Zero: Eigen's default constructor leaves the vector uninitialised.
        auto [it, inserted] = edge_sum.try_emplace(edge_key(mesh.triangles(k, f), mesh.triangles((k + 1) % 3, f)),
                                                   Eigen::Vector3d::Zero());
        it->second += n;
      }
    }
    for (Eigen::Index f = 0; f < n_faces; ++f) {
      for (int k = 0; k < 3; ++k) {
        const auto it = edge_sum.find(edge_key(mesh.triangles(k, f), mesh.triangles((k + 1) % 3, f)));
        Eigen::Vector3d n = it != edge_sum.end() ? it->second : Eigen::Vector3d::Zero();
        const double norm = n.norm();
        edge_normals.col(3 * f + k) = norm > 1e-12 ? Eigen::Vector3d(n / norm) : Eigen::Vector3d(face_normals.col(f));
      }
    }
    for (Eigen::Index v = 0; v < vertex_normals.cols(); ++v) {
      const double norm = vertex_normals.col(v).norm();
      if (norm > 1e-12) vertex_normals.col(v) /= norm;
    }
  }

  [[nodiscard]] Eigen::Vector3d PseudoNormal(int f, MeshFeature feature, int index) const {
    switch (feature) {
      case MeshFeature::kEdge:
        return edge_normals.col(3 * f + index);
      case MeshFeature::kVertex: {
        Eigen::Vector3d n = vertex_normals.col(mesh.triangles(index, f));
        return n.squaredNorm() > 0.0 ? n : Eigen::Vector3d(face_normals.col(f));
      }
      default:
        return face_normals.col(f);
    }
  }
};

namespace {

struct PointQueryState {
  const double* packed = nullptr;  // per triangle: a, b, c, unit normal (12 doubles)
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  double best_squared = kInfinity;
  int best_triangle = -1;
  internal::TrianglePoint best_point;
};

// Embree point-query callback: exact distance to one candidate triangle; shrinks the query
// radius when the triangle is closer, so the BVH traversal prunes (Embree calls it for every candidate in the radius).
// Flattened: ClosestPointOnTriangle is inlined here (GCC keeps it a call otherwise), the
// same arithmetic without a call per candidate, some 80 per query on the bench's sphere.
[[gnu::flatten]] bool ClosestTriangleCallback(RTCPointQueryFunctionArguments* args) {
  auto* state = static_cast<PointQueryState*>(args->userPtr);
  const int f = static_cast<int>(args->primID);
  const double* t = state->packed + 12 * static_cast<std::size_t>(f);
  const Eigen::Map<const Eigen::Vector3d> a(t), b(t + 3), c(t + 6), n(t + 9);
  // Cheap reject: the distance to the triangle is at least the distance to its plane.
  const double plane = n.dot(state->p - a);
  if (plane * plane >= state->best_squared) return false;
  const internal::TrianglePoint candidate = internal::ClosestPointOnTriangle(state->p, a, b, c);
  const double squared = (candidate.point - state->p).squaredNorm();
  if (squared < state->best_squared) {
    state->best_squared = squared;
    state->best_triangle = f;
    state->best_point = candidate;
    // Float radius rounded up a hair so rounding never prunes the true closest triangle.
    const float radius = static_cast<float>(std::sqrt(squared)) * 1.000001F + 1e-9F;
    if (radius < args->query->radius) {
      args->query->radius = radius;
      return true;
    }
  }
  return false;
}

void FillRay(RTCRay& ray, const Eigen::Vector3d& origin, const Eigen::Vector3d& direction, double t_near,
             double t_far) {
  ray.org_x = static_cast<float>(origin.x());
  ray.org_y = static_cast<float>(origin.y());
  ray.org_z = static_cast<float>(origin.z());
  ray.dir_x = static_cast<float>(direction.x());
  ray.dir_y = static_cast<float>(direction.y());
  ray.dir_z = static_cast<float>(direction.z());
  ray.tnear = static_cast<float>(std::max(0.0, t_near));
  ray.tfar = ToFloatRange(t_far);
  ray.time = 0.0F;
  ray.mask = 0xFFFFFFFFU;  // Debian's Embree has ray masks on: without this nothing hits
  ray.id = 0;
  ray.flags = 0;
}

}  // namespace

MeshScene::MeshScene(const TriangleMesh& mesh, const std::string& what) : impl_(std::make_unique<Impl>()) {
  ValidateSceneMesh(mesh, what);
  impl_->mesh = mesh;
  impl_->ComputeNormals();
  impl_->packed.resize(12 * static_cast<std::size_t>(mesh.triangles.cols()));
  for (Eigen::Index f = 0; f < mesh.triangles.cols(); ++f) {
    double* t = impl_->packed.data() + 12 * f;
    for (int k = 0; k < 3; ++k) Eigen::Map<Eigen::Vector3d>(t + 3 * k) = mesh.vertices.col(mesh.triangles(k, f));
    Eigen::Map<Eigen::Vector3d>(t + 9) = impl_->face_normals.col(f);
  }

  impl_->device = rtcNewDevice(nullptr);
  if (impl_->device == nullptr) throw Error(fmt::format("{}: cannot create an Embree device", what));
  impl_->scene = rtcNewScene(impl_->device);
  rtcSetSceneFlags(impl_->scene, RTC_SCENE_FLAG_ROBUST);
  rtcSetSceneBuildQuality(impl_->scene, RTC_BUILD_QUALITY_HIGH);
  RTCGeometry geometry = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_TRIANGLE);
  const auto n_vertices = static_cast<std::size_t>(mesh.vertices.cols());
  const auto n_faces = static_cast<std::size_t>(mesh.triangles.cols());
  // Embree reads 16 bytes past the last vertex: the buffer it allocates is padded for that.
  auto* vertices = static_cast<float*>(rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0,
                                                                RTC_FORMAT_FLOAT3, 3 * sizeof(float), n_vertices));
  auto* indices = static_cast<unsigned*>(rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0,
                                                                  RTC_FORMAT_UINT3, 3 * sizeof(unsigned), n_faces));
  if (vertices == nullptr || indices == nullptr) {
    rtcReleaseGeometry(geometry);
    ThrowOnDeviceError(impl_->device, what, "allocate its buffers");
    throw Error(fmt::format("{}: Embree could not allocate its buffers", what));
  }
  for (std::size_t i = 0; i < n_vertices; ++i) {
    for (int k = 0; k < 3; ++k) vertices[3 * i + k] = static_cast<float>(mesh.vertices(k, static_cast<Eigen::Index>(i)));
  }
  for (std::size_t f = 0; f < n_faces; ++f) {
    for (int k = 0; k < 3; ++k) indices[3 * f + k] = static_cast<unsigned>(mesh.triangles(k, static_cast<Eigen::Index>(f)));
  }
  rtcCommitGeometry(geometry);
  rtcAttachGeometry(impl_->scene, geometry);
  rtcReleaseGeometry(geometry);
  rtcCommitScene(impl_->scene);
  ThrowOnDeviceError(impl_->device, what, "build its BVH");
}

MeshScene::~MeshScene() = default;
MeshScene::MeshScene(MeshScene&&) noexcept = default;
MeshScene& MeshScene::operator=(MeshScene&&) noexcept = default;

const TriangleMesh& MeshScene::mesh() const { return impl_->mesh; }
const Eigen::Matrix3Xd& MeshScene::face_normals() const { return impl_->face_normals; }

std::optional<RayHit> MeshScene::Intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                                           double t_near, double t_far) const noexcept {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit rayhit;
  FillRay(rayhit.ray, origin, direction, t_near, t_far);
  rayhit.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rayhit.hit.primID = RTC_INVALID_GEOMETRY_ID;
  rayhit.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  {
    const ScopedFlushToZero flush_to_zero;
    rtcIntersect1(impl_->scene, &context, &rayhit);
  }
  if (rayhit.hit.geomID == RTC_INVALID_GEOMETRY_ID) return std::nullopt;
  RayHit hit;
  hit.triangle = static_cast<int>(rayhit.hit.primID);
  hit.t = rayhit.ray.tfar;
  hit.point = origin + hit.t * direction;
  hit.normal = impl_->face_normals.col(hit.triangle);
  return hit;
}

bool MeshScene::Occluded(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction, double t_near,
                         double t_far) const noexcept {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRay ray;
  FillRay(ray, origin, direction, t_near, t_far);
  {
    const ScopedFlushToZero flush_to_zero;
    rtcOccluded1(impl_->scene, &context, &ray);
  }
  return ray.tfar < 0.0F;  // Embree sets tfar = -inf on an occluded ray
}

void MeshScene::IntersectBatch(const Eigen::Matrix3Xd& origins, const Eigen::Matrix3Xd& directions,
                               std::vector<std::optional<RayHit>>& out, double t_near, double t_far) const {
  if (origins.cols() != directions.cols()) {
    throw InputError(fmt::format("MeshScene::IntersectBatch: {} origins but {} directions (expected as many)",
                                 origins.cols(), directions.cols()));
  }
  const Eigen::Index n = origins.cols();
  out.assign(static_cast<std::size_t>(n), std::nullopt);
  constexpr Eigen::Index kPacket = 16;
  const Eigen::Index n_packets = (n + kPacket - 1) / kPacket;
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n_packets, 64), [&](const tbb::blocked_range<Eigen::Index>& range) {
    const ScopedFlushToZero flush_to_zero;
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    alignas(64) RTCRayHit16 packet;
    alignas(64) int valid[kPacket];
    for (Eigen::Index block = range.begin(); block != range.end(); ++block) {
      const Eigen::Index first = block * kPacket;
      for (int k = 0; k < kPacket; ++k) {
        const Eigen::Index i = first + k;
        packet.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
        packet.hit.primID[k] = RTC_INVALID_GEOMETRY_ID;
        packet.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
        if (i >= n) {
          valid[k] = 0;
          continue;
        }
        valid[k] = -1;
        packet.ray.org_x[k] = static_cast<float>(origins(0, i));
        packet.ray.org_y[k] = static_cast<float>(origins(1, i));
        packet.ray.org_z[k] = static_cast<float>(origins(2, i));
        packet.ray.dir_x[k] = static_cast<float>(directions(0, i));
        packet.ray.dir_y[k] = static_cast<float>(directions(1, i));
        packet.ray.dir_z[k] = static_cast<float>(directions(2, i));
        packet.ray.tnear[k] = static_cast<float>(std::max(0.0, t_near));
        packet.ray.tfar[k] = ToFloatRange(t_far);
        packet.ray.time[k] = 0.0F;
        packet.ray.mask[k] = 0xFFFFFFFFU;
        packet.ray.id[k] = static_cast<unsigned>(k);
        packet.ray.flags[k] = 0;
      }
      rtcIntersect16(valid, impl_->scene, &context, &packet);
      for (int k = 0; k < kPacket; ++k) {
        const Eigen::Index i = first + k;
        if (i >= n || packet.hit.geomID[k] == RTC_INVALID_GEOMETRY_ID) continue;
        RayHit hit;
        hit.triangle = static_cast<int>(packet.hit.primID[k]);
        hit.t = packet.ray.tfar[k];
        hit.point = origins.col(i) + hit.t * directions.col(i);
        hit.normal = impl_->face_normals.col(hit.triangle);
        out[static_cast<std::size_t>(i)] = hit;
      }
    }
  });
}

ClosestPoint MeshScene::Closest(const Eigen::Vector3d& p, double max_radius) const noexcept {
  ClosestPoint result;
  if (!p.allFinite()) return result;
  PointQueryState state;
  state.packed = impl_->packed.data();
  state.p = p;
  alignas(16) RTCPointQuery query;
  query.x = static_cast<float>(p.x());
  query.y = static_cast<float>(p.y());
  query.z = static_cast<float>(p.z());
  query.time = 0.0F;
  query.radius = ToFloatRange(max_radius);
  alignas(16) RTCPointQueryContext context;
  rtcInitPointQueryContext(&context);
  {
    const ScopedFlushToZero flush_to_zero;  // also over ClosestTriangleCallback, which Embree calls
    rtcPointQuery(impl_->scene, &query, &context, ClosestTriangleCallback, &state);
  }
  if (state.best_triangle < 0) return result;
  const double distance = std::sqrt(state.best_squared);
  if (distance > max_radius) return result;
  result.found = true;
  result.point = state.best_point.point;
  result.distance = distance;
  result.triangle = state.best_triangle;
  result.normal = impl_->face_normals.col(state.best_triangle);
  result.feature = state.best_point.feature;
  result.feature_index = state.best_point.feature_index;
  result.pseudo_normal = impl_->PseudoNormal(state.best_triangle, result.feature, result.feature_index);
  return result;
}

void MeshScene::ClosestBatch(const Eigen::Matrix3Xd& points, std::vector<ClosestPoint>& out, double max_radius) const {
  out.assign(static_cast<std::size_t>(points.cols()), ClosestPoint{});
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, points.cols(), 256),
                    [&](const tbb::blocked_range<Eigen::Index>& range) {
                      for (Eigen::Index i = range.begin(); i != range.end(); ++i) {
                        out[static_cast<std::size_t>(i)] = Closest(points.col(i), max_radius);
                      }
                    });
}

namespace {
double SignedFrom(const ClosestPoint& closest, const Eigen::Vector3d& p) {
  if (!closest.found) return std::numeric_limits<double>::quiet_NaN();
  if (closest.distance == 0.0) return 0.0;
  return (p - closest.point).dot(closest.pseudo_normal) >= 0.0 ? closest.distance : -closest.distance;
}
}  // namespace

double MeshScene::SignedDistance(const Eigen::Vector3d& p, double max_radius) const noexcept {
  return SignedFrom(Closest(p, max_radius), p);
}

Eigen::VectorXd MeshScene::SignedDistanceBatch(const Eigen::Matrix3Xd& points, double max_radius) const {
  Eigen::VectorXd result(points.cols());
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, points.cols(), 256),
                    [&](const tbb::blocked_range<Eigen::Index>& range) {
                      for (Eigen::Index i = range.begin(); i != range.end(); ++i) {
                        result(i) = SignedFrom(Closest(points.col(i), max_radius), points.col(i));
                      }
                    });
  return result;
}

}  // namespace glide
