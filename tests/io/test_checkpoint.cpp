// Saving a small map and restoring it into a fresh one: bit-identical parameters and occupancy,
// the same box, keyframes and densities; and the errors for damaged or missing files.
#include <algorithm>
#include <gtest/gtest.h>

#include <cstring>
#include <fstream>
#include <random>
#include <sstream>

#include "slaim/io/checkpoint.hpp"
#include "slaim/io/synthetic.hpp"
#include "slaim/slam/field_query.hpp"
#include "slaim/slam/system.hpp"
#include "slam/slam_test_support.hpp"
#include "support/gpu_test.hpp"

namespace slaim::io {
namespace {

namespace fs = std::filesystem;
using slaim::test::GpuTest;

// No scene box: the box comes from the first frame's depth, so only map.yaml holds it.
constexpr const char* kTinyConfig = R"(
dataset: {type: synthetic, path: .}
synthetic: {width: 48, height: 36, frames: 3}
scene: {cell_size: 0.05, margin: 0.3}
field: {log2_table_size: 12}
loss: {sigma: 0.02, lambda_kl: 1.0}
render: {grid_resolution: 32}
tracking: {iterations: 2, rays: 128, pyramid_level: 1}
mapping: {keyframe_interval: 2, interval: 2, rays: 256, first_frame_iterations: 6, local_iterations: 2,
          global_iterations: 2, pyramid_level: 1, max_keyframes: 8}
)";

SyntheticSceneOptions tiny_scene() {
  SyntheticSceneOptions scene;
  scene.width = 48;
  scene.height = 36;
  scene.frames = 3;
  return scene;
}

std::string read_text(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void write_text(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
}

std::string load_error(gpu::Context& context, const fs::path& dir) {
  try {
    load_checkpoint(context, dir);
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

class CheckpointTest : public GpuTest, public ::testing::WithParamInterface<bool> {
 protected:
  // Runs the tiny system and saves its checkpoint into a fresh folder; with a density-driven
  // occupancy grid the thickness and seen mask must survive too.
  void run_and_save(bool density_driven_occupancy = false) {
    config_ = Config::parse(kTinyConfig, "tiny_checkpoint.yaml");
    if (density_driven_occupancy) config_.set("render.occupancy_update_interval", "1", "test");
    options_ = slam::test::read_options(config_);
    system_ = std::make_unique<slam::System>(ctx(), options_);
    const SyntheticScene scene(tiny_scene());
    for (uint32_t i = 0; i < tiny_scene().frames; ++i) system_->process(scene.render(i));
    scratch_ = slaim::test::scratch_directory("checkpoint");
    dir_ = scratch_ / "saved";
    fs::create_directories(dir_);
    save_checkpoint(dir_, *system_, config_);
  }
  // A copy of the saved checkpoint to damage.
  fs::path copy_of_checkpoint(const std::string& name) {
    const fs::path copy = scratch_ / name;
    fs::remove_all(copy);
    fs::copy(dir_, copy);
    return copy;
  }

  Config config_;
  slam::SlamOptions options_;
  std::unique_ptr<slam::System> system_;
  fs::path scratch_;  // the saved checkpoint and its damaged copies
  fs::path dir_;
};

TEST_P(CheckpointTest, RestoredMapMatchesTheSavedOne) {
  run_and_save(GetParam());
  for (const char* file : {"map.yaml", "config.yaml", "parameters.bin", "occupancy.bin", "keyframes.txt", "trajectory.txt"})
    EXPECT_TRUE(fs::is_regular_file(dir_ / file)) << file;
  for (const auto& entry : fs::directory_iterator(dir_))
    EXPECT_EQ(entry.path().string().find(".tmp"), std::string::npos) << "leftover " << entry.path();

  slam::Map& original = *system_->map();
  LoadedCheckpoint loaded = load_checkpoint(ctx(), dir_);
  ASSERT_TRUE(loaded.map);
  slam::Map& restored = *loaded.map;

  // The box came from depth, not from the config, and must survive exactly.
  EXPECT_FALSE(options_.scene.box_min.has_value());
  EXPECT_EQ(restored.box().minimum, original.box().minimum);
  EXPECT_EQ(restored.box().maximum, original.box().maximum);

  ASSERT_EQ(restored.store().groups(), original.store().groups());
  for (field::ParameterGroup group : original.store().groups()) {
    const std::vector<float> a = original.store().download(group), b = restored.store().download(group);
    ASSERT_EQ(a.size(), b.size()) << group.name();
    EXPECT_EQ(std::memcmp(a.data(), b.data(), a.size() * sizeof(float)), 0) << group.name() << " differs";
    EXPECT_EQ(restored.store().optimiser_steps(group), original.store().optimiser_steps(group)) << group.name();
  }

  ASSERT_GT(original.occupancy().occupied_count(), 0u);
  EXPECT_EQ(restored.occupancy().resolution(), original.occupancy().resolution());
  EXPECT_EQ(restored.occupancy().host_bits(), original.occupancy().host_bits());
  EXPECT_EQ(restored.occupancy().host_seen_bits(), original.occupancy().host_seen_bits());
  EXPECT_EQ(restored.occupancy().download_thickness(), original.occupancy().download_thickness());
  EXPECT_EQ(restored.occupancy().download_bits(), original.occupancy().download_bits()) << "grid not uploaded";
  EXPECT_EQ(restored.occupancy().download_coarse_bits(), original.occupancy().download_coarse_bits());
  if (GetParam()) {
    const std::vector<float> thickness = original.occupancy().download_thickness();
    EXPECT_GT(*std::max_element(thickness.begin(), thickness.end()), 0.0f) << "the density-driven grid was never updated";
    EXPECT_NE(original.occupancy().download_bits(), original.occupancy().host_bits()) << "bits are only the forced cells";
  }

  ASSERT_EQ(original.keyframes().size(), 2u);  // frames 0 and 2
  ASSERT_EQ(restored.keyframes().size(), original.keyframes().size());
  for (size_t i = 0; i < original.keyframes().size(); ++i) {
    const slam::Keyframe &a = original.keyframes()[i], &b = restored.keyframes()[i];
    EXPECT_EQ(b.frame_index, a.frame_index);
    EXPECT_EQ(b.timestamp, a.timestamp);
    EXPECT_EQ(b.pose.matrix(), a.pose.matrix()) << "keyframe " << i;
    EXPECT_FALSE(b.pyramid) << "images are not stored";
  }

  const Intrinsics &k = loaded.intrinsics, &expected = system_->intrinsics();
  EXPECT_EQ(k.width, expected.width);
  EXPECT_EQ(k.height, expected.height);
  EXPECT_EQ(k.fx, expected.fx);
  EXPECT_EQ(k.fy, expected.fy);
  EXPECT_EQ(k.cx, expected.cx);
  EXPECT_EQ(k.cy, expected.cy);

  const auto poses = system_->trajectory();
  ASSERT_EQ(loaded.trajectory.size(), poses.size());
  for (size_t i = 0; i < poses.size(); ++i)
    EXPECT_LT((loaded.trajectory[i].camera_to_world.translation() - poses[i].pose.translation()).norm(), 1e-6);

  // Random points inside the box, and some near the surface the first frame saw.
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<Eigen::Vector3f> points;
  const auto& box = original.box();
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3d t(unit(rng), unit(rng), unit(rng));
    points.push_back((box.minimum + t.cwiseProduct(box.maximum - box.minimum)).cast<float>());
  }
  slam::FieldQuery original_query(original), restored_query(restored);
  std::vector<float> a, b;
  original_query.density(points, a);
  restored_query.density(points, b);
  ASSERT_EQ(a.size(), points.size());
  ASSERT_EQ(b.size(), points.size());
  EXPECT_EQ(std::memcmp(a.data(), b.data(), a.size() * sizeof(float)), 0);
  size_t nonzero = 0;
  for (float d : a) nonzero += d != 0.0f;
  EXPECT_GT(nonzero, points.size() / 2) << "the comparison must see densities, not only zeros";
  std::vector<Eigen::Vector3f> ca, cb;
  original_query.colour(points, ca);
  restored_query.colour(points, cb);
  ASSERT_EQ(ca.size(), cb.size());
  for (size_t i = 0; i < ca.size(); ++i) ASSERT_EQ(ca[i], cb[i]) << "colour at point " << i;
  EXPECT_EQ(loaded.config.resolved_yaml().empty(), false);
}

INSTANTIATE_TEST_SUITE_P(Occupancy, CheckpointTest, ::testing::Values(false, true),
                         [](const ::testing::TestParamInfo<bool>& info) {
                           return info.param ? std::string("DensityDriven") : std::string("KeyframeCells");
                         });

TEST_F(CheckpointTest, DamagedOrMissingFilesAreNamed) {
  run_and_save();
  save_checkpoint(dir_, *system_, config_);  // over an existing checkpoint
  ASSERT_EQ(load_error(ctx(), dir_), "");

  {
    const fs::path d = copy_of_checkpoint("no_parameters");
    fs::remove(d / "parameters.bin");
    const std::string e = load_error(ctx(), d);
    EXPECT_NE(e.find("parameters.bin"), std::string::npos) << e;
    EXPECT_NE(e.find("missing"), std::string::npos) << e;
  }
  {
    const fs::path d = copy_of_checkpoint("no_map");
    fs::remove(d / "map.yaml");
    const std::string e = load_error(ctx(), d);
    EXPECT_NE(e.find("map.yaml"), std::string::npos) << e;
    EXPECT_NE(e.find("missing"), std::string::npos) << e;
  }
  {
    const fs::path d = copy_of_checkpoint("corrupt_map");
    write_text(d / "map.yaml", "format_version: 1\nbox_min: [0, 0\n");
    const std::string e = load_error(ctx(), d);
    EXPECT_NE(e.find("map.yaml"), std::string::npos) << e;
    EXPECT_NE(e.find("not valid YAML"), std::string::npos) << e;
  }
  {
    const fs::path d = copy_of_checkpoint("map_without_box");
    std::string text = read_text(d / "map.yaml");
    const size_t at = text.find("box_max:");
    ASSERT_NE(at, std::string::npos);
    text.replace(at, 7, "box_mux");
    write_text(d / "map.yaml", text);
    const std::string e = load_error(ctx(), d);
    EXPECT_NE(e.find("map.yaml: missing key 'box_max'"), std::string::npos) << e;
  }
  {
    const fs::path d = copy_of_checkpoint("wrong_version");
    std::string text = read_text(d / "map.yaml");
    const size_t at = text.find("format_version: 1");
    ASSERT_NE(at, std::string::npos);
    text.replace(at, 17, "format_version: 99");
    write_text(d / "map.yaml", text);
    const std::string e = load_error(ctx(), d);
    EXPECT_NE(e.find("map.yaml"), std::string::npos) << e;
    EXPECT_NE(e.find("version 99"), std::string::npos) << e;
  }
  {
    const fs::path d = copy_of_checkpoint("grid_mismatch");
    std::string text = read_text(d / "map.yaml");
    const size_t at = text.find("grid_resolution: 32");
    ASSERT_NE(at, std::string::npos);
    text.replace(at, 19, "grid_resolution: 16");
    write_text(d / "map.yaml", text);
    const std::string e = load_error(ctx(), d);
    EXPECT_NE(e.find("map.yaml: grid_resolution 16 disagrees"), std::string::npos) << e;
    EXPECT_NE(e.find("render.grid_resolution 32"), std::string::npos) << e;
  }
  {
    // A config whose box differs from the one the map was built in.
    const fs::path d = copy_of_checkpoint("box_mismatch");
    Config config = Config::load(d / "config.yaml");
    config.set("scene.box_min", "[-5, -5, -5]");
    config.set("scene.box_max", "[5, 5, 5]");
    config.write_resolved(d / "config.yaml");
    const std::string e = load_error(ctx(), d);
    EXPECT_NE(e.find("map.yaml: box"), std::string::npos) << e;
    EXPECT_NE(e.find("scene.box_min"), std::string::npos) << e;
  }
  {
    // Another hash-table size: the parameter store reports the shape.
    const fs::path d = copy_of_checkpoint("shape_mismatch");
    Config config = Config::load(d / "config.yaml");
    config.set("field.log2_table_size", "11");
    config.write_resolved(d / "config.yaml");
    const std::string e = load_error(ctx(), d);
    EXPECT_NE(e.find("parameters.bin"), std::string::npos) << e;
    EXPECT_NE(e.find("another shape"), std::string::npos) << e;
  }
  {
    const fs::path d = copy_of_checkpoint("damaged_occupancy");
    std::string bytes = read_text(d / "occupancy.bin");
    bytes[bytes.size() / 2] ^= 0x10;
    write_text(d / "occupancy.bin", bytes);
    const std::string e = load_error(ctx(), d);
    EXPECT_NE(e.find("occupancy.bin: damaged (checksum mismatch)"), std::string::npos) << e;
  }
  {
    const fs::path d = copy_of_checkpoint("keyframe_count");
    std::string text = read_text(d / "keyframes.txt");
    text = text.substr(0, text.rfind('\n', text.size() - 2) + 1);  // drop the last keyframe
    write_text(d / "keyframes.txt", text);
    const std::string e = load_error(ctx(), d);
    EXPECT_NE(e.find("keyframes.txt: 1 keyframes; map.yaml expects 2"), std::string::npos) << e;
  }
  {
    const fs::path d = copy_of_checkpoint("bad_keyframe_line");
    write_text(d / "keyframes.txt", read_text(d / "keyframes.txt") + "4 0.1 1 0 0\n");
    const std::string e = load_error(ctx(), d);
    EXPECT_NE(e.find("keyframes.txt:4: expected frame index"), std::string::npos) << e;
  }
  {
    const std::string e = load_error(ctx(), dir_ / "does_not_exist");
    EXPECT_NE(e.find("does_not_exist: not a folder"), std::string::npos) << e;
  }
}

TEST_F(GpuTest, SavingBeforeTheFirstFrameIsRefused) {
  const Config config = Config::parse(kTinyConfig, "tiny_checkpoint.yaml");
  const slam::System system(ctx(), slam::test::read_options(config));
  EXPECT_THROW(save_checkpoint(slaim::test::scratch_directory("checkpoint_empty"), system, config), std::logic_error);
}

}  // namespace
}  // namespace slaim::io
