// depth.png: 16-bit unsigned single-channel PNG (docs/formats.md), through OpenCV imgcodecs.

#include <fmt/format.h>

#include <array>
#include <cstdint>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "io/atomic_file.h"
#include "io/capture.h"
#include "io/error.h"

namespace glide {
namespace {

// deflate cannot shrink data by more than about 1032:1; a header whose pixels would need
// more than this many times the file's size is lying (checked before OpenCV allocates).
constexpr double kMaxPngExpansion = 1100.0;
constexpr std::uintmax_t kMaxDepthPixels = std::uintmax_t{1} << 26;  // 64 M pixels

std::uint32_t BigEndian32(const unsigned char* b) {
  return (std::uint32_t{b[0]} << 24) | (std::uint32_t{b[1]} << 16) | (std::uint32_t{b[2]} << 8) | std::uint32_t{b[3]};
}

const char* ColourTypeName(int colour_type) {
  switch (colour_type) {
    case 0:
      return "grayscale";
    case 2:
      return "RGB";
    case 3:
      return "palette";
    case 4:
      return "grayscale+alpha";
    case 6:
      return "RGBA";
    default:
      return "unknown";
  }
}

// Reads the PNG signature and IHDR chunk, so that the wrong kinds of PNG get a precise
// message and no header can make the decoder allocate more than the file could hold.
void CheckPngHeader(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(fmt::format("{}: cannot open depth image", path.string()));
  std::array<unsigned char, 33> head{};
  in.read(reinterpret_cast<char*>(head.data()), head.size());
  static constexpr std::array<unsigned char, 8> kSignature = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  if (in.gcount() < static_cast<std::streamsize>(head.size()) ||
      !std::equal(kSignature.begin(), kSignature.end(), head.begin()) ||
      std::string(reinterpret_cast<const char*>(head.data() + 12), 4) != "IHDR") {
    throw InputError(fmt::format("{}: not a PNG file (expected a 16-bit single-channel depth PNG)", path.string()));
  }
  const std::uint32_t width = BigEndian32(head.data() + 16);
  const std::uint32_t height = BigEndian32(head.data() + 20);
  const int bit_depth = head[24];
  const int colour_type = head[25];
  if (colour_type != 0) {
    throw InputError(fmt::format("{}: PNG is {} with {} bits, expected 16-bit single-channel grayscale depth",
                                 path.string(), ColourTypeName(colour_type), bit_depth));
  }
  if (bit_depth != 16) {
    throw InputError(
        fmt::format("{}: PNG is {}-bit grayscale, expected 16-bit depth (millimetres)", path.string(), bit_depth));
  }
  const std::uintmax_t pixels = std::uintmax_t{width} * height;
  const std::uintmax_t file_size = std::filesystem::file_size(path);
  if (width == 0 || height == 0 || pixels > kMaxDepthPixels ||
      static_cast<double>(pixels) * 2.0 > kMaxPngExpansion * static_cast<double>(file_size)) {
    throw InputError(fmt::format("{}: PNG header claims {}x{} pixels, impossible for a {}-byte file", path.string(),
                                 width, height, file_size));
  }
}

std::uint32_t Crc32(const unsigned char* data, std::size_t size) {
  static const std::array<std::uint32_t, 256> table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t n = 0; n < 256; ++n) {
      std::uint32_t c = n;
      for (int k = 0; k < 8; ++k) c = (c & 1U) ? 0xEDB88320U ^ (c >> 1) : c >> 1;
      t[n] = c;
    }
    return t;
  }();
  std::uint32_t c = 0xFFFFFFFFU;
  for (std::size_t i = 0; i < size; ++i) c = table[(c ^ data[i]) & 0xFFU] ^ (c >> 8);
  return c ^ 0xFFFFFFFFU;
}

// Walks the chunks (length, type, data, CRC) up to IEND, so that a truncated or damaged
// file is refused here with its reason instead of inside libpng, whose default handler
// prints "libpng error: ..." on stderr past glide's logging (and --quiet).
void CheckPngChunks(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  const std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::size_t at = 8;  // after the signature (CheckPngHeader)
  bool has_data = false;
  while (true) {
    if (at + 8 > bytes.size()) {
      throw InputError(
          fmt::format("{}: truncated or corrupt PNG ({} bytes and no IEND chunk)", path.string(), bytes.size()));
    }
    const std::uint32_t length = BigEndian32(bytes.data() + at);
    const std::string type(reinterpret_cast<const char*>(bytes.data() + at + 4), 4);
    if (length > 0x7FFFFFFFU || at + 12 + std::size_t{length} > bytes.size()) {
      throw InputError(
          fmt::format("{}: truncated or corrupt PNG (its {} chunk at byte {} runs past the end of the {}-byte file)",
                      path.string(), type, at, bytes.size()));
    }
    const std::uint32_t stored = BigEndian32(bytes.data() + at + 8 + length);
    if (Crc32(bytes.data() + at + 4, std::size_t{length} + 4) != stored) {
      throw InputError(fmt::format("{}: truncated or corrupt PNG (the CRC of its {} chunk at byte {} does not match)",
                                   path.string(), type, at));
    }
    if (type == "IDAT") has_data = true;
    at += 12 + std::size_t{length};
    if (type == "IEND") break;
  }
  if (!has_data) throw InputError(fmt::format("{}: PNG without image data (no IDAT chunk)", path.string()));
}

}  // namespace

DepthImage ReadDepthPng(const std::filesystem::path& path) {
  if (!std::filesystem::is_regular_file(path)) {
    throw InputError(fmt::format("{}: depth image not found", path.string()));
  }
  CheckPngHeader(path);
  CheckPngChunks(path);
  cv::Mat image;
  try {
    image = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw InputError(fmt::format("{}: cannot decode PNG: {}", path.string(), e.what()));
  }
  if (image.empty()) {
    throw InputError(fmt::format("{}: cannot decode PNG (truncated or corrupt)", path.string()));
  }
  if (image.depth() != CV_16U || image.channels() != 1) {
    throw InputError(fmt::format("{}: decoded image has {} channels of OpenCV depth {}, expected 1 channel of 16-bit",
                                 path.string(), image.channels(), image.depth()));
  }
  DepthImage depth;
  depth.width = image.cols;
  depth.height = image.rows;
  depth.data.resize(static_cast<std::size_t>(image.cols) * image.rows);
  for (int v = 0; v < image.rows; ++v) {
    const auto* row = image.ptr<std::uint16_t>(v);
    std::copy(row, row + image.cols, depth.data.begin() + static_cast<std::ptrdiff_t>(v) * image.cols);
  }
  return depth;
}

void WriteDepthPng(const std::filesystem::path& path, const DepthImage& image) {
  if (image.width <= 0 || image.height <= 0 ||
      image.data.size() != static_cast<std::size_t>(image.width) * static_cast<std::size_t>(image.height)) {
    throw InputError(fmt::format("{}: depth image is {}x{} with {} pixels of data, expected width*height > 0",
                                 path.string(), image.width, image.height, image.data.size()));
  }
  AtomicOutput output(path);
  // cv::Mat over the caller's buffer: imwrite only reads it.
  const cv::Mat mat(image.height, image.width, CV_16UC1, const_cast<std::uint16_t*>(image.data.data()));
  bool ok = false;
  try {
    ok = cv::imwrite(output.temp_path().string(), mat);
  } catch (const cv::Exception& e) {
    throw Error(fmt::format("{}: cannot write PNG: {}", path.string(), e.what()));
  }
  if (!ok) throw Error(fmt::format("{}: cannot write PNG", path.string()));
  output.Commit();
}

}  // namespace glide
