#include "slaim/io/ply.hpp"

#include <algorithm>
#include <bit>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "slaim/io/file.hpp"

namespace slaim::io {
namespace {

static_assert(std::endian::native == std::endian::little, "the PLY code assumes a little-endian host");

enum class ScalarType { Int8, Uint8, Int16, Uint16, Int32, Uint32, Float32, Float64 };

std::optional<ScalarType> parse_scalar_type(const std::string& name) {
  if (name == "char" || name == "int8") return ScalarType::Int8;
  if (name == "uchar" || name == "uint8") return ScalarType::Uint8;
  if (name == "short" || name == "int16") return ScalarType::Int16;
  if (name == "ushort" || name == "uint16") return ScalarType::Uint16;
  if (name == "int" || name == "int32") return ScalarType::Int32;
  if (name == "uint" || name == "uint32") return ScalarType::Uint32;
  if (name == "float" || name == "float32") return ScalarType::Float32;
  if (name == "double" || name == "float64") return ScalarType::Float64;
  return std::nullopt;
}

size_t scalar_size(ScalarType type) {
  switch (type) {
    case ScalarType::Int8:
    case ScalarType::Uint8: return 1;
    case ScalarType::Int16:
    case ScalarType::Uint16: return 2;
    case ScalarType::Int32:
    case ScalarType::Uint32:
    case ScalarType::Float32: return 4;
    case ScalarType::Float64: return 8;
  }
  return 0;
}

bool is_integer(ScalarType type) { return type != ScalarType::Float32 && type != ScalarType::Float64; }

// What an integer colour channel of this type means by "full intensity".
double colour_scale(ScalarType type) {
  switch (type) {
    case ScalarType::Int8: return 127.0;
    case ScalarType::Uint8: return 255.0;
    case ScalarType::Int16: return 32767.0;
    case ScalarType::Uint16: return 65535.0;
    case ScalarType::Int32: return 2147483647.0;
    case ScalarType::Uint32: return 4294967295.0;
    default: return 1.0;
  }
}

struct Property {
  std::string name;
  ScalarType type = ScalarType::Float32;
  bool is_list = false;
  ScalarType count_type = ScalarType::Uint8;
};

struct Element {
  std::string name;
  uint64_t count = 0;
  std::vector<Property> properties;
};

enum class Encoding { Ascii, BinaryLittle, BinaryBig };

// Reads the data section value by value, whatever the encoding, and knows where it is for messages.
class DataCursor {
 public:
  DataCursor(const std::string& path, const std::string& data, size_t offset, Encoding encoding)
      : path_(path), data_(data), offset_(offset), encoding_(encoding) {}

  void locate(const std::string& element, uint64_t index) {
    element_ = element;
    index_ = index;
  }

  double read(ScalarType type) { return encoding_ == Encoding::Ascii ? read_ascii(type) : read_binary(type); }

  size_t remaining() const { return data_.size() - offset_; }
  Encoding encoding() const { return encoding_; }

  [[noreturn]] void fail(const std::string& what) const {
    throw std::runtime_error(path_ + ": " + what + " in element '" + element_ + "' " + std::to_string(index_));
  }

 private:
  double read_binary(ScalarType type) {
    const size_t size = scalar_size(type);
    if (offset_ + size > data_.size()) fail("file is truncated: data ends");
    unsigned char bytes[8];
    std::memcpy(bytes, data_.data() + offset_, size);
    offset_ += size;
    if (encoding_ == Encoding::BinaryBig)
      for (size_t i = 0; i < size / 2; ++i) std::swap(bytes[i], bytes[size - 1 - i]);
    switch (type) {
      case ScalarType::Int8: return static_cast<double>(static_cast<int8_t>(bytes[0]));
      case ScalarType::Uint8: return static_cast<double>(bytes[0]);
      case ScalarType::Int16: return static_cast<double>(load<int16_t>(bytes));
      case ScalarType::Uint16: return static_cast<double>(load<uint16_t>(bytes));
      case ScalarType::Int32: return static_cast<double>(load<int32_t>(bytes));
      case ScalarType::Uint32: return static_cast<double>(load<uint32_t>(bytes));
      case ScalarType::Float32: return static_cast<double>(load<float>(bytes));
      case ScalarType::Float64: return load<double>(bytes);
    }
    return 0.0;
  }

  template <typename T>
  static T load(const unsigned char* bytes) {
    T value;
    std::memcpy(&value, bytes, sizeof(T));
    return value;
  }

  double read_ascii(ScalarType type) {
    while (offset_ < data_.size() && std::isspace(static_cast<unsigned char>(data_[offset_]))) ++offset_;
    if (offset_ >= data_.size()) fail("file is truncated: data ends");
    size_t end = offset_;
    while (end < data_.size() && !std::isspace(static_cast<unsigned char>(data_[end]))) ++end;
    const std::string token = data_.substr(offset_, end - offset_);
    offset_ = end;
    double value = 0.0;
    const char* first = token.data();
    const char* last = token.data() + token.size();
    auto [ptr, error] = std::from_chars(first, last, value);
    if (error != std::errc() || ptr != last) fail("'" + token + "' is not a number");
    if (is_integer(type) && value != std::floor(value)) fail("'" + token + "' is not an integer");
    return value;
  }

  const std::string& path_;
  const std::string& data_;
  size_t offset_;
  Encoding encoding_;
  std::string element_ = "header";
  uint64_t index_ = 0;
};

}  // namespace

Mesh read_ply(const std::filesystem::path& file) {
  const std::string path = file.string();
  const std::string data = read_file(file, "PLY file");

  // ---- header ----
  size_t offset = 0;
  size_t line_number = 0;
  auto next_line = [&](std::string& line) {
    if (offset >= data.size()) return false;
    size_t end = data.find('\n', offset);
    if (end == std::string::npos) end = data.size();
    line = data.substr(offset, end - offset);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    offset = std::min(end + 1, data.size());
    ++line_number;
    return true;
  };
  auto header_error = [&](const std::string& what) {
    return std::runtime_error(path + ": PLY header line " + std::to_string(line_number) + ": " + what);
  };

  std::string line;
  if (!next_line(line) || line != "ply") throw std::runtime_error(path + ": not a PLY file (expected 'ply' on the first line)");
  std::optional<Encoding> encoding;
  std::vector<Element> elements;
  bool header_ended = false;
  while (next_line(line)) {
    std::istringstream words(line);
    std::string keyword;
    if (!(words >> keyword)) continue;
    if (keyword == "end_header") {
      header_ended = true;
      break;
    }
    if (keyword == "comment" || keyword == "obj_info") continue;
    if (keyword == "format") {
      std::string name, version;
      words >> name >> version;
      if (name == "ascii") encoding = Encoding::Ascii;
      else if (name == "binary_little_endian") encoding = Encoding::BinaryLittle;
      else if (name == "binary_big_endian") encoding = Encoding::BinaryBig;
      else throw header_error("unknown format '" + name + "' (expected ascii, binary_little_endian or binary_big_endian)");
    } else if (keyword == "element") {
      Element element;
      std::string count;
      if (!(words >> element.name >> count)) throw header_error("expected 'element NAME COUNT'");
      auto [ptr, error] = std::from_chars(count.data(), count.data() + count.size(), element.count);
      if (error != std::errc() || ptr != count.data() + count.size())
        throw header_error("element count '" + count + "' is not a non-negative integer");
      elements.push_back(std::move(element));
    } else if (keyword == "property") {
      if (elements.empty()) throw header_error("property before any element");
      Property property;
      std::string type;
      words >> type;
      if (type == "list") {
        std::string count_type, item_type;
        if (!(words >> count_type >> item_type >> property.name))
          throw header_error("expected 'property list COUNT_TYPE ITEM_TYPE NAME'");
        auto c = parse_scalar_type(count_type), t = parse_scalar_type(item_type);
        if (!c || !is_integer(*c)) throw header_error("list count type '" + count_type + "' is not an integer type");
        if (!t) throw header_error("unknown property type '" + item_type + "'");
        property.is_list = true;
        property.count_type = *c;
        property.type = *t;
      } else {
        auto t = parse_scalar_type(type);
        if (!t) throw header_error("unknown property type '" + type + "'");
        if (!(words >> property.name)) throw header_error("expected 'property TYPE NAME'");
        property.type = *t;
      }
      elements.back().properties.push_back(property);
    } else {
      throw header_error("unknown keyword '" + keyword + "'");
    }
  }
  if (!header_ended) throw std::runtime_error(path + ": PLY header has no 'end_header' (file truncated?)");
  if (!encoding) throw std::runtime_error(path + ": PLY header has no 'format' line");

  // ---- data ----
  Mesh mesh;
  DataCursor cursor(path, data, offset, *encoding);
  bool saw_vertices = false;
  uint64_t vertex_count = 0;
  for (const Element& element : elements) {
    // Every value takes at least one byte in binary and two characters in ascii, so a count
    // beyond that is a corrupt header, not a reason to allocate.
    size_t min_bytes = 0;
    for (const Property& p : element.properties) min_bytes += p.is_list ? scalar_size(p.count_type) : scalar_size(p.type);
    if (*encoding == Encoding::Ascii) min_bytes = 2 * element.properties.size();
    if (min_bytes > 0 && element.count > cursor.remaining() / min_bytes) {
      cursor.locate(element.name, 0);
      throw std::runtime_error(path + ": file is truncated: header declares " + std::to_string(element.count) + " '" +
                               element.name + "' elements but only " + std::to_string(cursor.remaining()) +
                               " bytes of data follow");
    }

    if (element.name == "vertex") {
      if (saw_vertices) throw std::runtime_error(path + ": PLY has two 'vertex' elements");
      saw_vertices = true;
      if (element.count > static_cast<uint64_t>(std::numeric_limits<int>::max()))
        throw std::runtime_error(path + ": too many vertices (" + std::to_string(element.count) + ")");
      int axis_of[3] = {-1, -1, -1}, colour_of[3] = {-1, -1, -1};
      for (size_t i = 0; i < element.properties.size(); ++i) {
        const Property& p = element.properties[i];
        const std::string& n = p.name;
        int* slot = nullptr;
        if (n == "x") slot = &axis_of[0];
        else if (n == "y") slot = &axis_of[1];
        else if (n == "z") slot = &axis_of[2];
        else if (n == "red" || n == "r" || n == "diffuse_red") slot = &colour_of[0];
        else if (n == "green" || n == "g" || n == "diffuse_green") slot = &colour_of[1];
        else if (n == "blue" || n == "b" || n == "diffuse_blue") slot = &colour_of[2];
        if (slot && p.is_list) throw std::runtime_error(path + ": vertex property '" + n + "' is a list");
        if (slot) *slot = static_cast<int>(i);
      }
      if (axis_of[0] < 0 || axis_of[1] < 0 || axis_of[2] < 0)
        throw std::runtime_error(path + ": vertex element lacks one of the properties x, y, z");
      const bool coloured = colour_of[0] >= 0 && colour_of[1] >= 0 && colour_of[2] >= 0;
      vertex_count = element.count;
      mesh.vertices.resize(element.count);
      if (coloured) mesh.colours.resize(element.count);
      std::vector<double> values(element.properties.size());
      for (uint64_t v = 0; v < element.count; ++v) {
        cursor.locate("vertex", v);
        for (size_t i = 0; i < element.properties.size(); ++i) {
          const Property& p = element.properties[i];
          if (p.is_list) {
            const double n = cursor.read(p.count_type);
            if (n < 0) cursor.fail("negative list length");
            for (uint64_t k = 0; k < static_cast<uint64_t>(n); ++k) cursor.read(p.type);
          } else {
            values[i] = cursor.read(p.type);
          }
        }
        Eigen::Vector3d position(values[axis_of[0]], values[axis_of[1]], values[axis_of[2]]);
        if (!position.allFinite()) cursor.fail("coordinates are not finite");
        mesh.vertices[v] = position.cast<float>();
        if (coloured) {
          Eigen::Vector3d colour;
          for (int c = 0; c < 3; ++c)
            colour[c] = values[colour_of[c]] / colour_scale(element.properties[colour_of[c]].type);
          if (!colour.allFinite()) cursor.fail("colour is not finite");
          mesh.colours[v] = colour.cast<float>();
        }
      }
    } else if (element.name == "face") {
      int list_of = -1;
      for (size_t i = 0; i < element.properties.size(); ++i) {
        const Property& p = element.properties[i];
        if (p.is_list && (p.name == "vertex_indices" || p.name == "vertex_index")) list_of = static_cast<int>(i);
      }
      if (list_of < 0) throw std::runtime_error(path + ": face element has no 'vertex_indices' list");
      if (!is_integer(element.properties[list_of].type))
        throw std::runtime_error(path + ": face vertex indices are not of an integer type");
      mesh.faces.reserve(element.count);
      std::vector<int> polygon;
      for (uint64_t f = 0; f < element.count; ++f) {
        cursor.locate("face", f);
        for (size_t i = 0; i < element.properties.size(); ++i) {
          const Property& p = element.properties[i];
          if (!p.is_list) {
            cursor.read(p.type);
            continue;
          }
          const double n = cursor.read(p.count_type);
          if (n < 0) cursor.fail("negative list length");
          if (static_cast<int>(i) != list_of) {
            for (uint64_t k = 0; k < static_cast<uint64_t>(n); ++k) cursor.read(p.type);
            continue;
          }
          if (n < 3) cursor.fail("polygon has " + std::to_string(static_cast<int64_t>(n)) + " vertices (at least 3 expected)");
          polygon.resize(static_cast<size_t>(n));
          for (int& index : polygon) {
            const double value = cursor.read(p.type);
            if (!saw_vertices || value < 0 || value >= static_cast<double>(vertex_count))
              cursor.fail("vertex index " + std::to_string(static_cast<int64_t>(value)) + " is out of range (" +
                          std::to_string(vertex_count) + " vertices)");
            index = static_cast<int>(value);
          }
          for (size_t k = 1; k + 1 < polygon.size(); ++k) mesh.faces.emplace_back(polygon[0], polygon[k], polygon[k + 1]);
        }
      }
    } else {
      for (uint64_t e = 0; e < element.count; ++e) {
        cursor.locate(element.name, e);
        for (const Property& p : element.properties) {
          const uint64_t n = p.is_list ? static_cast<uint64_t>(std::max(0.0, cursor.read(p.count_type))) : 1;
          for (uint64_t k = 0; k < n; ++k) cursor.read(p.type);
        }
      }
    }
  }
  if (!saw_vertices) throw std::runtime_error(path + ": PLY has no 'vertex' element");
  return mesh;
}

void write_ply(const std::filesystem::path& path, const Mesh& mesh, PlyFormat format) {
  validate_mesh(mesh);
  const bool coloured = mesh.has_colours();
  std::ostringstream out;
  out << "ply\nformat " << (format == PlyFormat::Ascii ? "ascii" : "binary_little_endian") << " 1.0\n"
      << "comment written by slaim\n"
      << "element vertex " << mesh.vertices.size() << "\n"
      << "property float x\nproperty float y\nproperty float z\n";
  if (coloured) out << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  out << "element face " << mesh.faces.size() << "\nproperty list uchar int vertex_indices\nend_header\n";

  auto to_byte = [](float c) {
    return static_cast<uint8_t>(std::lround(std::clamp(c, 0.0f, 1.0f) * 255.0f));
  };
  std::string body;
  if (format == PlyFormat::Ascii) {
    std::ostringstream text;
    text.precision(9);
    for (size_t v = 0; v < mesh.vertices.size(); ++v) {
      const Eigen::Vector3f& p = mesh.vertices[v];
      text << p.x() << ' ' << p.y() << ' ' << p.z();
      if (coloured)
        for (int c = 0; c < 3; ++c) text << ' ' << int(to_byte(mesh.colours[v][c]));
      text << '\n';
    }
    for (const Eigen::Vector3i& f : mesh.faces) text << "3 " << f[0] << ' ' << f[1] << ' ' << f[2] << '\n';
    body = text.str();
  } else {
    const size_t vertex_bytes = 12 + (coloured ? 3 : 0);
    body.resize(mesh.vertices.size() * vertex_bytes + mesh.faces.size() * 13);
    char* cursor = body.data();
    for (size_t v = 0; v < mesh.vertices.size(); ++v) {
      std::memcpy(cursor, mesh.vertices[v].data(), 12);
      cursor += 12;
      if (coloured)
        for (int c = 0; c < 3; ++c) *cursor++ = static_cast<char>(to_byte(mesh.colours[v][c]));
    }
    for (const Eigen::Vector3i& f : mesh.faces) {
      *cursor++ = 3;
      std::memcpy(cursor, f.data(), 12);
      cursor += 12;
    }
  }
  write_file_atomically(path, out.str() + body);
}

}  // namespace slaim::io
