#pragma once
// PLY meshes: a binary little-endian writer (atomic) and a reader for ascii and binary files.
#include <filesystem>

#include "slaim/mesh.hpp"

namespace slaim::io {

enum class PlyFormat { BinaryLittleEndian, Ascii };

// Vertices as float x y z, colours (when the mesh has them) as uchar red green blue, faces as
// "list uchar int vertex_indices". Written to a temporary file beside `path`, then renamed.
void write_ply(const std::filesystem::path& path, const Mesh& mesh, PlyFormat format = PlyFormat::BinaryLittleEndian);

// Reads ascii, binary_little_endian and binary_big_endian files: vertex x y z of any numeric
// type, optional red green blue (integers scaled by their type's maximum, floats as they are),
// faces from a "vertex_indices" (or "vertex_index") list of any integer types; polygons are
// split into triangle fans; other elements and properties are skipped. Throws
// std::runtime_error naming the file and what was wrong (truncated data, malformed header,
// face index out of range, non-finite coordinates).
Mesh read_ply(const std::filesystem::path& path);

}  // namespace slaim::io
