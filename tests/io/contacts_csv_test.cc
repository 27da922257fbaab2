#include <gtest/gtest.h>

#include "io/formats.h"
#include "tests/io/io_test_util.h"
#include "tests/support/test_support.h"

namespace glide {
namespace {

TEST(ContactsCsv, RoundTripIsExact) {
  test::TempDir dir;
  std::vector<ContactSample> contacts(3);
  for (int i = 0; i < 3; ++i) {
    contacts[static_cast<std::size_t>(i)].t = 0.1 * i + 1.0 / 3.0;
    contacts[static_cast<std::size_t>(i)].p_base_tool = {0.356 + i * 1e-3, 0.04 / 3.0, 0.315};
    contacts[static_cast<std::size_t>(i)].f_surface = {0.1, -0.2, 9.87654321 * (i + 1)};
  }
  const auto path = dir / "contacts.csv";
  WriteContactsCsv(path, contacts);
  EXPECT_TRUE(LooksLikeContactsCsv(path));
  const auto back = ReadContactsCsv(path);
  ASSERT_EQ(back.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(back[i].t, contacts[i].t);
    EXPECT_EQ(back[i].p_base_tool, contacts[i].p_base_tool);
    EXPECT_EQ(back[i].f_surface, contacts[i].f_surface);
  }
}

TEST(ContactsCsv, AcceptsCrLfAndBlankLines) {
  test::TempDir dir;
  const auto path = dir / "contacts.csv";
  test::WriteText(path, "t,x,y,z,fx,fy,fz\r\n0,1,2,3,4,5,6\r\n\r\n1, 1e-3 ,2,3,4,5,-6.5\r\n");
  const auto contacts = ReadContactsCsv(path);
  ASSERT_EQ(contacts.size(), 2u);
  EXPECT_EQ(contacts[1].p_base_tool.x(), 1e-3);
  EXPECT_EQ(contacts[1].f_surface.z(), -6.5);
}

TEST(ContactsCsv, RejectsBadFilesWithLineNumbers) {
  test::TempDir dir;
  const auto path = dir / "contacts.csv";
  const auto expect = [&](const std::string& text, const std::string& fragment) {
    test::WriteText(path, text);
    test::ExpectInputError([&] { ReadContactsCsv(path); }, path, fragment);
  };
  expect("t,x,y,z,fx,fy\n0,1,2,3,4,5\n", "expected exactly 't,x,y,z,fx,fy,fz'");
  expect("x,y,z,t,fx,fy,fz\n0,1,2,3,4,5,6\n", "expected exactly");
  expect("t,x,y,z,fx,fy,fz\n0,1,2,3,4,5,6\n0,1,2,3,4,5\n", "line 3: 6 fields, expected 7");
  expect("t,x,y,z,fx,fy,fz\n0,1,2,3,4,5,6,7\n", "line 2: 8 fields");
  expect("t,x,y,z,fx,fy,fz\n0,1,2,nan,4,5,6\n", "line 2: column 'z' is 'nan', expected a finite number");
  expect("t,x,y,z,fx,fy,fz\n0,1,2,3,inf,5,6\n", "column 'fx'");
  expect("t,x,y,z,fx,fy,fz\n0,1,2,3,4,5,six\n", "line 2: column 'fz' is 'six', expected a number");
  expect("t,x,y,z,fx,fy,fz\n0,1,,3,4,5,6\n", "column 'y'");
  expect("", "file is empty");
  test::ExpectInputError([&] { ReadContactsCsv(dir / "none.csv"); }, dir / "none.csv", "cannot open");
  EXPECT_FALSE(LooksLikeContactsCsv(dir / "none.csv"));
  test::WriteText(path, "x,y,z\n1,2,3\n");
  EXPECT_FALSE(LooksLikeContactsCsv(path));
}

TEST(ContactsCsv, WriterRefusesNonFinite) {
  test::TempDir dir;
  std::vector<ContactSample> contacts(1);
  contacts[0].f_surface = {0, 0, std::nan("")};
  EXPECT_THROW(WriteContactsCsv(dir / "c.csv", contacts), InputError);
  EXPECT_FALSE(std::filesystem::exists(dir / "c.csv"));
}

}  // namespace
}  // namespace glide
