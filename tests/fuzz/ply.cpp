// PLY meshes, ascii and binary (slaim eval mesh reads any tool's output).
#include "fuzz_input.hpp"
#include "slaim/io/ply.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::filesystem::path path = slaim::fuzz::write_input(data, size, "mesh.ply");
  slaim::fuzz::expect_parsed_or_rejected(path.string(), [&] {
    const slaim::Mesh mesh = slaim::io::read_ply(path);
    for (const auto& face : mesh.faces)
      for (int i = 0; i < 3; ++i)
        if (face[i] < 0 || size_t(face[i]) >= mesh.vertices.size()) slaim::fuzz::fail("a face indexes past the vertices");
  });
  return 0;
}
