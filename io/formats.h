#pragma once
// Readers and writers of glide's interchange formats (docs/formats.md). Readers validate
// and throw InputError naming the file and what was wrong; writers never leave a
// half-written file (they write a temporary beside the target and rename it).

#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "io/geometry.h"

namespace glide {

/// contacts.csv: header `t,x,y,z,fx,fy,fz` (s, m in the base frame, N).
std::vector<ContactSample> ReadContactsCsv(const std::filesystem::path& path);
void WriteContactsCsv(const std::filesystem::path& path, const std::vector<ContactSample>& contacts);
/// True if the file's first line is the contacts header (cheap sniff, never throws on content).
bool LooksLikeContactsCsv(const std::filesystem::path& path);

/// Point clouds with normals, chosen by extension: .pcd (binary; ascii and binary_compressed
/// read too), .ply, .csv (`x,y,z,nx,ny,nz`; `x,y,z` alone reads with no normals).
SurfaceCloud ReadCloud(const std::filesystem::path& path);
void WriteCloud(const std::filesystem::path& path, const SurfaceCloud& cloud);

/// Triangle meshes in PLY (ascii or binary). @throws InputError on NaN vertices, bad indices.
TriangleMesh ReadMeshPly(const std::filesystem::path& path);
void WriteMeshPly(const std::filesystem::path& path, const TriangleMesh& mesh);
/// Validates a mesh built in memory (finite vertices, indices in range, non-empty). `what` names it.
void ValidateMesh(const TriangleMesh& mesh, const std::string& what);

/// Query points CSV `x,y,z`: 3 x N.
Eigen::Matrix3Xd ReadPointsCsv(const std::filesystem::path& path);
void WritePointsCsv(const std::filesystem::path& path, const Eigen::Matrix3Xd& points);

/// Trajectory CSV `t,x,y,z,vx,vy,vz,nx,ny,nz,gamma,qw,qx,qy,qz,phase`: the pose columns are read
/// when all five are present (else identity and approach), further columns are ignored.
std::vector<TrajectorySample> ReadTrajectoryCsv(const std::filesystem::path& path);
void WriteTrajectoryCsv(const std::filesystem::path& path, const std::vector<TrajectorySample>& trajectory);

}  // namespace glide
