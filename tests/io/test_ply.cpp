#include <gtest/gtest.h>

#include <cstring>
#include <fstream>
#include <sstream>

#include "slaim/io/ply.hpp"

namespace slaim::io {
namespace {

std::filesystem::path temp_path(const std::string& name) {
  return std::filesystem::temp_directory_path() / ("slaim_test_ply_" + name);
}

std::string read_bytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void write_bytes(const std::filesystem::path& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

Mesh tetrahedron(bool coloured) {
  Mesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1.5f}};
  mesh.faces = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  if (coloured) mesh.colours = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {0.2f, 0.4f, 0.6f}};
  return mesh;
}

std::string error_of(const std::filesystem::path& path) {
  try {
    read_ply(path);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

TEST(Ply, BinaryAndAsciiRoundTrip) {
  for (PlyFormat format : {PlyFormat::BinaryLittleEndian, PlyFormat::Ascii})
    for (bool coloured : {false, true}) {
      const Mesh mesh = tetrahedron(coloured);
      const auto path = temp_path("roundtrip.ply");
      write_ply(path, mesh, format);
      EXPECT_FALSE(std::filesystem::exists(path.string() + ".tmp"));
      const Mesh loaded = read_ply(path);
      ASSERT_EQ(loaded.vertices.size(), 4u);
      ASSERT_EQ(loaded.faces.size(), 4u);
      ASSERT_EQ(loaded.has_colours(), coloured);
      for (size_t v = 0; v < 4; ++v) {
        EXPECT_TRUE(loaded.vertices[v].isApprox(mesh.vertices[v])) << v;
        if (coloured) EXPECT_LT((loaded.colours[v] - mesh.colours[v]).norm(), 1.0f / 255.0f) << v;
      }
      for (size_t f = 0; f < 4; ++f) EXPECT_EQ(loaded.faces[f], mesh.faces[f]);
    }
}

TEST(Ply, ReadsAsciiWithDoublesQuadsAndExtraElements) {
  const auto path = temp_path("ascii.ply");
  write_bytes(path,
              "ply\r\nformat ascii 1.0\r\ncomment from another tool\r\n"
              "element vertex 4\r\nproperty double x\r\nproperty double y\r\nproperty double z\r\n"
              "property float nx\r\nproperty float red\r\nproperty float green\r\nproperty float blue\r\n"
              "element face 1\r\nproperty int flags\r\nproperty list int int vertex_index\r\n"
              "element edge 1\r\nproperty int vertex1\r\nproperty int vertex2\r\n"
              "end_header\r\n"
              "0 0 0 1 0.5 0.25 1\r\n1 0 0 1 0 0 0\r\n1 1 0 1 0 0 0\r\n0 1 0 1 0 0 0\r\n"
              "7 4 0 1 2 3\r\n0 1\r\n");
  const Mesh mesh = read_ply(path);
  ASSERT_EQ(mesh.vertices.size(), 4u);
  ASSERT_EQ(mesh.faces.size(), 2u);
  EXPECT_EQ(mesh.faces[0], Eigen::Vector3i(0, 1, 2));
  EXPECT_EQ(mesh.faces[1], Eigen::Vector3i(0, 2, 3));
  ASSERT_TRUE(mesh.has_colours());
  EXPECT_TRUE(mesh.colours[0].isApprox(Eigen::Vector3f(0.5f, 0.25f, 1.0f)));
}

TEST(Ply, ReadsBigEndianBinary) {
  std::string data =
      "ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 1\nproperty list uchar ushort vertex_indices\nend_header\n";
  auto put_float = [&](float value) {
    uint32_t bits;
    std::memcpy(&bits, &value, 4);
    for (int shift = 24; shift >= 0; shift -= 8) data.push_back(static_cast<char>((bits >> shift) & 0xff));
  };
  for (float v : {0.f, 0.f, 0.f, 2.f, 0.f, 0.f, 0.f, 3.f, 0.f}) put_float(v);
  data += std::string("\x03\x00\x00\x00\x01\x00\x02", 7);
  const auto path = temp_path("big.ply");
  write_bytes(path, data);
  const Mesh mesh = read_ply(path);
  ASSERT_EQ(mesh.vertices.size(), 3u);
  EXPECT_TRUE(mesh.vertices[2].isApprox(Eigen::Vector3f(0, 3, 0)));
  ASSERT_EQ(mesh.faces.size(), 1u);
  EXPECT_EQ(mesh.faces[0], Eigen::Vector3i(0, 1, 2));
}

TEST(Ply, RejectsEveryTruncatedCopyOfABinaryFile) {
  const auto good = temp_path("good.ply");
  write_ply(good, tetrahedron(true));
  const std::string bytes = read_bytes(good);
  const auto cut = temp_path("cut.ply");
  // Every prefix, header or data, must be refused with a message naming the file.
  for (size_t length = 0; length < bytes.size(); ++length) {
    write_bytes(cut, bytes.substr(0, length));
    const std::string message = error_of(cut);
    ASSERT_FALSE(message.empty()) << "accepted the first " << length << " of " << bytes.size() << " bytes";
    EXPECT_NE(message.find(cut.string()), std::string::npos) << message;
  }
  write_bytes(cut, bytes.substr(0, bytes.size() - 5));
  EXPECT_NE(error_of(cut).find("truncated"), std::string::npos) << error_of(cut);
}

TEST(Ply, RejectsTruncatedAscii) {
  const auto good = temp_path("good_ascii.ply");
  write_ply(good, tetrahedron(false), PlyFormat::Ascii);
  const std::string text = read_bytes(good);
  const auto cut = temp_path("cut_ascii.ply");
  write_bytes(cut, text.substr(0, text.rfind("3 ")));
  EXPECT_NE(error_of(cut).find("truncated"), std::string::npos) << error_of(cut);
  EXPECT_NE(error_of(cut).find("face"), std::string::npos) << error_of(cut);
}

TEST(Ply, RejectsCorruptedContents) {
  const auto good = temp_path("good2.ply");
  write_ply(good, tetrahedron(false));
  const std::string bytes = read_bytes(good);
  const size_t data_start = bytes.find("end_header\n") + 11;
  const auto bad = temp_path("bad.ply");
  auto expect_error = [&](const std::string& contents, const std::string& expected) {
    write_bytes(bad, contents);
    const std::string message = error_of(bad);
    EXPECT_NE(message.find(expected), std::string::npos) << "expected '" << expected << "' in: " << message;
    EXPECT_NE(message.find(bad.string()), std::string::npos) << message;
  };

  std::string index_out_of_range = bytes;
  const int32_t huge = 1000;
  std::memcpy(&index_out_of_range[bytes.size() - 4], &huge, 4);
  expect_error(index_out_of_range, "out of range");

  std::string nan_vertex = bytes;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(&nan_vertex[data_start + 4], &nan, 4);
  expect_error(nan_vertex, "not finite");

  std::string wrong_count = bytes;
  wrong_count.replace(wrong_count.find("element vertex 4"), 16, "element vertex 9");
  expect_error(wrong_count, "truncated");

  std::string bad_type = bytes;
  bad_type.replace(bad_type.find("property float y"), 16, "property flaot y");
  expect_error(bad_type, "unknown property type 'flaot'");

  std::string bad_format = bytes;
  bad_format.replace(bad_format.find("binary_little_endian"), 20, "binary_middle_endian");
  expect_error(bad_format, "unknown format");

  expect_error("solid cube\nfacet normal 0 0 1\n", "not a PLY file");
  expect_error("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
               "end_header\n0 0 zero\n",
               "'zero' is not a number");
  expect_error("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n0 0\n",
               "lacks one of the properties x, y, z");
  expect_error("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
               "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n2 0 1\n",
               "at least 3 expected");
  EXPECT_NE(error_of("/nonexistent/mesh.ply").find("cannot open"), std::string::npos);
}

}  // namespace
}  // namespace slaim::io
