#pragma once
// The plots of the end-to-end run's report.html beside the field report's own
// (report::FieldPlots): the depth frame, the Gamma slice with the vector field of g(x)
// and the trajectory on it (the paper's Figure 4), the trajectory over the surface in 3D
// (Figures 3 and 8) and the contact force over time with its +/-1.5 N band (Figure 9).

#include <vector>

#include "apps/report/html_report.h"
#include "control/contact_simulation.h"
#include "io/capture.h"
#include "io/geometry.h"
#include "planning/coverage_metrics.h"
#include "planning/lmds.h"
#include "surface/distance_field.h"

namespace glide {

report::PlotSpec DepthFramePlot(const DepthImage& depth);

/// Gamma on the vertical plane through x0 and x* with the LMDS velocity as arrows and
/// the planned path on it.
report::PlotSpec FieldSlicePlot(const Lmds<DistanceField>& lmds, const std::vector<TrajectorySample>& plan,
                                const Eigen::Vector3d& start);

/// The planned and the executed tool path over the surface mesh.
report::PlotSpec TrajectoryPlot(const TriangleMesh& surface, const std::vector<TrajectorySample>& plan,
                                const std::vector<control::SimulationTick>& executed);

/// A region's coverage: the dwell per unit area over the region's reference samples as a heat
/// map, beside the executed path in contact coloured by its true force.
report::PlotSpec CoveragePlot(const CoverageMetrics& coverage, const std::vector<control::SimulationTick>& executed);

/// True, measured and desired force over time, with the band desired +/- band_N.
report::PlotSpec ForcePlot(const std::vector<control::SimulationTick>& ticks, double band_N);

}  // namespace glide
