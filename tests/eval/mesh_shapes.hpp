#pragma once
// Small analytic meshes the eval tests share.
#include <cmath>
#include <numbers>

#include "slaim/eval/mesh.hpp"

namespace slaim::eval::test {

// A size x size square in the plane z = height, centred on (cx, cy), split into n x n cells;
// normals face -z (towards a camera at the origin looking along +z).
inline Mesh square(float size, int n, float height, float cx = 0, float cy = 0) {
  Mesh mesh;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i)
      mesh.vertices.emplace_back(cx + size * (float(i) / n - 0.5f), cy + size * (float(j) / n - 0.5f), height);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const int a = j * (n + 1) + i, b = a + 1, c = a + n + 1, d = c + 1;
      mesh.faces.emplace_back(a, c, b);
      mesh.faces.emplace_back(b, c, d);
    }
  return mesh;
}

inline Mesh uv_sphere(float radius, int stacks, int slices) {
  Mesh mesh;
  for (int s = 0; s <= stacks; ++s) {
    const float theta = std::numbers::pi_v<float> * s / stacks;
    for (int l = 0; l < slices; ++l) {
      const float phi = 2 * std::numbers::pi_v<float> * l / slices;
      mesh.vertices.emplace_back(radius * std::sin(theta) * std::cos(phi), radius * std::sin(theta) * std::sin(phi),
                                 radius * std::cos(theta));
    }
  }
  for (int s = 0; s < stacks; ++s)
    for (int l = 0; l < slices; ++l) {
      const int a = s * slices + l, b = s * slices + (l + 1) % slices, c = a + slices, d = b + slices;
      if (s > 0) mesh.faces.emplace_back(a, c, b);
      if (s + 1 < stacks) mesh.faces.emplace_back(b, c, d);
    }
  return mesh;
}

}  // namespace slaim::eval::test
