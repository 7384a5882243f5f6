#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <fstream>
#include <numbers>

#include "slaim/eval/mesh_render.hpp"
#include "slaim/io/config.hpp"
#include "slaim/io/ply.hpp"
#include "slaim/io/synthetic.hpp"
#include "support/source_tree.hpp"

#define STB_IMAGE_IMPLEMENTATION
#include <stb/stb_image.h>

namespace slaim::io {
namespace {

SyntheticSceneOptions small_options() {
  SyntheticSceneOptions options;
  options.width = 160;
  options.height = 120;
  options.frames = 20;
  return options;
}

std::filesystem::path fresh_dir(const std::string& name) {
  auto dir = std::filesystem::temp_directory_path() / ("slaim_test_synthetic_" + name);
  std::filesystem::remove_all(dir);
  return dir;
}

TEST(SyntheticScene, RaysHitTheRoomAndObjectsWhereTheyAre) {
  const SyntheticScene scene(small_options());
  const Eigen::Vector3d above_table(0, 0, 2.0);
  auto wall = scene.trace(above_table, Eigen::Vector3d::UnitX());
  ASSERT_TRUE(wall);
  EXPECT_NEAR(wall->distance, 2.0, 1e-9);
  EXPECT_TRUE(wall->normal.isApprox(-Eigen::Vector3d::UnitX()));
  auto ceiling = scene.trace(above_table, Eigen::Vector3d::UnitZ());
  ASSERT_TRUE(ceiling);
  EXPECT_NEAR(ceiling->distance, 0.6, 1e-9);
  auto table = scene.trace(above_table, -Eigen::Vector3d::UnitZ());
  ASSERT_TRUE(table);
  EXPECT_NEAR(table->distance, 2.0 - 0.74, 1e-9);
  EXPECT_TRUE(table->normal.isApprox(Eigen::Vector3d::UnitZ()));
  // The ball: centre (-0.55, -0.45, 0.25), radius 0.25, seen from above.
  auto ball = scene.trace({-0.55, -0.45, 2.0}, -Eigen::Vector3d::UnitZ());
  ASSERT_TRUE(ball);
  EXPECT_NEAR(ball->distance, 2.0 - 0.5, 1e-9);
  for (int c = 0; c < 3; ++c) {
    EXPECT_GE(ball->albedo[c], 0.0);
    EXPECT_LE(ball->albedo[c], 1.0);
  }
}

TEST(SyntheticScene, RayTracedDepthMatchesTheMeshItWrites) {
  const SyntheticScene scene(small_options());
  const Mesh mesh = scene.mesh();
  ASSERT_EQ(mesh.colours.size(), mesh.vertices.size());
  for (uint32_t index : {0u, 10u, 19u}) {
    const Frame frame = scene.render(index);
    const std::vector<float> rendered = eval::render_depth(mesh, scene.intrinsics(), scene.pose(index));
    std::vector<double> errors;
    for (size_t i = 0; i < rendered.size(); ++i) {
      ASSERT_GT(frame.depth[i], 0.0f) << "the closed room leaves no pixel empty";
      errors.push_back(std::abs(double(rendered[i]) - frame.depth[i]));
    }
    std::sort(errors.begin(), errors.end());
    // Away from silhouettes (where a pixel may fall either side) the two agree to tessellation error.
    EXPECT_LT(errors[errors.size() / 2], 1e-4) << "frame " << index;
    EXPECT_LT(errors[errors.size() * 97 / 100], 2e-3) << "frame " << index;
  }
}

TEST(SyntheticScene, MeshIsClosedRoomAroundClosedObjects) {
  const SyntheticScene scene(small_options());
  const Mesh mesh = scene.mesh();
  // The room faces inwards (negative volume), the objects outwards.
  const double pi = std::numbers::pi;
  auto prism = [pi](double r, int n, double h) { return 0.5 * n * r * r * std::sin(2 * pi / n) * h; };
  const double objects = 1.1 * 0.64 * 0.04 + 4 * prism(0.02, 16, 0.7) + 0.26 * 0.2 * 0.16 + 0.5 * 0.4 * 0.45 +
                         0.44 * 0.4 * 1.1 + 4.0 / 3.0 * pi * std::pow(0.25, 3) + prism(0.015, 16, 1.6);
  EXPECT_NEAR(eval::enclosed_volume(mesh), -4.0 * 3.0 * 2.6 + objects, 1e-3);
}

TEST(SyntheticScene, TrajectoryIsSmoothInsideTheRoomAndIndependentOfLength) {
  SyntheticSceneOptions options = small_options();
  options.frames = 90;
  const SyntheticScene scene(options), short_scene(small_options());
  const Trajectory trajectory = scene.trajectory();
  ASSERT_EQ(trajectory.size(), 90u);
  for (size_t i = 0; i < trajectory.size(); ++i) {
    const Eigen::Isometry3d& pose = trajectory[i].camera_to_world;
    EXPECT_NEAR(trajectory[i].timestamp, i / 30.0, 1e-12);
    EXPECT_TRUE((pose.translation().head<2>().array().abs() < Eigen::Array2d(1.7, 1.2)).all());
    EXPECT_GT(pose.translation().z(), 1.0);
    EXPECT_LT(pose.translation().z(), 1.7);
    // Looking towards the room's centre, roughly level.
    const Eigen::Vector3d forward = pose.linear().col(2);
    EXPECT_GT(forward.dot((Eigen::Vector3d(0, 0, 0.7) - pose.translation()).normalized()), 0.95);
    EXPECT_NEAR(pose.linear().col(0).z(), 0.0, 0.05);
    if (i > 0) {
      const Eigen::Isometry3d step = trajectory[i - 1].camera_to_world.inverse() * pose;
      EXPECT_LT(step.translation().norm(), 0.02) << i;
      EXPECT_LT(Eigen::AngleAxisd(step.linear()).angle(), 1.5 * std::numbers::pi / 180) << i;
    }
    if (i < 20) EXPECT_TRUE(short_scene.pose(static_cast<uint32_t>(i)).isApprox(pose, 1e-12));
  }
  const double travelled = (trajectory.back().camera_to_world.translation() - trajectory.front().camera_to_world.translation()).norm();
  EXPECT_GT(travelled, 0.5);
  EXPECT_THROW(scene.pose(90), std::out_of_range);
}

TEST(SyntheticScene, ImagesAreTexturedAtSeveralScales) {
  const SyntheticScene scene(small_options());
  const Frame frame = scene.render(0);
  const int w = 160, h = 120;
  auto grey = [&](int u, int v) {
    const size_t p = 3 * (size_t(v) * w + u);
    return (frame.rgb[p] + frame.rgb[p + 1] + frame.rgb[p + 2]) / 3.0;
  };
  // Detail everywhere: no 10 x 10 block is flat (tracking needs gradients all over the
  // image), and coarse structure: the block means vary across the image.
  double flattest = 1e9;
  for (int by = 0; by < h / 10; ++by)
    for (int bx = 0; bx < w / 10; ++bx) {
      double sum = 0, sum_squared = 0;
      for (int v = 0; v < 10; ++v)
        for (int u = 0; u < 10; ++u) {
          const double g = grey(bx * 10 + u, by * 10 + v);
          sum += g;
          sum_squared += g * g;
        }
      const double sd = std::sqrt(std::max(0.0, sum_squared / 100 - (sum / 100) * (sum / 100)));
      flattest = std::min(flattest, sd);
    }
  // A flat block would vary by less than the 8-bit quantisation (sd ~0.3).
  EXPECT_GT(flattest, 1.0);
  std::vector<double> blocks;
  for (int by = 0; by < h / 8; ++by)
    for (int bx = 0; bx < w / 8; ++bx) {
      double sum = 0;
      for (int v = 0; v < 8; ++v)
        for (int u = 0; u < 8; ++u) sum += grey(bx * 8 + u, by * 8 + v);
      blocks.push_back(sum / 64);
    }
  double mean = 0, variance = 0;
  for (double b : blocks) mean += b / blocks.size();
  for (double b : blocks) variance += (b - mean) * (b - mean) / blocks.size();
  EXPECT_GT(std::sqrt(variance), 20.0);
  // Same seed, same pictures; another seed changes the texture details.
  SyntheticSceneOptions other = small_options();
  EXPECT_EQ(SyntheticScene(other).render(0).rgb, frame.rgb);
  other.seed = 2;
  EXPECT_NE(SyntheticScene(other).render(0).rgb, frame.rgb);
}

TEST(SyntheticScene, DepthNoiseGrowsWithDepthSquaredAndHolesTakeTheirShare) {
  SyntheticSceneOptions options = small_options();
  const Frame clean = SyntheticScene(options).render(3);
  options.depth_noise = 0.004;
  options.hole_fraction = 0.12;
  const SyntheticScene noisy_scene(options);
  const Frame noisy = noisy_scene.render(3);
  EXPECT_EQ(noisy.rgb, clean.rgb);
  size_t holes = 0, valid = 0;
  double sum_normalised_squared = 0;
  for (size_t i = 0; i < clean.depth.size(); ++i) {
    if (noisy.depth[i] == 0) {
      ++holes;
      continue;
    }
    const double z = clean.depth[i];
    sum_normalised_squared += std::pow((noisy.depth[i] - z) / (z * z), 2);
    ++valid;
  }
  EXPECT_NEAR(double(holes) / clean.depth.size(), 0.12, 0.002);
  EXPECT_NEAR(std::sqrt(sum_normalised_squared / valid), 0.004, 0.0003);
  EXPECT_EQ(noisy_scene.render(3).depth, noisy.depth);
  EXPECT_NE(noisy_scene.render(4).depth, noisy.depth);
}

TEST(SyntheticScene, WritesATumSequenceWithMeshAndCamera) {
  const auto dir = fresh_dir("write");
  const SyntheticSceneOptions options = small_options();
  const auto start = std::chrono::steady_clock::now();
  generate_synthetic_scene(options, dir);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  RecordProperty("seconds_160x120x20", std::to_string(seconds));

  for (const char* name : {"rgb.txt", "depth.txt", "groundtruth.txt", "mesh.ply", "camera.yaml"})
    EXPECT_TRUE(std::filesystem::exists(dir / name)) << name;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(dir))
    EXPECT_NE(entry.path().extension(), ".tmp") << entry.path();

  const SyntheticScene scene(options);
  const Trajectory truth = read_tum_trajectory(dir / "groundtruth.txt");
  ASSERT_EQ(truth.size(), 20u);
  for (uint32_t i = 0; i < 20; ++i) EXPECT_TRUE(truth[i].camera_to_world.isApprox(scene.pose(i), 1e-6));

  std::ifstream rgb_list(dir / "rgb.txt"), depth_list(dir / "depth.txt");
  std::string line;
  std::vector<std::pair<double, std::string>> rgb, depth;
  while (std::getline(rgb_list, line))
    if (line[0] != '#') rgb.emplace_back(std::stod(line), line.substr(line.find(' ') + 1));
  while (std::getline(depth_list, line))
    if (line[0] != '#') depth.emplace_back(std::stod(line), line.substr(line.find(' ') + 1));
  ASSERT_EQ(rgb.size(), 20u);
  ASSERT_EQ(depth.size(), 20u);
  for (size_t i = 0; i < 20; ++i) {
    EXPECT_NEAR(rgb[i].first, truth[i].timestamp, 1e-6);
    EXPECT_NEAR(depth[i].first, truth[i].timestamp, 1e-6);
  }
  const Frame frame = scene.render(7);
  int width = 0, height = 0, channels = 0;
  stbi_uc* rgb_png = stbi_load((dir / rgb[7].second).string().c_str(), &width, &height, &channels, 0);
  ASSERT_NE(rgb_png, nullptr);
  EXPECT_EQ(channels, 3);
  EXPECT_EQ(width, 160);
  EXPECT_EQ(height, 120);
  EXPECT_TRUE(std::equal(frame.rgb.begin(), frame.rgb.end(), rgb_png));
  stbi_image_free(rgb_png);
  ASSERT_TRUE(stbi_is_16_bit((dir / depth[7].second).string().c_str()));
  stbi_us* depth_png = stbi_load_16((dir / depth[7].second).string().c_str(), &width, &height, &channels, 0);
  ASSERT_NE(depth_png, nullptr);
  EXPECT_EQ(channels, 1);
  ASSERT_EQ(width * height, 160 * 120);
  for (size_t p = 0; p < frame.depth.size(); ++p) ASSERT_NEAR(depth_png[p] / 5000.0, frame.depth[p], 1.01e-4) << p;
  stbi_image_free(depth_png);

  const Mesh mesh = read_ply(dir / "mesh.ply");
  EXPECT_EQ(mesh.faces.size(), scene.mesh().faces.size());
  EXPECT_TRUE(mesh.has_colours());

  const CameraFile camera = read_camera_file(dir / "camera.yaml");
  EXPECT_EQ(camera.intrinsics.width, 160u);
  EXPECT_EQ(camera.intrinsics.height, 120u);
  EXPECT_DOUBLE_EQ(camera.intrinsics.fx, scene.intrinsics().fx);
  EXPECT_DOUBLE_EQ(camera.intrinsics.cy, 59.5);
  EXPECT_DOUBLE_EQ(camera.depth_scale, 5000.0);
}

TEST(SyntheticScene, CameraFileRejectsMissingUnknownAndBadKeys) {
  const auto dir = fresh_dir("camera");
  std::filesystem::create_directories(dir);
  auto expect_error = [&](const std::string& contents, const std::string& expected) {
    const auto path = dir / "camera.yaml";
    std::ofstream(path) << contents;
    try {
      read_camera_file(path);
      ADD_FAILURE() << "accepted: " << contents;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
    }
  };
  const std::string good = "fx: 128\nfy: 128\ncx: 79.5\ncy: 59.5\nwidth: 160\nheight: 120\ndepth_scale: 5000\n";
  expect_error(good.substr(0, good.find("height")), "missing key 'height'");
  expect_error(good + "k1: 0.1\n", "unknown key 'k1'");
  expect_error("fx: fast\nfy: 128\ncx: 79.5\ncy: 59.5\nwidth: 160\nheight: 120\n", "'fx' is not a number");
  expect_error("fx: 128\nfy: 128\ncx: 79.5\ncy: 59.5\nwidth: 160.5\nheight: 120\n", "whole pixel counts");
  expect_error("fx: [128\n", "not valid YAML");
  EXPECT_THROW(read_camera_file(dir / "missing.yaml"), std::runtime_error);
}

TEST(SyntheticScene, RejectsBadOptions) {
  SyntheticSceneOptions options = small_options();
  options.width = 0;
  EXPECT_THROW(SyntheticScene{options}, std::invalid_argument);
  options = small_options();
  options.hole_fraction = 1.0;
  EXPECT_THROW(SyntheticScene{options}, std::invalid_argument);
  options = small_options();
  options.room_size = Eigen::Vector3d(1, 1, 1);
  EXPECT_THROW(SyntheticScene{options}, std::invalid_argument);
  options = small_options();
  options.frames = 0;
  EXPECT_THROW(generate_synthetic_scene(options, fresh_dir("bad")), std::invalid_argument);
}

// `slaim run` without a config uses the built-in text; configs/synthetic.yaml is said to hold the
// same, so every key the built-in sets must resolve to the same value there.
TEST(SyntheticDemoConfig, EveryBuiltInKeyResolvesAsInTheShippedFile) {
  const Config built_in = Config::parse(kSyntheticDemoConfig, "built-in demo");
  const Config shipped = Config::load(test::source_tree() / "configs" / "synthetic.yaml");
  ConfigReader a(built_in), b(shipped);
  for (const std::string& key : built_in.leaf_keys()) {
    SCOPED_TRACE(key);
    ASSERT_TRUE(shipped.has(key));
    // Read as `value`'s type from both; false when either does not read as that type.
    auto agree_as = [&](auto value) {
      decltype(value) other{};
      try {
        a.read(key, value);
        b.read(key, other);
      } catch (const std::exception&) {
        return false;
      }
      EXPECT_EQ(value, other);
      return true;
    };
    if (!agree_as(std::vector<double>{}) && !agree_as(0.0) && !agree_as(std::string{}))
      ADD_FAILURE() << "reads as no list, number or text";
  }
}

}  // namespace
}  // namespace slaim::io
