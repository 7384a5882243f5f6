#include "slaim/io/file.hpp"
#include "slaim/io/synthetic.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "slaim/io/ply.hpp"
#include "slaim/io/png.hpp"
#include "yaml_file.hpp"

namespace slaim::io {
namespace {

using Eigen::Vector3d;

// ---------------------------------------------------------------- procedural textures

uint32_t hash(int32_t x, int32_t y, int32_t z, uint32_t seed) {
  uint32_t h = seed * 0x9E3779B9u;
  for (uint32_t v : {static_cast<uint32_t>(x), static_cast<uint32_t>(y), static_cast<uint32_t>(z)}) {
    h ^= v + 0x7F4A7C15u + (h << 6) + (h >> 2);
    h *= 0x85EBCA6Bu;
    h ^= h >> 13;
  }
  h *= 0xC2B2AE35u;
  return h ^ (h >> 16);
}

double unit_hash(int32_t x, int32_t y, int32_t z, uint32_t seed) { return hash(x, y, z, seed) * (1.0 / 4294967296.0); }

// Smoothly interpolated lattice noise in [0, 1].
double value_noise(const Vector3d& p, uint32_t seed) {
  const Vector3d floor = p.array().floor();
  const Vector3d f = p - floor;
  const Vector3d s = f.array() * f.array() * (3.0 - 2.0 * f.array());
  const int32_t x = static_cast<int32_t>(floor.x()), y = static_cast<int32_t>(floor.y()), z = static_cast<int32_t>(floor.z());
  double corners[8];
  for (int c = 0; c < 8; ++c) corners[c] = unit_hash(x + (c & 1), y + ((c >> 1) & 1), z + ((c >> 2) & 1), seed);
  auto lerp = [](double a, double b, double t) { return a + (b - a) * t; };
  const double x00 = lerp(corners[0], corners[1], s.x()), x10 = lerp(corners[2], corners[3], s.x());
  const double x01 = lerp(corners[4], corners[5], s.x()), x11 = lerp(corners[6], corners[7], s.x());
  return lerp(lerp(x00, x10, s.y()), lerp(x01, x11, s.y()), s.z());
}

// Weight of a feature of size `scale` seen with pixel footprint `footprint`: features smaller
// than two pixels fade out instead of aliasing into per-frame flicker.
double detail_weight(double scale, double footprint) {
  if (footprint <= 0) return 1.0;
  const double t = std::clamp((scale / footprint - 2.0) / 2.0, 0.0, 1.0);
  return t * t * (3.0 - 2.0 * t);
}

// Noise summed over octaves from `coarsest` down to `finest` (metres), centred on 0, in about [-0.5, 0.5].
double fractal_noise(const Vector3d& p, double coarsest, double finest, uint32_t seed, double footprint) {
  double sum = 0, norm = 0, amplitude = 1;
  for (double scale = coarsest; scale >= finest * 0.999; scale *= 0.5, amplitude *= 0.6) {
    sum += amplitude * detail_weight(scale, footprint) * (value_noise(p / scale, seed++) - 0.5);
    norm += amplitude;
  }
  return sum / norm * 1.6;
}

enum class Pattern { Checker, Stripes, Tiles, Planks, Marble, Blotches };

struct Material {
  Pattern pattern;
  Vector3d first, second;  // the pattern's two colours
  double scale;            // metres of the pattern's main feature
  uint32_t seed;
};

Vector3d albedo(const Material& m, const Vector3d& p, const Vector3d& normal, double footprint) {
  double mix = 0;
  double shade = 0;
  switch (m.pattern) {
    case Pattern::Checker: {
      const Vector3d q = (p / m.scale).array().floor();
      mix = (static_cast<int64_t>(q.x() + q.y() + q.z()) & 1) ? 1.0 : 0.0;
      mix = 0.5 + (mix - 0.5) * detail_weight(m.scale, footprint);
      break;
    }
    case Pattern::Stripes: {
      const double phase = (p.x() + 0.6 * p.y() + 0.35 * p.z()) / m.scale;
      mix = 0.5 + 0.5 * std::sin(2 * std::numbers::pi * phase) * detail_weight(m.scale, footprint);
      break;
    }
    case Pattern::Tiles: {
      const Vector3d q = p / m.scale;
      const Vector3d f = q.array() - q.array().floor();
      // Grout lines where a coordinate of the (planar) surface sits near a tile border.
      double grout = 0;
      for (int a = 0; a < 3; ++a)
        if (std::abs(normal[a]) < 0.5) grout = std::max(grout, (f[a] < 0.04 || f[a] > 0.96) ? 1.0 : 0.0);
      grout *= detail_weight(0.08 * m.scale, footprint);
      const Vector3d cell = q.array().floor();
      mix = unit_hash(int32_t(cell.x()), int32_t(cell.y()), int32_t(cell.z()), m.seed + 7) * (1 - grout);
      shade = -0.35 * grout;
      break;
    }
    case Pattern::Planks: {
      const double plank = std::floor(p.y() / m.scale);
      const double along = p.x() + 1.7 * unit_hash(int32_t(plank), 0, 0, m.seed);
      mix = unit_hash(int32_t(plank), int32_t(std::floor(along / (4 * m.scale))), 0, m.seed + 3);
      const Vector3d grain(p.x() * 0.15, p.y() * 3.0, p.z());
      shade = 0.25 * fractal_noise(grain, 0.2, 0.02, m.seed + 11, footprint);
      break;
    }
    case Pattern::Marble: {
      mix = std::clamp(0.5 + fractal_noise(p, m.scale, m.scale / 8, m.seed, footprint) * 1.4, 0.0, 1.0);
      break;
    }
    case Pattern::Blotches: {
      const double n = fractal_noise(p, m.scale, m.scale / 2, m.seed, footprint);
      mix = std::clamp(0.5 + 6.0 * n, 0.0, 1.0);
      break;
    }
  }
  // Every surface carries detail at a few centimetres too, so tracking has texture at all scales.
  shade += 0.3 * fractal_noise(p, 0.24, 0.015, m.seed + 101, footprint);
  const Vector3d colour = (1 - mix) * m.first + mix * m.second;
  return (colour * (1.0 + shade)).cwiseMax(0.0).cwiseMin(1.0);
}

// ---------------------------------------------------------------- geometry

enum class Shape { RoomInterior, Box, Sphere, Cylinder };

// Face ids of box-like shapes: 2 * axis + (1 for the + side). Cylinders: 0 side, 1 caps.
struct Primitive {
  Shape shape;
  Vector3d center;     // boxes and the room: centre; cylinders: centre of the axis
  Vector3d half;       // box half extents; sphere: x = radius; cylinder: x = radius, z = half height
  double yaw = 0;      // rotation about z of boxes
  std::array<int, 6> material{};
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  // world from local
};

struct LocalHit {
  double t;
  Vector3d local_normal;
  int face;
};

// Slab test in the primitive's frame; from outside the nearest entry, from inside (the room) the exit.
std::optional<LocalHit> intersect_box(const Vector3d& o, const Vector3d& d, const Vector3d& half, bool from_inside) {
  double t_near = -std::numeric_limits<double>::infinity(), t_far = std::numeric_limits<double>::infinity();
  int near_axis = -1, far_axis = -1;
  for (int a = 0; a < 3; ++a) {
    if (std::abs(d[a]) < 1e-15) {
      if (std::abs(o[a]) > half[a]) return std::nullopt;
      continue;
    }
    double t0 = (-half[a] - o[a]) / d[a], t1 = (half[a] - o[a]) / d[a];
    if (t0 > t1) std::swap(t0, t1);
    if (t0 > t_near) {
      t_near = t0;
      near_axis = a;
    }
    if (t1 < t_far) {
      t_far = t1;
      far_axis = a;
    }
  }
  if (t_near > t_far) return std::nullopt;
  if (from_inside) {
    if (t_far <= 0 || far_axis < 0) return std::nullopt;
    const int side = d[far_axis] > 0 ? 1 : 0;
    Vector3d n = Vector3d::Zero();
    n[far_axis] = side ? -1.0 : 1.0;  // facing into the room
    return LocalHit{t_far, n, 2 * far_axis + side};
  }
  if (t_near <= 0 || near_axis < 0) return std::nullopt;
  const int side = d[near_axis] < 0 ? 1 : 0;
  Vector3d n = Vector3d::Zero();
  n[near_axis] = side ? 1.0 : -1.0;
  return LocalHit{t_near, n, 2 * near_axis + side};
}

std::optional<LocalHit> intersect_sphere(const Vector3d& o, const Vector3d& d, double radius) {
  const double b = o.dot(d), c = o.squaredNorm() - radius * radius;
  const double discriminant = b * b - c;
  if (discriminant < 0) return std::nullopt;
  const double t = -b - std::sqrt(discriminant);
  if (t <= 0) return std::nullopt;
  return LocalHit{t, (o + t * d) / radius, 0};
}

std::optional<LocalHit> intersect_cylinder(const Vector3d& o, const Vector3d& d, double radius, double half_height) {
  std::optional<LocalHit> best;
  const double a = d.x() * d.x() + d.y() * d.y();
  if (a > 1e-15) {
    const double b = o.x() * d.x() + o.y() * d.y(), c = o.x() * o.x() + o.y() * o.y() - radius * radius;
    const double discriminant = b * b - a * c;
    if (discriminant >= 0) {
      const double t = (-b - std::sqrt(discriminant)) / a;
      const double z = o.z() + t * d.z();
      if (t > 0 && std::abs(z) <= half_height)
        best = LocalHit{t, Vector3d(o.x() + t * d.x(), o.y() + t * d.y(), 0) / radius, 0};
    }
  }
  if (std::abs(d.z()) > 1e-15)
    for (double cap : {-half_height, half_height}) {
      const double t = (cap - o.z()) / d.z();
      const Vector3d p = o + t * d;
      if (t > 0 && p.x() * p.x() + p.y() * p.y() <= radius * radius && (!best || t < best->t))
        best = LocalHit{t, Vector3d(0, 0, cap > 0 ? 1.0 : -1.0), 1};
    }
  return best;
}

// ---------------------------------------------------------------- tessellation

// A grid of quads over the parallelogram origin + s * u + t * v, normal along u x v.
void add_patch(Mesh& mesh, const Vector3d& origin, const Vector3d& u, const Vector3d& v, double max_edge) {
  const int nu = std::max(1, static_cast<int>(std::ceil(u.norm() / max_edge)));
  const int nv = std::max(1, static_cast<int>(std::ceil(v.norm() / max_edge)));
  const int base = static_cast<int>(mesh.vertices.size());
  for (int j = 0; j <= nv; ++j)
    for (int i = 0; i <= nu; ++i)
      mesh.vertices.push_back((origin + u * (double(i) / nu) + v * (double(j) / nv)).cast<float>());
  for (int j = 0; j < nv; ++j)
    for (int i = 0; i < nu; ++i) {
      const int a = base + j * (nu + 1) + i, b = a + 1, c = a + nu + 1, d = c + 1;
      mesh.faces.emplace_back(a, b, d);
      mesh.faces.emplace_back(a, d, c);
    }
}

// The six faces of a box in its own frame; `inward` flips them to face the inside (the room).
void add_box_faces(Mesh& mesh, const Vector3d& half, bool inward, double max_edge, std::vector<int>& face_of_vertex) {
  for (int axis = 0; axis < 3; ++axis)
    for (int side = 0; side < 2; ++side) {
      const int u_axis = (axis + 1) % 3, v_axis = (axis + 2) % 3;
      Vector3d origin = -half;
      origin[axis] = side ? half[axis] : -half[axis];
      Vector3d u = Vector3d::Zero(), v = Vector3d::Zero();
      u[u_axis] = 2 * half[u_axis];
      v[v_axis] = 2 * half[v_axis];
      // u x v points along +axis; the outward normal of the - side points the other way.
      const bool flip = (side == 0) != inward;
      const size_t before = mesh.vertices.size();
      if (flip) add_patch(mesh, origin, v, u, max_edge);
      else add_patch(mesh, origin, u, v, max_edge);
      face_of_vertex.resize(mesh.vertices.size(), 2 * axis + side);
      (void)before;
    }
}

void add_sphere(Mesh& mesh, double radius, int stacks, int slices) {
  const int base = static_cast<int>(mesh.vertices.size());
  mesh.vertices.emplace_back(0.f, 0.f, float(radius));
  for (int s = 1; s < stacks; ++s) {
    const double theta = std::numbers::pi * s / stacks;
    for (int l = 0; l < slices; ++l) {
      const double phi = 2 * std::numbers::pi * l / slices;
      mesh.vertices.push_back((radius * Vector3d(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta))).cast<float>());
    }
  }
  mesh.vertices.emplace_back(0.f, 0.f, float(-radius));
  const int south = static_cast<int>(mesh.vertices.size()) - 1;
  auto ring = [&](int s, int l) { return base + 1 + (s - 1) * slices + (l % slices); };
  for (int l = 0; l < slices; ++l) mesh.faces.emplace_back(base, ring(1, l), ring(1, l + 1));
  for (int s = 1; s + 1 < stacks; ++s)
    for (int l = 0; l < slices; ++l) {
      mesh.faces.emplace_back(ring(s, l), ring(s + 1, l), ring(s + 1, l + 1));
      mesh.faces.emplace_back(ring(s, l), ring(s + 1, l + 1), ring(s, l + 1));
    }
  for (int l = 0; l < slices; ++l) mesh.faces.emplace_back(ring(stacks - 1, l), south, ring(stacks - 1, l + 1));
}

void add_cylinder(Mesh& mesh, double radius, double half_height, int segments, double max_edge,
                  std::vector<int>& face_of_vertex) {
  const int rows = std::max(1, static_cast<int>(std::ceil(2 * half_height / max_edge)));
  const int base = static_cast<int>(mesh.vertices.size());
  for (int r = 0; r <= rows; ++r)
    for (int s = 0; s < segments; ++s) {
      const double phi = 2 * std::numbers::pi * s / segments;
      mesh.vertices.push_back(Vector3d(radius * std::cos(phi), radius * std::sin(phi), -half_height + 2 * half_height * r / rows).cast<float>());
    }
  auto at = [&](int r, int s) { return base + r * segments + (s % segments); };
  for (int r = 0; r < rows; ++r)
    for (int s = 0; s < segments; ++s) {
      mesh.faces.emplace_back(at(r, s), at(r, s + 1), at(r + 1, s + 1));
      mesh.faces.emplace_back(at(r, s), at(r + 1, s + 1), at(r + 1, s));
    }
  face_of_vertex.resize(mesh.vertices.size(), 0);
  for (int cap = 0; cap < 2; ++cap) {
    const double z = cap ? half_height : -half_height;
    const int center = static_cast<int>(mesh.vertices.size());
    mesh.vertices.emplace_back(0.f, 0.f, float(z));
    for (int s = 0; s < segments; ++s) {
      const double phi = 2 * std::numbers::pi * s / segments;
      mesh.vertices.push_back(Vector3d(radius * std::cos(phi), radius * std::sin(phi), z).cast<float>());
    }
    for (int s = 0; s < segments; ++s) {
      const int a = center + 1 + s, b = center + 1 + (s + 1) % segments;
      if (cap) mesh.faces.emplace_back(center, a, b);
      else mesh.faces.emplace_back(center, b, a);
    }
    face_of_vertex.resize(mesh.vertices.size(), 1);
  }
}

Eigen::Isometry3d look_at(const Vector3d& eye, const Vector3d& target, double roll) {
  const Vector3d forward = (target - eye).normalized();
  const Vector3d right = forward.cross(Vector3d::UnitZ()).normalized();
  const Vector3d down = forward.cross(right);
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear().col(0) = right;
  pose.linear().col(1) = down;
  pose.linear().col(2) = forward;
  pose.linear() = pose.linear() * Eigen::AngleAxisd(roll, Vector3d::UnitZ()).toRotationMatrix();
  pose.translation() = eye;
  return pose;
}

std::string frame_name(uint32_t index) {
  char name[32];
  std::snprintf(name, sizeof(name), "%06u.png", index);
  return name;
}

std::string timestamp_text(double t) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.6f", t);
  return text;
}

}  // namespace

// ---------------------------------------------------------------- the scene

void SyntheticSceneOptions::validate() const {
  auto fail = [](const std::string& what) { throw std::invalid_argument("synthetic scene: " + what); };
  if (width < 8 || height < 8) fail("width and height must be at least 8 pixels");
  if (width > 8192 || height > 8192) fail("width and height must be at most 8192 pixels");
  if (frames == 0) fail("frames must be at least 1");
  if (fx < 0 || fy < 0) fail("fx and fy must be positive (or 0 for the default)");
  if (!(room_size.x() >= 2.0 && room_size.y() >= 1.5 && room_size.z() >= 2.0))
    fail("room size must be at least 2 x 1.5 x 2 m");
  if (!(room_size.maxCoeff() <= 50.0)) fail("room size must be at most 50 m");
  if (!(depth_noise >= 0 && depth_noise <= 0.1)) fail("depth_noise must be in [0, 0.1] metres");
  if (!(hole_fraction >= 0 && hole_fraction < 1)) fail("hole_fraction must be in [0, 1)");
  if (!(std::abs(orbit_speed) <= 90)) fail("orbit_speed must be within [-90, 90] degrees per second");
  if (!(wobble >= 0 && wobble <= 0.2)) fail("wobble must be in [0, 0.2] metres");
  if (!(frame_rate > 0)) fail("frame_rate must be positive");
  if (threads == 0) fail("threads must be at least 1");
}

struct SyntheticScene::Impl {
  SyntheticSceneOptions options;
  Intrinsics intrinsics;
  std::vector<Material> materials;
  std::vector<Primitive> primitives;
  std::array<double, 9> wobble_phase{};

  explicit Impl(const SyntheticSceneOptions& o) : options(o) {
    options.validate();
    intrinsics.width = o.width;
    intrinsics.height = o.height;
    intrinsics.fx = o.fx > 0 ? o.fx : 0.8 * o.width;
    intrinsics.fy = o.fy > 0 ? o.fy : intrinsics.fx;
    intrinsics.cx = o.cx > 0 ? o.cx : 0.5 * (o.width - 1.0);
    intrinsics.cy = o.cy > 0 ? o.cy : 0.5 * (o.height - 1.0);
    build();
    std::mt19937_64 rng(o.seed * 0x9E3779B97F4A7C15ull + 1);
    std::uniform_real_distribution<double> angle(0, 2 * std::numbers::pi);
    for (double& phase : wobble_phase) phase = angle(rng);
  }

  int add_material(Pattern pattern, Vector3d first, Vector3d second, double scale) {
    const uint32_t seed = static_cast<uint32_t>(options.seed * 1000003u + materials.size() * 7919u);
    materials.push_back({pattern, first, second, scale, seed});
    return static_cast<int>(materials.size()) - 1;
  }

  void build() {
    const Vector3d room = options.room_size;
    // Objects keep their size; their floor positions follow the room's, relative to 4 x 3 m.
    const double sx = room.x() / 4.0, sy = room.y() / 3.0;

    const int floor = add_material(Pattern::Planks, {0.55, 0.36, 0.2}, {0.72, 0.52, 0.3}, 0.18);
    const int ceiling = add_material(Pattern::Blotches, {0.85, 0.85, 0.8}, {0.65, 0.68, 0.7}, 0.6);
    const int wall_a = add_material(Pattern::Stripes, {0.75, 0.7, 0.55}, {0.45, 0.55, 0.7}, 0.35);
    const int wall_b = add_material(Pattern::Tiles, {0.3, 0.5, 0.45}, {0.8, 0.85, 0.75}, 0.3);
    const int wall_c = add_material(Pattern::Marble, {0.8, 0.55, 0.5}, {0.4, 0.25, 0.35}, 0.8);
    const int wall_d = add_material(Pattern::Checker, {0.9, 0.88, 0.8}, {0.35, 0.4, 0.5}, 0.4);
    const int table_top = add_material(Pattern::Marble, {0.25, 0.2, 0.18}, {0.6, 0.5, 0.4}, 0.3);
    const int metal = add_material(Pattern::Stripes, {0.6, 0.6, 0.62}, {0.3, 0.3, 0.32}, 0.05);
    const int crate = add_material(Pattern::Checker, {0.8, 0.3, 0.2}, {0.95, 0.8, 0.3}, 0.1);
    const int parcel = add_material(Pattern::Tiles, {0.2, 0.35, 0.7}, {0.7, 0.8, 0.95}, 0.07);
    const int cabinet = add_material(Pattern::Blotches, {0.3, 0.55, 0.3}, {0.85, 0.9, 0.6}, 0.15);
    const int ball = add_material(Pattern::Stripes, {0.9, 0.2, 0.3}, {0.95, 0.95, 0.9}, 0.12);
    const int lamp = add_material(Pattern::Checker, {0.1, 0.1, 0.1}, {0.9, 0.9, 0.3}, 0.06);

    auto add = [&](Shape shape, Vector3d center, Vector3d half, double yaw, std::array<int, 6> material) {
      Primitive p{shape, center, half, yaw, material};
      p.rotation = Eigen::AngleAxisd(yaw, Vector3d::UnitZ()).toRotationMatrix();
      primitives.push_back(p);
    };
    add(Shape::RoomInterior, {0, 0, room.z() / 2}, room / 2, 0, {wall_c, wall_a, wall_b, wall_d, floor, ceiling});
    // A table with thin legs, a box on it, crates on the floor, a tall cabinet, a ball and a lamp pole.
    const Vector3d table(0.2 * sx, 0.15 * sy, 0.0);
    add(Shape::Box, table + Vector3d(0, 0, 0.72), {0.55, 0.32, 0.02}, 0.1,
        {table_top, table_top, table_top, table_top, table_top, table_top});
    const Eigen::Matrix3d table_yaw = Eigen::AngleAxisd(0.1, Vector3d::UnitZ()).toRotationMatrix();
    for (int corner = 0; corner < 4; ++corner) {
      const Vector3d offset(corner & 1 ? 0.48 : -0.48, corner & 2 ? 0.25 : -0.25, 0.35);
      add(Shape::Cylinder, table + table_yaw * offset, {0.02, 0.02, 0.35}, 0, {metal, metal});
    }
    add(Shape::Box, table + Vector3d(0.15, -0.05, 0.74 + 0.08), {0.13, 0.1, 0.08}, -0.3,
        {parcel, parcel, parcel, parcel, parcel, parcel});
    add(Shape::Box, {-0.9 * sx, 0.6 * sy, 0.225}, {0.25, 0.2, 0.225}, 0.45, {crate, crate, crate, crate, crate, crate});
    add(Shape::Box, {1.45 * sx, 0.95 * sy, 0.55}, {0.22, 0.2, 0.55}, -0.2,
        {cabinet, cabinet, cabinet, cabinet, cabinet, cabinet});
    add(Shape::Sphere, {-0.55 * sx, -0.45 * sy, 0.25}, {0.25, 0.25, 0.25}, 0, {ball});
    add(Shape::Cylinder, {-1.5 * sx, -1.05 * sy, 0.8}, {0.015, 0.015, 0.8}, 0, {lamp, lamp});
  }

  Eigen::Isometry3d pose(uint32_t index) const {
    // Motion is a function of time, not of the sequence's length, so a short sequence is the
    // start of a long one and the motion between frames does not depend on the frame count.
    const double t = index / options.frame_rate;
    const Vector3d room = options.room_size;
    // Speed eases in over the first half second (smoothstep), like a person starting to walk;
    // `travelled` is the integral of that speed, in seconds at full speed.
    const double ease = 0.5, x = std::min(t, ease) / ease;
    const double travelled = ease * (x * x * x - 0.5 * x * x * x * x) + std::max(0.0, t - ease);
    const double angle = -std::numbers::pi / 2 - 0.3 + options.orbit_speed * std::numbers::pi / 180 * travelled;
    Vector3d eye(0.37 * room.x() * std::cos(angle), 0.37 * room.y() * std::sin(angle),
                 1.35 + 0.1 * std::sin(2 * std::numbers::pi * t / 6));
    Vector3d target(0.1 * room.x() / 4, 0.15 * room.y() / 3, 0.65);
    const double w = options.wobble;
    const double frequencies[3] = {0.7, 1.13, 1.61};
    for (int a = 0; a < 3; ++a) {
      eye[a] += w * std::sin(2 * std::numbers::pi * frequencies[a] * t + wobble_phase[a]);
      target[a] += 3 * w * std::sin(2 * std::numbers::pi * frequencies[(a + 1) % 3] * t + wobble_phase[3 + a]);
    }
    const double roll = 1.5 * w * std::sin(2 * std::numbers::pi * 0.9 * t + wobble_phase[6]);
    return look_at(eye, target, roll);
  }

  std::optional<Hit> trace(const Vector3d& origin, const Vector3d& direction, double footprint) const {
    double best_t = std::numeric_limits<double>::infinity();
    const Primitive* best = nullptr;
    LocalHit best_hit{};
    Vector3d best_local_point;
    for (const Primitive& p : primitives) {
      const Vector3d o = p.rotation.transpose() * (origin - p.center);
      const Vector3d d = p.rotation.transpose() * direction;
      std::optional<LocalHit> hit;
      switch (p.shape) {
        case Shape::RoomInterior: hit = intersect_box(o, d, p.half, true); break;
        case Shape::Box: hit = intersect_box(o, d, p.half, false); break;
        case Shape::Sphere: hit = intersect_sphere(o, d, p.half.x()); break;
        case Shape::Cylinder: hit = intersect_cylinder(o, d, p.half.x(), p.half.z()); break;
      }
      if (hit && hit->t < best_t) {
        best_t = hit->t;
        best = &p;
        best_hit = *hit;
        best_local_point = o + hit->t * d;
      }
    }
    if (!best) return std::nullopt;
    Hit hit;
    hit.distance = best_t;
    hit.normal = best->rotation * best_hit.local_normal;
    hit.albedo = surface_albedo(*best, best_hit.face, best_local_point, best_hit.local_normal, footprint * best_t);
    return hit;
  }

  Vector3d surface_albedo(const Primitive& p, int face, const Vector3d& local_point, const Vector3d& local_normal,
                          double footprint) const {
    // Patterns live in the object's frame so they move with it; the room's in world coordinates.
    const Vector3d texture_point = local_point + (p.shape == Shape::RoomInterior ? p.center : Vector3d::Zero());
    return albedo(materials[p.material[face]], texture_point, local_normal, footprint);
  }

  Frame render_view(const Eigen::Isometry3d& camera_to_world) const {
    Frame frame;
    frame.intrinsics = intrinsics;
    const uint32_t w = intrinsics.width, h = intrinsics.height;
    frame.rgb.resize(size_t(w) * h * 3);
    frame.depth.resize(size_t(w) * h);
    const Eigen::Matrix3d rotation = camera_to_world.linear();
    const Vector3d origin = camera_to_world.translation();
    const double footprint = 1.0 / std::max(intrinsics.fx, intrinsics.fy);
    auto render_rows = [&](uint32_t first_row, uint32_t step) {
      for (uint32_t v = first_row; v < h; v += step)
        for (uint32_t u = 0; u < w; ++u) {
          const Vector3d ray_camera((u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy, 1.0);
          const double ray_length = ray_camera.norm();
          const Vector3d direction = rotation * (ray_camera / ray_length);
          const std::optional<Hit> hit = trace(origin, direction, footprint);
          const size_t pixel = size_t(v) * w + u;
          if (!hit) {
            frame.depth[pixel] = 0;
            for (int c = 0; c < 3; ++c) frame.rgb[3 * pixel + c] = 0;
            continue;
          }
          frame.depth[pixel] = static_cast<float>(hit->distance / ray_length);
          for (int c = 0; c < 3; ++c)
            frame.rgb[3 * pixel + c] = static_cast<uint8_t>(std::lround(std::clamp(hit->albedo[c], 0.0, 1.0) * 255.0));
        }
    };
    const uint32_t threads = std::min(options.threads, h);
    std::vector<std::thread> workers;
    for (uint32_t t = 1; t < threads; ++t) workers.emplace_back(render_rows, t, threads);
    render_rows(0, threads);
    for (std::thread& worker : workers) worker.join();
    return frame;
  }

  void degrade_depth(Frame& frame, uint32_t index) const {
    const uint32_t w = intrinsics.width, h = intrinsics.height;
    std::mt19937_64 rng(options.seed * 0xD1B54A32D192ED03ull + index * 0x9E3779B97F4A7C15ull + 17);
    if (options.depth_noise > 0) {
      std::normal_distribution<double> gaussian(0.0, 1.0);
      for (float& z : frame.depth)
        if (z > 0) z = std::max(0.0f, static_cast<float>(z + options.depth_noise * z * z * gaussian(rng)));
    }
    if (options.hole_fraction > 0) {
      // Blobs a few pixels across, like a Kinect's missing returns; the threshold is the
      // quantile that removes exactly the asked share of pixels.
      const double blob = std::max(3.0, w / 40.0);
      const uint32_t noise_seed = static_cast<uint32_t>(rng());
      std::vector<float> score(size_t(w) * h);
      for (uint32_t v = 0; v < h; ++v)
        for (uint32_t u = 0; u < w; ++u)
          score[size_t(v) * w + u] = static_cast<float>(
              fractal_noise(Vector3d(u / blob, v / blob, 0.5), 1.0, 0.25, noise_seed, 0) + 1e-6 * unit_hash(u, v, 0, noise_seed));
      const size_t holes = static_cast<size_t>(std::llround(options.hole_fraction * score.size()));
      if (holes > 0) {
        std::vector<float> sorted = score;
        std::nth_element(sorted.begin(), sorted.begin() + (holes - 1), sorted.end());
        const float threshold = sorted[holes - 1];
        for (size_t i = 0; i < score.size(); ++i)
          if (score[i] <= threshold) frame.depth[i] = 0;
      }
    }
  }

  Mesh mesh() const {
    Mesh scene;
    for (const Primitive& p : primitives) {
      Mesh part;
      std::vector<int> face_of_vertex;
      switch (p.shape) {
        case Shape::RoomInterior: add_box_faces(part, p.half, true, 0.05, face_of_vertex); break;
        case Shape::Box: add_box_faces(part, p.half, false, 0.05, face_of_vertex); break;
        case Shape::Sphere:
          add_sphere(part, p.half.x(), 32, 64);
          face_of_vertex.assign(part.vertices.size(), 0);
          break;
        case Shape::Cylinder: add_cylinder(part, p.half.x(), p.half.z(), 16, 0.1, face_of_vertex); break;
      }
      part.colours.resize(part.vertices.size());
      for (size_t v = 0; v < part.vertices.size(); ++v) {
        const Vector3d point = part.vertices[v].cast<double>();
        const int face = face_of_vertex[v];
        Vector3d normal = Vector3d::Zero();
        if (p.shape == Shape::Sphere) normal = point.normalized();
        else if (p.shape == Shape::Cylinder) normal = face ? Vector3d(0, 0, point.z() > 0 ? 1 : -1) : Vector3d(point.x(), point.y(), 0).normalized();
        else normal[face / 2] = 1;
        part.colours[v] = surface_albedo(p, face, point, normal, 0).cast<float>();
      }
      Eigen::Isometry3f to_world = Eigen::Isometry3f::Identity();
      to_world.linear() = p.rotation.cast<float>();
      to_world.translation() = p.center.cast<float>();
      append_mesh(scene, transformed(part, to_world));
    }
    return scene;
  }
};

SyntheticScene::SyntheticScene(const SyntheticSceneOptions& options) : impl_(std::make_unique<Impl>(options)) {}
SyntheticScene::~SyntheticScene() = default;
SyntheticScene::SyntheticScene(SyntheticScene&&) noexcept = default;
SyntheticScene& SyntheticScene::operator=(SyntheticScene&&) noexcept = default;

const SyntheticSceneOptions& SyntheticScene::options() const { return impl_->options; }
Intrinsics SyntheticScene::intrinsics() const { return impl_->intrinsics; }

Eigen::Isometry3d SyntheticScene::pose(uint32_t index) const {
  if (index >= impl_->options.frames)
    throw std::out_of_range("synthetic scene: frame " + std::to_string(index) + " of " +
                            std::to_string(impl_->options.frames));
  return impl_->pose(index);
}

Trajectory SyntheticScene::trajectory() const {
  Trajectory trajectory;
  for (uint32_t i = 0; i < impl_->options.frames; ++i) trajectory.push_back({i / impl_->options.frame_rate, pose(i)});
  return trajectory;
}

Frame SyntheticScene::render(uint32_t index) const {
  Frame frame = impl_->render_view(pose(index));
  impl_->degrade_depth(frame, index);
  frame.index = index;
  frame.timestamp = index / impl_->options.frame_rate;
  frame.ground_truth = pose(index);
  return frame;
}

Frame SyntheticScene::render_view(const Eigen::Isometry3d& camera_to_world) const {
  Frame frame = impl_->render_view(camera_to_world);
  frame.ground_truth = camera_to_world;
  return frame;
}

Mesh SyntheticScene::mesh() const { return impl_->mesh(); }

std::optional<SyntheticScene::Hit> SyntheticScene::trace(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                                                         double footprint) const {
  return impl_->trace(origin, direction.normalized(), footprint);
}

// ---------------------------------------------------------------- files

void generate_synthetic_scene(const SyntheticSceneOptions& options, const std::filesystem::path& out_dir) {
  const SyntheticScene scene(options);
  std::filesystem::create_directories(out_dir / "rgb");
  std::filesystem::create_directories(out_dir / "depth");
  const Intrinsics k = scene.intrinsics();
  std::ostringstream rgb_list, depth_list;
  rgb_list << "# color images\n# synthetic room, seed " << options.seed << "\n# timestamp filename\n";
  depth_list << "# depth maps\n# synthetic room, seed " << options.seed << "\n# timestamp filename\n";
  for (uint32_t i = 0; i < options.frames; ++i) {
    const Frame frame = scene.render(i);
    cv::Mat bgr(static_cast<int>(k.height), static_cast<int>(k.width), CV_8UC3);
    cv::Mat depth(static_cast<int>(k.height), static_cast<int>(k.width), CV_16UC1);
    for (uint32_t v = 0; v < k.height; ++v)
      for (uint32_t u = 0; u < k.width; ++u) {
        const size_t pixel = size_t(v) * k.width + u;
        bgr.at<cv::Vec3b>(int(v), int(u)) = cv::Vec3b(frame.rgb[3 * pixel + 2], frame.rgb[3 * pixel + 1], frame.rgb[3 * pixel]);
        depth.at<uint16_t>(int(v), int(u)) =
            static_cast<uint16_t>(std::clamp(std::lround(frame.depth[pixel] * 5000.0), 0L, 65535L));
      }
    const std::string name = frame_name(i);
    write_png_atomically(out_dir / "rgb" / name, bgr);
    write_png_atomically(out_dir / "depth" / name, depth);
    rgb_list << timestamp_text(frame.timestamp) << " rgb/" << name << '\n';
    depth_list << timestamp_text(frame.timestamp) << " depth/" << name << '\n';
  }
  write_file_atomically(out_dir / "rgb.txt", rgb_list.str());
  write_file_atomically(out_dir / "depth.txt", depth_list.str());
  write_tum_trajectory(out_dir / "groundtruth.txt", scene.trajectory());
  write_ply(out_dir / "mesh.ply", scene.mesh());
  write_camera_file(out_dir / "camera.yaml", CameraFile{k, 5000});
}

void write_camera_file(const std::filesystem::path& path, const CameraFile& camera) {
  const Intrinsics& k = camera.intrinsics;
  std::ostringstream text;
  text.precision(10);
  text << "# pinhole intrinsics (no distortion); metres = depth PNG value / depth_scale\n"
       << "fx: " << k.fx << "\nfy: " << k.fy << "\ncx: " << k.cx << "\ncy: " << k.cy << "\nwidth: " << k.width
       << "\nheight: " << k.height << "\ndepth_scale: " << camera.depth_scale << '\n';
  write_file_atomically(path, text.str());
}

CameraFile read_camera_file(const std::filesystem::path& path) {
  const std::string name = path.string();
  const YAML::Node root = load_yaml_file(path, "camera file");
  if (!root.IsMap()) throw std::runtime_error(name + ": expected a map of fx fy cx cy width height depth_scale");
  static const char* const keys[] = {"fx", "fy", "cx", "cy", "width", "height", "depth_scale"};
  for (const auto& entry : root) {
    const std::string key = entry.first.IsScalar() ? entry.first.Scalar()
                            : entry.first.IsMap()  ? "(a map)"
                                                   : "(a sequence)";
    if (std::find_if(std::begin(keys), std::end(keys), [&](const char* k) { return key == k; }) == std::end(keys))
      throw std::runtime_error(name + ": unknown key '" + one_line(key) + "' (expected fx fy cx cy width height depth_scale)");
  }
  auto number = [&](const char* key, bool required) -> double {
    if (!root[key]) {
      if (required) throw std::runtime_error(name + ": missing key '" + key + "'");
      return 0;
    }
    double value;
    try {
      value = root[key].as<double>();
    } catch (const YAML::Exception&) {
      throw std::runtime_error(name + ": key '" + key + "' is not a number");
    }
    if (!(std::isfinite(value) && value > 0)) throw std::runtime_error(name + ": key '" + key + "' must be positive");
    return value;
  };
  CameraFile camera;
  camera.intrinsics.fx = number("fx", true);
  camera.intrinsics.fy = number("fy", true);
  camera.intrinsics.cx = number("cx", true);
  camera.intrinsics.cy = number("cy", true);
  const double width = number("width", true), height = number("height", true);
  if (width != std::floor(width) || height != std::floor(height) || width > 65535 || height > 65535)
    throw std::runtime_error(name + ": width and height must be whole pixel counts");
  camera.intrinsics.width = static_cast<uint32_t>(width);
  camera.intrinsics.height = static_cast<uint32_t>(height);
  if (root["depth_scale"]) camera.depth_scale = number("depth_scale", false);
  return camera;
}

}  // namespace slaim::io
