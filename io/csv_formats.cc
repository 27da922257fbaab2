// contacts.csv, query points CSV and trajectory CSV (docs/formats.md).

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <string>

#include "io/atomic_file.h"
#include "io/csv_table.h"
#include "io/error.h"
#include "io/formats.h"

namespace glide {
namespace {

using internal::FormatNumber;

const std::vector<std::string> kContactColumns = {"t", "x", "y", "z", "fx", "fy", "fz"};
const std::vector<std::string> kPointColumns = {"x", "y", "z"};
const std::vector<std::string> kTrajectoryColumns = {"t", "x", "y", "z", "vx", "vy", "vz", "nx", "ny", "nz", "gamma"};
// Written always, read when present (files from before they existed, or other tools, lack them).
const std::vector<std::string> kTrajectoryPoseColumns = {"qw", "qx", "qy", "qz", "phase"};

std::string Header(const std::vector<std::string>& columns) {
  std::string out;
  for (const auto& name : columns) {
    if (!out.empty()) out += ',';
    out += name;
  }
  return out + '\n';
}

// Readers reject non-finite numbers, so writers refuse them too (a file glide writes reads back).
void WriteRow(std::ostream& out, std::initializer_list<double> values, const std::filesystem::path& path,
              std::size_t row) {
  for (double v : values) {
    if (!std::isfinite(v)) {
      throw InputError(fmt::format("{}: refusing to write row {}: it holds a non-finite number", path.string(), row));
    }
  }
  bool first = true;
  for (double v : values) {
    if (!first) out << ',';
    out << FormatNumber(v);
    first = false;
  }
  out << '\n';
}

}  // namespace

const char* ToString(TrajectoryPhase phase) {
  switch (phase) {
    case TrajectoryPhase::kApproach: return "approach";
    case TrajectoryPhase::kContact: return "contact";
    case TrajectoryPhase::kTurn: return "turn";
    case TrajectoryPhase::kRetract: return "retract";
  }
  return "unknown";
}

std::vector<ContactSample> ReadContactsCsv(const std::filesystem::path& path) {
  const internal::CsvTable table = internal::ReadNumericCsv(path, kContactColumns, /*exact=*/true);
  std::vector<ContactSample> contacts(table.rows);
  for (std::size_t r = 0; r < table.rows; ++r) {
    contacts[r].t = table.at(r, 0);
    contacts[r].p_base_tool = {table.at(r, 1), table.at(r, 2), table.at(r, 3)};
    contacts[r].f_surface = {table.at(r, 4), table.at(r, 5), table.at(r, 6)};
  }
  return contacts;
}

void WriteContactsCsv(const std::filesystem::path& path, const std::vector<ContactSample>& contacts) {
  WriteFileAtomically(path, [&](std::ostream& out) {
    out << Header(kContactColumns);
    std::size_t row = 1;
    for (const auto& c : contacts) {
      WriteRow(out,
               {c.t, c.p_base_tool.x(), c.p_base_tool.y(), c.p_base_tool.z(), c.f_surface.x(), c.f_surface.y(),
                c.f_surface.z()},
               path, row++);
    }
  });
}

bool LooksLikeContactsCsv(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  std::string line;
  if (!std::getline(in, line)) return false;
  while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
  return line + '\n' == Header(kContactColumns);
}

Eigen::Matrix3Xd ReadPointsCsv(const std::filesystem::path& path) {
  const internal::CsvTable table = internal::ReadNumericCsv(path, kPointColumns, /*exact=*/false);
  const int cx = table.Find("x"), cy = table.Find("y"), cz = table.Find("z");
  Eigen::Matrix3Xd points(3, static_cast<Eigen::Index>(table.rows));
  for (std::size_t r = 0; r < table.rows; ++r) {
    points.col(static_cast<Eigen::Index>(r)) << table.at(r, cx), table.at(r, cy), table.at(r, cz);
  }
  return points;
}

void WritePointsCsv(const std::filesystem::path& path, const Eigen::Matrix3Xd& points) {
  WriteFileAtomically(path, [&](std::ostream& out) {
    out << Header(kPointColumns);
    for (Eigen::Index i = 0; i < points.cols(); ++i) {
      WriteRow(out, {points(0, i), points(1, i), points(2, i)}, path, static_cast<std::size_t>(i) + 1);
    }
  });
}

std::vector<TrajectorySample> ReadTrajectoryCsv(const std::filesystem::path& path) {
  const internal::CsvTable table = internal::ReadNumericCsv(path, kTrajectoryColumns, /*exact=*/false);
  std::vector<int> c;
  for (const auto& name : kTrajectoryColumns) c.push_back(table.Find(name));
  std::vector<TrajectorySample> trajectory(table.rows);
  for (std::size_t r = 0; r < table.rows; ++r) {
    auto& s = trajectory[r];
    s.t = table.at(r, c[0]);
    s.x = {table.at(r, c[1]), table.at(r, c[2]), table.at(r, c[3])};
    s.v = {table.at(r, c[4]), table.at(r, c[5]), table.at(r, c[6])};
    s.n = {table.at(r, c[7]), table.at(r, c[8]), table.at(r, c[9])};
    s.gamma = table.at(r, c[10]);
  }
  std::vector<int> pose;
  for (const auto& name : kTrajectoryPoseColumns) pose.push_back(table.Find(name));
  if (std::find(pose.begin(), pose.end(), -1) != pose.end()) return trajectory;
  for (std::size_t r = 0; r < table.rows; ++r) {
    auto& s = trajectory[r];
    const Eigen::Quaterniond q(table.at(r, pose[0]), table.at(r, pose[1]), table.at(r, pose[2]), table.at(r, pose[3]));
    if (std::abs(q.norm() - 1.0) > 1e-6) {
      throw InputError(fmt::format("{}: row {}: the orientation qw,qx,qy,qz has norm {:.6g}; expected a unit quaternion",
                                   path.string(), r + 1, q.norm()));
    }
    const double phase = table.at(r, pose[4]);
    if (!(phase == 0.0 || phase == 1.0 || phase == 2.0 || phase == 3.0)) {
      throw InputError(fmt::format("{}: row {}: phase {} is not one of 0 (approach), 1 (contact), 2 (turn), 3 (retract)",
                                   path.string(), r + 1, phase));
    }
    s.q = q;
    s.phase = static_cast<TrajectoryPhase>(static_cast<int>(phase));
  }
  return trajectory;
}

void WriteTrajectoryCsv(const std::filesystem::path& path, const std::vector<TrajectorySample>& trajectory) {
  WriteFileAtomically(path, [&](std::ostream& out) {
    std::vector<std::string> columns = kTrajectoryColumns;
    columns.insert(columns.end(), kTrajectoryPoseColumns.begin(), kTrajectoryPoseColumns.end());
    out << Header(columns);
    std::size_t row = 1;
    for (const auto& s : trajectory) {
      WriteRow(out,
               {s.t, s.x.x(), s.x.y(), s.x.z(), s.v.x(), s.v.y(), s.v.z(), s.n.x(), s.n.y(), s.n.z(), s.gamma, s.q.w(),
                s.q.x(), s.q.y(), s.q.z(), static_cast<double>(s.phase)},
               path, row++);
    }
  });
}

}  // namespace glide
