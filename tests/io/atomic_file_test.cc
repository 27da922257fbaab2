#include "io/atomic_file.h"

#include <unistd.h>

#include <filesystem>
#include <string>
#include <fstream>
#include <stdexcept>

#include <gtest/gtest.h>

#include "tests/support/test_support.h"

namespace glide {
namespace {

int CountEntries(const std::filesystem::path& folder) {
  int n = 0;
  for ([[maybe_unused]] const auto& entry : std::filesystem::directory_iterator(folder)) ++n;
  return n;
}

TEST(AtomicFile, WritesCompleteFile) {
  test::TempDir dir;
  const auto path = dir / "out.txt";
  WriteFileAtomically(path, [](std::ostream& out) { out << "hello"; });
  EXPECT_EQ(test::ReadText(path), "hello");
  EXPECT_EQ(CountEntries(dir.path()), 1);
}

TEST(AtomicFile, FailingWriterLeavesExistingFileAndNoTemporary) {
  test::TempDir dir;
  const auto path = dir / "out.txt";
  WriteFileAtomically(path, [](std::ostream& out) { out << "old"; });
  EXPECT_THROW(WriteFileAtomically(path,
                                   [](std::ostream& out) {
                                     out << "half";
                                     throw std::runtime_error("writer failed");
                                   }),
               std::runtime_error);
  EXPECT_EQ(test::ReadText(path), "old");
  EXPECT_EQ(CountEntries(dir.path()), 1);
}

TEST(AtomicFile, SweepRemovesTemporariesOfDeadProcessesOnly) {
  test::TempDir dir;
  // pid 2^22 + 1 is above Linux's pid_max limit, so no such process can exist.
  std::ofstream(dir / ".model.glide-tmp-4194305-0.bin") << "x";
  const auto live = dir / (".model.glide-tmp-" + std::to_string(::getpid()) + "-0.bin");
  std::ofstream(live) << "x";
  std::ofstream(dir / "keep.txt") << "y";
  EXPECT_EQ(SweepStaleTemporaries(dir.path()), 1);
  EXPECT_TRUE(std::filesystem::exists(dir / "keep.txt"));
  EXPECT_TRUE(std::filesystem::exists(live));
  EXPECT_EQ(CountEntries(dir.path()), 2);
}

TEST(AtomicFile, NewOutputSweepsStaleTemporaryOfSameFolder) {
  test::TempDir dir;
  std::ofstream(dir / ".out.glide-tmp-4194305-3.txt") << "half";
  WriteFileAtomically(dir / "out.txt", [](std::ostream& out) { out << "whole"; });
  EXPECT_EQ(CountEntries(dir.path()), 1);
  EXPECT_EQ(test::ReadText(dir / "out.txt"), "whole");
}

TEST(AtomicFile, MissingFolderIsAnInputError) {
  test::TempDir dir;
  EXPECT_THROW(WriteFileAtomically(dir / "no/such/out.txt", [](std::ostream&) {}), std::runtime_error);
}

}  // namespace
}  // namespace glide
