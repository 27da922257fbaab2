#include <gtest/gtest.h>

#include <chrono>
#include <cstring>

#include "io/formats.h"
#include "tests/io/io_test_util.h"
#include "tests/support/test_support.h"

namespace glide {
namespace {

TriangleMesh Tetrahedron() {
  TriangleMesh mesh;
  mesh.vertices.resize(3, 4);
  mesh.vertices << 0, 1, 0, 0,  //
      0, 0, 1, 0,               //
      0, 0, 0, 1;
  mesh.triangles.resize(3, 4);
  mesh.triangles << 0, 0, 0, 1,  //
      2, 1, 3, 2,                //
      1, 3, 2, 3;
  return mesh;
}

TEST(MeshPly, RoundTrip) {
  test::TempDir dir;
  TriangleMesh mesh = Tetrahedron();
  mesh.vertices(0, 1) = 0.123456;
  WriteMeshPly(dir / "m.ply", mesh);
  const TriangleMesh back = ReadMeshPly(dir / "m.ply");
  EXPECT_EQ(back.triangles, mesh.triangles);
  EXPECT_LT((back.vertices - mesh.vertices).cwiseAbs().maxCoeff(), 1e-7);  // float32
}

TEST(MeshPly, AsciiQuadsAreTriangulatedAndExtraPropertiesIgnored) {
  test::TempDir dir;
  const auto path = dir / "quad.ply";
  test::WriteText(path,
                  "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
                  "property float confidence\nproperty uchar red\nelement face 1\n"
                  "property uchar flags\nproperty list uchar int vertex_indices\nelement edge 1\n"
                  "property int vertex1\nproperty int vertex2\nend_header\n"
                  "0 0 0 1 2\n1 0 0 1 2\n1 1 0 1 2\n0 1 0 1 2\n7 4 0 1 2 3\n0 1\n");
  const TriangleMesh mesh = ReadMeshPly(path);
  ASSERT_EQ(mesh.vertices.cols(), 4);
  ASSERT_EQ(mesh.triangles.cols(), 2);
  EXPECT_EQ(mesh.triangles.col(0), Eigen::Vector3i(0, 1, 2));
  EXPECT_EQ(mesh.triangles.col(1), Eigen::Vector3i(0, 2, 3));
}

void PutBig(std::string& out, const void* value, std::size_t size) {
  const auto* bytes = static_cast<const char*>(value);
  for (std::size_t i = size; i-- > 0;) out.push_back(bytes[i]);
}

TEST(MeshPly, ReadsBinaryBigEndian) {
  test::TempDir dir;
  std::string ply =
      "ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar uint vertex_index\nend_header\n";
  const float v[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0.5f};
  for (float f : v) PutBig(ply, &f, 4);
  ply.push_back(3);
  for (std::uint32_t i : {0u, 1u, 2u}) PutBig(ply, &i, 4);
  test::WriteText(dir / "big.ply", ply);
  const TriangleMesh mesh = ReadMeshPly(dir / "big.ply");
  EXPECT_EQ(mesh.vertices(2, 2), 0.5);
  EXPECT_EQ(mesh.triangles.col(0), Eigen::Vector3i(0, 1, 2));
}

TEST(MeshPly, RejectsBadMeshes) {
  test::TempDir dir;
  const auto path = dir / "bad.ply";
  const std::string head =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n";
  const auto expect = [&](const std::string& text, const std::string& fragment) {
    test::WriteText(path, text);
    test::ExpectInputError([&] { ReadMeshPly(path); }, path, fragment);
  };
  const std::string faces = "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
  expect(head + faces + "0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n", "uses vertex 5, but there are 3 vertices");
  expect(head + faces + "0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n", "uses vertex -1");
  expect(head + faces + "0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n", "vertex 1 is not finite");
  expect(head + faces + "0 0 0\n1 0 0\n0 1 0\n2 0 1\n", "has 2 vertices, expected 3 or more");
  expect(head + "end_header\n0 0 0\n1 0 0\n0 1 0\n", "no faces");
  expect(head + faces + "0 0 0\n1 0 0\n", "truncated");
  expect("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n", "no end_header");
  expect("PLY?\n", "not a PLY file");
  expect("ply\nformat binary_middle_endian 1.0\nend_header\n", "unknown format");
  expect("ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\nend_header\n", "unknown property type");
}

TEST(MeshPly, HugeHeaderIsRejectedBeforeAllocating) {
  test::TempDir dir;
  const auto path = dir / "huge.ply";
  const auto start = std::chrono::steady_clock::now();
  for (const std::string format : {"ascii", "binary_little_endian"}) {
    test::WriteText(path, "ply\nformat " + format +
                              " 1.0\nelement vertex 1000000000\nproperty float x\nproperty float y\n"
                              "property float z\nelement face 1000000000\nproperty list uchar int vertex_indices\n"
                              "end_header\n" +
                              std::string(512, '\0'));
    test::ExpectInputError([&] { ReadMeshPly(path); }, path, "1000000000 vertex");
  }
  // An element without properties claims no bytes: its count must not make the reader spin.
  test::WriteText(path,
                  "ply\nformat ascii 1.0\nelement nothing 1000000000000000000\nelement vertex 3\n"
                  "property float x\nproperty float y\nproperty float z\nelement face 1\n"
                  "property list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  EXPECT_EQ(ReadMeshPly(path).triangles.cols(), 1);
  // A face whose list claims 2^31 entries in a file that holds fewer bytes.
  test::WriteText(path,
                  "ply\nformat binary_little_endian 1.0\nelement vertex 0\nproperty float x\n"
                  "property float y\nproperty float z\nelement face 1\nproperty list uint int vertex_indices\n"
                  "end_header\n" +
                      std::string("\xff\xff\xff\x7f", 4) + std::string(16, '\0'));
  test::ExpectInputError([&] { ReadMeshPly(path); }, path, "truncated");
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(2));
}

TEST(MeshPly, ValidateMeshNamesTheProblem) {
  TriangleMesh mesh = Tetrahedron();
  EXPECT_NO_THROW(ValidateMesh(mesh, "tet"));
  mesh.triangles(1, 2) = 9;
  test::ExpectInputError([&] { ValidateMesh(mesh, "tet"); }, "tet", "triangle 2 uses vertex 9");
  EXPECT_THROW(ValidateMesh(TriangleMesh{}, "empty"), InputError);
  test::TempDir dir;
  EXPECT_THROW(WriteMeshPly(dir / "m.ply", mesh), InputError);
  EXPECT_FALSE(std::filesystem::exists(dir / "m.ply"));
}

}  // namespace
}  // namespace glide
