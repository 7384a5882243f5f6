#pragma once
// A procedural indoor room rendered by a CPU ray tracer into RGB-D frames along a smooth,
// hand-held-like trajectory: the built-in scene of the demo and of the tests.
//
// World frame: z up, the room spans x in [-L/2, L/2], y in [-W/2, W/2], z in [0, H].
// Cameras use the OpenCV convention (x right, y down, z forward); pixel (u, v) looks along
// ((u - cx) / fx, (v - cy) / fy, 1), so cx = (width - 1) / 2 centres the image.
#include <Eigen/Geometry>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>

#include "slaim/frame.hpp"
#include "slaim/io/trajectory.hpp"
#include "slaim/mesh.hpp"

namespace slaim::io {

// The built-in demo's configuration, which `slaim run` and `slaim_viewer` use without a config
// file: the synthetic room at 160x120 (configs/synthetic.yaml holds the same).
inline constexpr const char* kSyntheticDemoConfig = R"(
dataset: {type: synthetic, path: .}
synthetic: {width: 160, height: 120, frames: 40}
scene: {box_min: [-2.1, -1.6, -0.1], box_max: [2.1, 1.6, 2.7], cell_size: 0.02}
loss: {sigma: 0.02, lambda_kl: 1.0}
render: {grid_resolution: 64, depth_band: 0.0, depth_band_behind: 0.25, cone_angle: 0.004, guided_samples: 32, occupancy_update_interval: 5}
tracking: {iterations: 12, rays: 512, pyramid_level: 1}
mapping: {interval: 5, rays: 1024, first_frame_iterations: 100, local_iterations: 10, global_iterations: 10, pyramid_level: 1,
          final_global_steps: 30}
output: {mesh_voxel_size: 0.04}
)";

struct SyntheticSceneOptions {
  uint32_t width = 320, height = 240, frames = 60;
  // 0 picks the default: fx = fy = 0.8 * width (a 64 degree horizontal field of view, like a
  // Kinect), principal point at the image centre.
  double fx = 0, fy = 0, cx = 0, cy = 0;
  Eigen::Vector3d room_size = Eigen::Vector3d(4.0, 3.0, 2.6);  // metres along x, y, z
  uint64_t seed = 1;             // texture details, trajectory wobble, noise and holes
  double depth_noise = 0;        // std. dev. in metres at 1 m, growing with depth squared (Kinect-like); 0 = none
  double hole_fraction = 0;      // share of pixels without depth, in blobs; 0 = none
  double orbit_speed = 15;       // degrees per second the camera travels around the room's centre
  double wobble = 0.01;          // metres of hand-held shake
  double frame_rate = 30;        // Hz, for the timestamps
  uint32_t threads = 2;          // rows are shared among this many threads

  // Throws std::invalid_argument naming the first setting out of range.
  void validate() const;
};

class SyntheticScene {
 public:
  explicit SyntheticScene(const SyntheticSceneOptions& options);
  ~SyntheticScene();
  SyntheticScene(SyntheticScene&&) noexcept;
  SyntheticScene& operator=(SyntheticScene&&) noexcept;

  const SyntheticSceneOptions& options() const;
  Intrinsics intrinsics() const;
  // Camera-to-world pose of frame `index` and the whole ground-truth trajectory.
  Eigen::Isometry3d pose(uint32_t index) const;
  Trajectory trajectory() const;
  // Frame `index` with the configured depth noise and holes.
  Frame render(uint32_t index) const;
  // Noise-free albedo and depth seen from any pose; depth 0 where no surface is hit.
  Frame render_view(const Eigen::Isometry3d& camera_to_world) const;
  // The scene's geometry as triangles (room faces facing inwards, objects outwards), with
  // vertex colours from the same textures.
  Mesh mesh() const;

  struct Hit {
    double distance = 0;  // along the unit ray direction
    Eigen::Vector3d normal = Eigen::Vector3d::Zero();
    Eigen::Vector3d albedo = Eigen::Vector3d::Zero();
  };
  // The nearest surface along a ray from inside the room; `footprint` (metres per unit
  // distance) blurs texture detail finer than a pixel.
  std::optional<Hit> trace(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction, double footprint = 0) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Writes a TUM-format sequence into `out_dir` (created if needed): rgb/NNNNNN.png (8-bit RGB),
// depth/NNNNNN.png (16-bit, metres * 5000, 0 = no depth), rgb.txt, depth.txt, groundtruth.txt
// (timestamps index / frame_rate), mesh.ply (ground-truth geometry) and camera.yaml (fx fy cx
// cy width height depth_scale). Every file is written atomically.
void generate_synthetic_scene(const SyntheticSceneOptions& options, const std::filesystem::path& out_dir);

struct CameraFile {
  Intrinsics intrinsics;
  double depth_scale = 5000;  // depth PNG value per metre
};
// Reads the camera.yaml that generate_synthetic_scene writes; throws std::runtime_error naming
// the file and the missing, unknown or invalid key.
CameraFile read_camera_file(const std::filesystem::path& path);
// Writes `camera` in the format read_camera_file reads, atomically.
void write_camera_file(const std::filesystem::path& path, const CameraFile& camera);

}  // namespace slaim::io
