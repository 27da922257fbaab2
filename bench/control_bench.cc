// ControlStep/<controller>: one ForceController::Step (goal < 200 ns).
// SimulatedTick/<surface>: one ContactSimulation::Step, sensor, controller and the contact
// query (the Embree closest-point query on a dome mesh, or the analytic sphere).

#include <cmath>
#include <string>

#include <benchmark/benchmark.h>

#include "control/contact_simulation.h"
#include "control/controller.h"
#include "surface/mesh_scene.h"
#include "tests/control/test_meshes.h"

namespace glide::control {
namespace {

void ControlStep(benchmark::State& state, ControllerKind kind) {
  ControllerOptions options;
  options.kind = kind;
  ForceController controller(options);
  Vector6d desired = Vector6d::Zero();
  desired(2) = 10.0;
  ForceReading reading;
  ControlCommand command;
  double t = 0.0;
  for (auto _ : state) {
    // A press near the set point with a little variation, fresh every tick.
    reading.wrench(2) = 10.0 + 0.3 * std::sin(t * 50.0);
    reading.stamp = t;
    benchmark::DoNotOptimize(controller.Step(t, reading, desired, &command));
    benchmark::DoNotOptimize(command);
    t += options.period;
    if (t > 1e4) t = 0.0;
  }
}

BENCHMARK_CAPTURE(ControlStep, iaac, ControllerKind::kIntegralAdaptiveAdmittance)->Name("ControlStep/iaac");
BENCHMARK_CAPTURE(ControlStep, admittance, ControllerKind::kAdmittance)->Name("ControlStep/admittance");
BENCHMARK_CAPTURE(ControlStep, pos_adaptive, ControllerKind::kPositionAdaptive)->Name("ControlStep/pos-adaptive");
BENCHMARK_CAPTURE(ControlStep, vel_adaptive, ControllerKind::kVelocityAdaptive)->Name("ControlStep/vel-adaptive");

void SimulatedTick(benchmark::State& state, bool mesh) {
  const double radius = 0.15;
  const Eigen::Vector3d center(0.0, 0.0, -radius);
  const TriangleMesh dome = test::DomeMesh(center, radius, 0.6, 100, 160);  // 32k triangles
  MeshContactSurface mesh_surface(dome);
  SphereSurface sphere(center, radius);
  const ContactSurface& surface = mesh ? static_cast<const ContactSurface&>(mesh_surface) : sphere;
  ContactSimulation simulation(surface, ControllerOptions{}, SimulationOptions{});
  ToolReference reference;
  double angle = -0.4;
  for (auto _ : state) {
    const Eigen::Vector3d normal(std::sin(angle), 0.0, std::cos(angle));
    reference.position = center + (radius + 0.0005) * normal;
    reference.normal = normal;
    benchmark::DoNotOptimize(simulation.Step(reference));
    angle += 0.05 * 0.008 / radius;  // 5 cm/s
    if (angle > 0.4) angle = -0.4;
  }
  state.counters["triangles"] = static_cast<double>(dome.triangles.cols());
}

BENCHMARK_CAPTURE(SimulatedTick, mesh, true)->Name("SimulatedTick/embree_dome_mesh");
BENCHMARK_CAPTURE(SimulatedTick, sphere, false)->Name("SimulatedTick/analytic_sphere");

}  // namespace
}  // namespace glide::control
