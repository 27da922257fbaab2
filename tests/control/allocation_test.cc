// The per-tick calls allocate nothing: global operator new is replaced in this test
// executable by one that counts.

#include <atomic>
#include <cstdlib>
#include <memory>
#include <new>
#include <utility>

#include <gtest/gtest.h>

#include "control/contact_simulation.h"
#include "control/controller.h"
#include "tests/control/test_meshes.h"

namespace {
std::atomic<long> g_allocations{0};
}  // namespace

// Replacements that allocate with malloc and free with free; GCC (at -O1, where it inlines
// them into gtest's `new TestClass`) takes free for a mismatch of operator new.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void* operator new(std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
#pragma GCC diagnostic pop

namespace glide::control {
namespace {

TEST(Allocation, TheCounterCounts) {
  const long before = g_allocations.load();
  auto p = std::make_unique<double>(1.0);
  EXPECT_EQ(g_allocations.load() - before, 1);
}

TEST(Allocation, ControllerStepAllocatesNothing) {
  static_assert(noexcept(std::declval<ForceController&>().Step(0.0, std::declval<const ForceReading&>(),
                                                               std::declval<const Vector6d&>(), nullptr)));
  for (ControllerKind kind : {ControllerKind::kIntegralAdaptiveAdmittance, ControllerKind::kAdmittance,
                              ControllerKind::kPositionAdaptive, ControllerKind::kVelocityAdaptive}) {
    ControllerOptions options;
    options.kind = kind;
    ForceController controller(options);
    Vector6d desired = Vector6d::Zero();
    desired(2) = 10.0;
    ControlCommand command;
    const long before = g_allocations.load();
    for (int i = 0; i < 1000; ++i) {
      ForceReading reading;
      reading.wrench(2) = i < 900 ? 9.0 + 0.002 * i : std::nan("");  // contact, then a NaN retract
      reading.stamp = i * 0.008;
      controller.Step(i * 0.008, reading, desired, &command);
    }
    EXPECT_EQ(g_allocations.load() - before, 0) << ControllerName(kind);
  }
}

TEST(Allocation, SimulationStepAllocatesNothingOnTheEmbreeMesh) {
  static_assert(noexcept(std::declval<ContactSimulation&>().Step(std::declval<const ToolReference&>())));
  const TriangleMesh mesh = test::DomeMesh({0.0, 0.0, -0.15}, 0.15, 0.6);
  MeshContactSurface dome(mesh);
  ContactSimulation simulation(dome, ControllerOptions{}, SimulationOptions{});
  ToolReference reference;
  reference.position = Eigen::Vector3d(0.0, 0.0, 0.0005);
  simulation.Step(reference);  // first tick sets the robot at rest
  const long before = g_allocations.load();
  for (int i = 0; i < 500; ++i) {
    reference.position.x() = 0.0002 * i;
    simulation.Step(reference);
  }
  EXPECT_EQ(g_allocations.load() - before, 0);
}

}  // namespace
}  // namespace glide::control
