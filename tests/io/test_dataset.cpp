#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <sstream>

#include "slaim/io/config.hpp"
#include "slaim/io/dataset.hpp"
#include "support/gpu_test.hpp"

namespace slaim::io {
namespace {

namespace fs = std::filesystem;

class DatasetFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = slaim::test::scratch_directory("slaim_dataset");
  }
  void TearDown() override { fs::remove_all(root_); }

  void write_text(const fs::path& path, const std::string& text) {
    fs::create_directories(path.parent_path());
    std::ofstream(path) << text;
  }
  void write_image(const fs::path& path, const cv::Mat& image) {
    fs::create_directories(path.parent_path());
    ASSERT_TRUE(cv::imwrite(path.string(), image)) << path;
  }
  // Depth in raw units: `metres * scale` everywhere except a zero (invalid) first column.
  static cv::Mat depth_image(int width, int height, double metres, double scale) {
    cv::Mat depth(height, width, CV_16UC1, cv::Scalar(static_cast<uint16_t>(std::lround(metres * scale))));
    depth.col(0).setTo(0);
    return depth;
  }
  static cv::Mat colour_image(int width, int height, cv::Vec3b bgr) { return cv::Mat(height, width, CV_8UC3, bgr); }

  static void truncate(const fs::path& path) {
    auto bytes = fs::file_size(path);
    fs::resize_file(path, bytes / 2);
  }
  // Damages compressed data in the middle, keeping the end marker, as a bad disk might.
  static void scramble_middle(const fs::path& path) {
    std::fstream file(path, std::ios::in | std::ios::out | std::ios::binary);
    auto bytes = static_cast<std::streamoff>(fs::file_size(path));
    file.seekp(bytes / 2 - 8);
    for (int i = 0; i < 16; ++i) file.put(static_cast<char>(0x5a ^ i));
  }

  fs::path root_;
};

// Expects `action` to throw an exception whose message contains every one of `parts`.
template <typename Action>
void expect_error(Action action, std::initializer_list<std::string> parts) {
  try {
    action();
    ADD_FAILURE() << "no error thrown";
  } catch (const std::exception& e) {
    for (const std::string& part : parts)
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << "'" << part << "' not in: " << e.what();
  }
}

std::string fixed(double value, int digits = 6) {
  std::ostringstream out;
  out << std::fixed << std::setprecision(digits) << value;
  return out.str();
}

Eigen::Isometry3d pose_at(double t) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = Eigen::AngleAxisd(0.2 * t, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  pose.translation() = Eigen::Vector3d(0.5 * t, -0.25 * t, 1.0 + 0.1 * t);
  return pose;
}

// ---------------- TUM ----------------

class TumFixture : public DatasetFiles {
 protected:
  static constexpr int kWidth = 640, kHeight = 480;  // the TUM camera tables are for 640x480
  static constexpr double t0 = 1000.0;
  // Colour at 30 Hz; depth shifted by 6 ms plus one extra, unmatched depth far away; the
  // fourth colour image has no depth within 0.02 s.
  void write_tum(const fs::path& folder) {
    std::string rgb = "# color images\n# timestamp filename\n", depth = "# depth maps\n";
    for (int i = 0; i < 5; ++i) {
      double tc = t0 + i / 30.0;
      std::string name = fixed(tc) + ".png";
      rgb += fixed(tc) + " rgb/" + name + "\n";
      write_image(folder / "rgb" / name, colour_image(kWidth, kHeight, cv::Vec3b(10, 20, 30 + i)));
      if (i == 3) continue;
      double td = tc + 0.006;
      std::string depth_name = fixed(td) + ".png";
      depth += fixed(td) + " depth/" + depth_name + "\n";
      write_image(folder / "depth" / depth_name, depth_image(kWidth, kHeight, 1.0 + 0.1 * i, 5000.0));
    }
    write_text(folder / "rgb.txt", rgb);
    write_text(folder / "depth.txt", depth);
    std::string ground_truth = "# timestamp tx ty tz qx qy qz qw\n";
    for (int k = -10; k < 25; ++k) {
      double t = t0 + k * 0.01 + 0.003;
      Eigen::Isometry3d pose = pose_at(t - t0);
      Eigen::Quaterniond q(pose.rotation());
      ground_truth += fixed(t) + " " + fixed(pose.translation().x(), 9) + " " + fixed(pose.translation().y(), 9) +
                      " " + fixed(pose.translation().z(), 9) + " " + fixed(q.x(), 9) + " " + fixed(q.y(), 9) + " " +
                      fixed(q.z(), 9) + " " + fixed(q.w(), 9) + "\n";
    }
    write_text(folder / "groundtruth.txt", ground_truth);
  }
  DatasetOptions options(const fs::path& folder) {
    DatasetOptions o;
    o.type = DatasetType::tum;
    o.path = folder;
    return o;
  }
};

TEST_F(TumFixture, AssociatesByNearestTimestampAndInterpolatesGroundTruth) {
  fs::path folder = root_ / "rgbd_dataset_freiburg3_fixture";  // fr3: no distortion, values stay exact
  write_tum(folder);
  auto dataset = open_dataset(options(folder));
  ASSERT_EQ(dataset->size(), 4u);  // the colour image without depth is skipped
  EXPECT_EQ(dataset->warnings().size(), 1u);
  EXPECT_DOUBLE_EQ(dataset->intrinsics().fx, 535.4);
  EXPECT_DOUBLE_EQ(dataset->intrinsics().cy, 247.6);
  EXPECT_FALSE(dataset->distortion().any());
  const int colour_index[] = {0, 1, 2, 4};
  for (size_t i = 0; i < dataset->size(); ++i) {
    Frame frame = dataset->frame(i);
    const double expected_t = t0 + colour_index[i] / 30.0;
    EXPECT_NEAR(frame.timestamp, expected_t, 1e-6);
    EXPECT_NE(frame.depth_path.find(fixed(expected_t + 0.006)), std::string::npos) << frame.depth_path;
    EXPECT_NEAR(frame.depth_time_offset, 0.006, 1e-6);
    ASSERT_EQ(frame.depth.size(), size_t(kWidth) * kHeight);
    EXPECT_FLOAT_EQ(frame.depth[1], static_cast<float>(std::lround((1.0 + 0.1 * colour_index[i]) * 5000) / 5000.0));
    EXPECT_EQ(frame.depth[0], 0.0f);
    ASSERT_EQ(frame.rgb.size(), size_t(kWidth) * kHeight * 3);
    EXPECT_EQ(frame.rgb[0], 30 + colour_index[i]);  // RGB order from BGR files
    EXPECT_EQ(frame.rgb[2], 10);
    ASSERT_TRUE(frame.ground_truth.has_value());
    // The fixture's motion is linear in translation and uniform in rotation: interpolation is exact.
    EXPECT_TRUE(frame.ground_truth->isApprox(pose_at(frame.timestamp - t0), 1e-6));
  }
  auto ground_truth = dataset->ground_truth();
  ASSERT_TRUE(ground_truth.has_value());
  EXPECT_EQ(ground_truth->size(), 4u);
}

TEST_F(TumFixture, PairsEachColourFrameWithTheDepthOfItsStreamPhaseNotANeighboursNearestOne) {
  // Depth 14-19 ms before colour, as the Kinect gives it; at frame 2 the depth after (17.3 ms
  // later, frame 3's own) is nearer than frame 2's own (19 ms before). Nearest pairing gives
  // frames 2 and 3 the same depth image.
  fs::path folder = root_ / "rgbd_dataset_freiburg3_phase";
  const double offsets[] = {-0.015, -0.016, -0.019, -0.016, -0.016, -0.017, -0.014, -0.015};
  std::string rgb = "# color images\n", depth = "# depth maps\n";
  for (int i = 0; i < 8; ++i) {
    const double tc = t0 + i / 30.0, td = tc + offsets[i];
    rgb += fixed(tc) + " rgb/" + fixed(tc) + ".png\n";
    depth += fixed(td) + " depth/" + fixed(td) + ".png\n";
    write_image(folder / "rgb" / (fixed(tc) + ".png"), colour_image(kWidth, kHeight, cv::Vec3b(10, 20, 30)));
    write_image(folder / "depth" / (fixed(td) + ".png"), depth_image(kWidth, kHeight, 1.0 + 0.1 * i, 5000.0));
  }
  write_text(folder / "rgb.txt", rgb);
  write_text(folder / "depth.txt", depth);
  ASSERT_GT(-offsets[2], 1 / 30.0 + offsets[3]);  // the flip is set up
  auto dataset = open_dataset(options(folder));
  ASSERT_EQ(dataset->size(), 8u);
  std::set<std::string> depth_paths;
  for (size_t i = 0; i < dataset->size(); ++i) {
    const Frame frame = dataset->frame(i);
    EXPECT_NE(frame.depth_path.find(fixed(t0 + i / 30.0 + offsets[i])), std::string::npos)
        << "frame " << i << ": " << frame.depth_path;
    depth_paths.insert(frame.depth_path);
  }
  EXPECT_EQ(depth_paths.size(), 8u);
}

TEST_F(TumFixture, SelectsStridedLimitedCroppedFrames) {
  fs::path folder = root_ / "rgbd_dataset_freiburg3_fixture";
  write_tum(folder);
  DatasetOptions o = options(folder);
  o.first_frame = 1;
  o.stride = 2;
  o.max_frames = 5;
  o.crop = 10;
  auto dataset = open_dataset(o);
  ASSERT_EQ(dataset->size(), 2u);  // associated frames 1 and 3
  EXPECT_NEAR(dataset->frame(1).timestamp, t0 + 4 / 30.0, 1e-6);
  Intrinsics k = dataset->intrinsics();
  EXPECT_EQ(k.width, 620u);
  EXPECT_EQ(k.height, 460u);
  EXPECT_DOUBLE_EQ(k.cx, 320.1 - 10);
  Frame frame = dataset->frame(0);
  EXPECT_EQ(frame.depth.size(), 620u * 460u);
  EXPECT_EQ(frame.intrinsics.width, 620u);
  EXPECT_GT(frame.depth[0], 0.0f);  // the invalid first column is cropped away
  // The ground truth follows the kept frames, so a trajectory of them is scored against it.
  auto ground_truth = dataset->ground_truth();
  ASSERT_TRUE(ground_truth.has_value());
  ASSERT_EQ(ground_truth->size(), dataset->size());
  for (size_t i = 0; i < dataset->size(); ++i) {
    Frame kept = dataset->frame(i);
    EXPECT_DOUBLE_EQ((*ground_truth)[i].timestamp, kept.timestamp);
    ASSERT_TRUE(kept.ground_truth.has_value());
    EXPECT_TRUE((*ground_truth)[i].camera_to_world.isApprox(*kept.ground_truth, 1e-12));
    EXPECT_TRUE(kept.ground_truth->isApprox(pose_at(kept.timestamp - t0), 1e-6));
  }
  o.max_frames = 1;
  EXPECT_EQ(open_dataset(o)->size(), 1u);
  o.first_frame = 40;
  expect_error([&] { open_dataset(o); }, {"no frames selected"});
  o.first_frame = 0;
  o.crop = 320;
  expect_error([&] { open_dataset(o); }, {"crop"});
}

TEST_F(TumFixture, DepthScaleOverrideAndCameraChoice) {
  fs::path folder = root_ / "plain_name";
  write_tum(folder);
  DatasetOptions o = options(folder);
  expect_error([&] { open_dataset(o); }, {"plain_name", "dataset.camera"});
  o.camera = "fr3";
  o.depth_scale = 2500.0;
  auto dataset = open_dataset(o);
  EXPECT_FLOAT_EQ(dataset->frame(0).depth[1], 2.0f);
  o.depth_scale = 5.0;  // raw fifths of a millimetre read as millimetres: 1 km away
  expect_error([&] { open_dataset(o); }, {"depth scale 5", "median depth of 1000 m", "dataset.depth_scale"});
  o.depth_scale = 5e6;
  expect_error([&] { open_dataset(o); }, {"median depth of 0.001 m"});
}

// The first frame's depth: a pile-up on the largest value (a sensor that saturates, at 65535
// or at a maximum of its own) or depth farther than a sensor measures names dataset.depth_scale.
TEST_F(TumFixture, RejectsSaturatedOrImplausibleFirstFrameDepth) {
  fs::path folder = root_ / "rgbd_dataset_freiburg3_fixture";
  write_tum(folder);
  const fs::path first_depth = folder / "depth" / (fixed(t0 + 0.006) + ".png");
  // Columns left of `split` ramp from `low` to `high` raw units, the rest hold `rest` (or ramp
  // on from `rest` when `rest_ramps`).
  auto write_depth = [&](double split, int low, int high, int rest, bool rest_ramps) {
    cv::Mat depth(kHeight, kWidth, CV_16UC1);
    const int edge = static_cast<int>(split * kWidth);
    for (int x = 0; x < kWidth; ++x) {
      const int value = x < edge ? low + (high - low) * x / edge
                                 : (rest_ramps ? rest + (x - edge) * 10 : rest);
      depth.col(x).setTo(static_cast<uint16_t>(value));
    }
    write_image(first_depth, depth);
  };
  DatasetOptions o = options(folder);
  write_depth(0.4, 5000, 10000, 65535, false);  // 60 % at the 16-bit maximum
  expect_error([&] { open_dataset(o); },
               {first_depth.string(), "60 % of the valid pixels at the frame's largest value", "raw 65535",
                "dataset.depth_scale"});
  write_depth(0.3, 5000, 10000, 20000, false);  // 70 % piled up at 4 m, a sensor's own maximum
  expect_error([&] { open_dataset(o); }, {"70 % of the valid pixels at the frame's largest value, 4 m", "dataset.depth_scale"});
  write_depth(0.9, 5000, 10000, 65535, false);  // 10 % at 65535: saturated far pixels
  expect_error([&] { open_dataset(o); }, {"raw 65535", "dataset.depth_scale"});
  o.depth_scale = 1000;  // 20 % at 55-56 m
  write_depth(0.8, 1000, 5000, 55000, true);
  expect_error([&] { open_dataset(o); }, {first_depth.string(), "20 % of the valid pixels beyond 50 m", "dataset.depth_scale"});
  // A spread of depths with no pile-up and nothing implausibly far opens.
  write_depth(0.8, 1000, 5000, 6000, true);
  EXPECT_NO_THROW(open_dataset(o));
  o.depth_scale.reset();
  write_depth(0.97, 5000, 10000, 65535, false);  // 3 % at the maximum: a few saturated pixels are no reason to stop
  EXPECT_NO_THROW(open_dataset(o));
}

TEST_F(TumFixture, RejectsCorruptCopies) {
  fs::path folder = root_ / "rgbd_dataset_freiburg3_fixture";
  write_tum(folder);
  DatasetOptions o = options(folder);
  const fs::path second_depth = folder / "depth" / (fixed(t0 + 1 / 30.0 + 0.006) + ".png");
  const fs::path third_colour = folder / "rgb" / (fixed(t0 + 2 / 30.0) + ".png");
  ASSERT_NO_THROW(open_dataset(o));

  fs::copy_file(second_depth, root_ / "backup.png");
  truncate(second_depth);
  expect_error([&] { open_dataset(o); }, {second_depth.string(), "truncated PNG"});
  fs::remove(second_depth);
  expect_error([&] { open_dataset(o); }, {second_depth.string(), "does not exist"});
  std::ofstream(second_depth) << "";
  expect_error([&] { open_dataset(o); }, {second_depth.string(), "empty"});
  fs::copy_file(root_ / "backup.png", second_depth, fs::copy_options::overwrite_existing);
  ASSERT_NO_THROW(open_dataset(o));

  // Damage inside the compressed data passes the cheap check; decoding names the file.
  scramble_middle(third_colour);
  auto dataset = open_dataset(o);
  expect_error([&] { dataset->frame(2); }, {third_colour.string(), "cannot decode"});

  write_text(folder / "rgb.txt", "# header\n1000.0 rgb/a.png\nnot-a-number rgb/b.png\n");
  expect_error([&] { open_dataset(o); }, {(folder / "rgb.txt").string() + ":3:", "timestamp filename"});
  write_tum(folder);
  fs::remove(folder / "depth.txt");
  expect_error([&] { open_dataset(o); }, {(folder / "depth.txt").string()});
}

TEST_F(TumFixture, AFrameReaderGivesTheFramesInOrderAndStopsAtTheOneThatFails) {
  fs::path folder = root_ / "rgbd_dataset_freiburg1_reader";
  write_tum(folder);
  auto dataset = open_dataset(options(folder));
  ASSERT_GE(dataset->size(), 3u);
  {
    FrameReader reader(*dataset);
    for (size_t i = 0; i < dataset->size(); ++i) {
      ASSERT_FALSE(reader.done());
      const Frame read = reader.next();
      const Frame direct = dataset->frame(i);
      EXPECT_EQ(read.index, direct.index);
      EXPECT_EQ(read.timestamp, direct.timestamp);
      EXPECT_EQ(read.rgb, direct.rgb) << "frame " << i;
      EXPECT_EQ(read.depth, direct.depth) << "frame " << i;
    }
    EXPECT_TRUE(reader.done());
    EXPECT_GE(reader.waited_seconds(), 0.0);
    EXPECT_THROW(reader.next(), std::out_of_range);
  }

  const fs::path third_colour = folder / "rgb" / (fixed(t0 + 2 / 30.0) + ".png");
  scramble_middle(third_colour);
  auto damaged = open_dataset(options(folder));
  FrameReader reader(*damaged);
  EXPECT_NO_THROW(reader.next());
  EXPECT_NO_THROW(reader.next());
  expect_error([&] { reader.next(); }, {third_colour.string(), "cannot decode"});
  expect_error([&] { reader.next(); }, {"frame 2 failed to read"});
  // A reader left with a read in flight waits for it before the dataset goes.
  FrameReader abandoned(*damaged);
  EXPECT_NO_THROW(abandoned.next());
}

TEST_F(TumFixture, WrongDepthFormatIsNamed) {
  fs::path folder = root_ / "rgbd_dataset_freiburg3_fixture";
  write_tum(folder);
  const fs::path first_depth = folder / "depth" / (fixed(t0 + 0.006) + ".png");
  write_image(first_depth, colour_image(kWidth, kHeight, cv::Vec3b(1, 2, 3)));
  expect_error([&] { open_dataset(options(folder)); }, {first_depth.string(), "16-bit single-channel"});
  write_image(first_depth, depth_image(320, 240, 1.0, 5000.0));
  expect_error([&] { open_dataset(options(folder)); }, {first_depth.string(), "expected 640x480, got 320x240"});
}

// Sizes come from the image headers of every frame, so a wrong one after frame 0 stops the
// run before it starts instead of in the middle.
TEST_F(TumFixture, WrongSizeOfALaterFrameIsNamedWhenOpening) {
  fs::path folder = root_ / "rgbd_dataset_freiburg3_fixture";
  write_tum(folder);
  const fs::path third_depth = folder / "depth" / (fixed(t0 + 2 / 30.0 + 0.006) + ".png");
  const fs::path third_colour = folder / "rgb" / (fixed(t0 + 2 / 30.0) + ".png");
  write_image(third_depth, depth_image(320, 240, 1.0, 5000.0));
  expect_error([&] { open_dataset(options(folder)); }, {third_depth.string(), "expected 640x480, got 320x240"});
  write_tum(folder);
  write_image(third_colour, colour_image(kWidth + 2, kHeight, cv::Vec3b(1, 2, 3)));
  expect_error([&] { open_dataset(options(folder)); }, {third_colour.string(), "expected 640x480, got 642x480"});
}

// The shared subset of fr1/xyz: real Kinect data with distortion.
TEST(SharedTum, LoadsAssociatesAndMatchesGroundTruth) {
  const fs::path folder = test::shared_dataset_or_skip("tum_fr1_xyz_150", "rgb.txt");
  if (folder.empty()) return;
  DatasetOptions o;
  o.type = DatasetType::tum;
  o.path = folder;
  auto dataset = open_dataset(o);
  EXPECT_EQ(dataset->size(), 150u);
  Intrinsics k = dataset->intrinsics();
  EXPECT_EQ(k.width, 640u);
  EXPECT_DOUBLE_EQ(k.fx, 517.3);
  EXPECT_DOUBLE_EQ(k.cx, 318.6);
  EXPECT_DOUBLE_EQ(dataset->distortion().k1, 0.2624);

  Trajectory listed = read_tum_trajectory(folder / "groundtruth.txt");
  auto ground_truth = dataset->ground_truth();
  ASSERT_TRUE(ground_truth.has_value());
  ASSERT_EQ(ground_truth->size(), dataset->size());
  for (size_t i = 0; i < dataset->size(); i += 7) {
    Frame frame = dataset->frame(i);
    // Paired depth is within 0.02 s.
    double depth_t = std::stod(fs::path(frame.depth_path).stem().string());
    EXPECT_LE(std::abs(depth_t - frame.timestamp), 0.02);
    // Ground truth sits between the two mocap samples around the frame.
    auto after = std::find_if(listed.begin(), listed.end(),
                              [&](const StampedPose& p) { return p.timestamp >= frame.timestamp; });
    ASSERT_NE(after, listed.end());
    ASSERT_NE(after, listed.begin());
    const auto& before = *std::prev(after);
    const double s = (frame.timestamp - before.timestamp) / (after->timestamp - before.timestamp);
    Eigen::Vector3d expected = (1 - s) * before.camera_to_world.translation() + s * after->camera_to_world.translation();
    EXPECT_LT((frame.ground_truth->translation() - expected).norm(), 1e-9);
    EXPECT_LT((frame.ground_truth->translation() - before.camera_to_world.translation()).norm(), 0.01);
    EXPECT_EQ((*ground_truth)[i].timestamp, frame.timestamp);
    // Real depth: most pixels valid and at desk distances.
    size_t valid = 0;
    for (float d : frame.depth) valid += d > 0.3f && d < 5.0f;
    EXPECT_GT(valid, frame.depth.size() / 2);
  }
  // Nearest pairing gave 11 of these frames the depth of the frame after them, 16 ms after their
  // colour. Now every frame but one takes a depth image 8-20 ms before its colour; frame 31's
  // is 20.2 ms before, beyond the 0.02 s tolerance, so it takes the nearest, frame 32's.
  std::set<std::string> depth_paths;
  size_t after_colour = 0;
  for (size_t i = 0; i < dataset->size(); ++i) {
    const Frame frame = dataset->frame(i);
    const double offset = std::stod(fs::path(frame.depth_path).stem().string()) - frame.timestamp;
    if (offset > 0) {
      ++after_colour;
      EXPECT_EQ(i, 31u);
    } else {
      EXPECT_LT(offset, -0.007) << "frame " << i;
    }
    depth_paths.insert(frame.depth_path);
  }
  EXPECT_EQ(after_colour, 1u);
  EXPECT_EQ(depth_paths.size(), dataset->size() - 1);
  const std::string first_rgb = dataset->frame(0).rgb_path;
  EXPECT_NE(first_rgb.find("1305031102.175304"), std::string::npos);
}

// ---------------- undistortion ----------------

TEST_F(DatasetFiles, UndistortsColourBilinearlyAndDepthByNearestNeighbour) {
  const int width = 160, height = 120;
  const Intrinsics k{width, height, 150.0, 150.0, 80.0, 60.0};
  const Distortion d{0.2, -0.3, 0.001, -0.002, 0.1};
  // Colour encodes the raw pixel position; depth is a step edge at x = 100.
  cv::Mat colour(height, width, CV_8UC3), depth(height, width, CV_16UC1);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      colour.at<cv::Vec3b>(y, x) = cv::Vec3b(0, static_cast<uint8_t>(y * 2), static_cast<uint8_t>(x));
      depth.at<uint16_t>(y, x) = x < 100 ? 1000 : 3000;
    }
  write_image(root_ / "colour" / "0.png", colour);
  write_image(root_ / "depth" / "0.png", depth);
  write_text(root_ / "camera.yaml", "width: 160\nheight: 120\nfx: 150\nfy: 150\ncx: 80\ncy: 60\n"
                                    "depth_scale: 1000\ndistortion: [0.2, -0.3, 0.001, -0.002, 0.1]\n");
  DatasetOptions o;
  o.type = DatasetType::folder;
  o.path = root_;
  auto dataset = open_dataset(o);
  EXPECT_DOUBLE_EQ(dataset->intrinsics().fx, k.fx);  // undistorted images keep the pinhole camera
  Frame frame = dataset->frame(0);
  size_t checked = 0;
  for (int v = 5; v < height - 5; v += 7)
    for (int u = 5; u < width - 5; u += 7) {
      // Reference: where the undistorted pixel (u, v) comes from in the raw image.
      const double x = (u - k.cx) / k.fx, y = (v - k.cy) / k.fy, r2 = x * x + y * y;
      const double radial = 1 + d.k1 * r2 + d.k2 * r2 * r2 + d.k3 * r2 * r2 * r2;
      const double xd = x * radial + 2 * d.p1 * x * y + d.p2 * (r2 + 2 * x * x);
      const double yd = y * radial + d.p1 * (r2 + 2 * y * y) + 2 * d.p2 * x * y;
      const double raw_u = k.fx * xd + k.cx, raw_v = k.fy * yd + k.cy;
      const size_t pixel = size_t(v) * width + u;
      const float z = frame.depth[pixel];
      if (raw_u < 1 || raw_v < 1 || raw_u > width - 2 || raw_v > height - 2) continue;
      ++checked;
      EXPECT_NEAR(frame.rgb[pixel * 3 + 0], raw_u, 1.0) << u << "," << v;
      EXPECT_NEAR(frame.rgb[pixel * 3 + 1], 2 * raw_v, 2.0) << u << "," << v;
      EXPECT_TRUE(z == 1.0f || z == 3.0f) << "blended depth " << z << " at " << u << "," << v;
      if (std::abs(raw_u - 100) > 1) EXPECT_EQ(z, raw_u < 100 ? 1.0f : 3.0f);
    }
  EXPECT_GT(checked, 200u);
}

// ---------------- Replica ----------------

class ReplicaFixture : public DatasetFiles {
 protected:
  void write_replica(const fs::path& scene, int frames) {
    std::string trajectory;
    for (int i = 0; i < frames; ++i) {
      char digits[16];
      std::snprintf(digits, sizeof digits, "%06d", i);
      write_image(scene / "results" / ("frame" + std::string(digits) + ".jpg"),
                  colour_image(48, 32, cv::Vec3b(200, 100, 50)));
      write_image(scene / "results" / ("depth" + std::string(digits) + ".png"), depth_image(48, 32, 2.0, 6553.5));
      Eigen::Matrix4d m = pose_at(i).matrix();
      for (int j = 0; j < 16; ++j) trajectory += fixed(m(j / 4, j % 4), 12) + (j == 15 ? "\n" : " ");
    }
    write_text(scene / "traj.txt", trajectory);
    write_text(scene.parent_path() / "cam_params.json",
               R"({"camera": {"w": 48, "h": 32, "fx": 40.0, "fy": 41.0, "cx": 23.5, "cy": 15.5, "scale": 6553.5}})");
  }
  DatasetOptions options(const fs::path& scene) {
    DatasetOptions o;
    o.type = DatasetType::replica;
    o.path = scene;
    return o;
  }
};

TEST_F(ReplicaFixture, LoadsFramesPosesAndCamera) {
  const fs::path scene = root_ / "Replica" / "room0";
  write_replica(scene, 4);
  auto dataset = open_dataset(options(scene));
  ASSERT_EQ(dataset->size(), 4u);
  EXPECT_DOUBLE_EQ(dataset->intrinsics().fy, 41.0);
  EXPECT_EQ(dataset->intrinsics().width, 48u);
  Frame frame = dataset->frame(3);
  EXPECT_NEAR(frame.depth[5], 2.0, 1e-4);
  EXPECT_NEAR(frame.rgb[0], 50, 3);  // JPEG, RGB order
  EXPECT_NEAR(frame.rgb[2], 200, 3);
  ASSERT_TRUE(frame.ground_truth.has_value());
  EXPECT_TRUE(frame.ground_truth->isApprox(pose_at(3), 1e-9));
  EXPECT_NE(frame.depth_path.find("depth000003.png"), std::string::npos);
  EXPECT_EQ(dataset->ground_truth()->size(), 4u);
}

// The JPEG header gives the size too.
TEST_F(ReplicaFixture, WrongSizeOfALaterJpegIsNamedWhenOpening) {
  const fs::path scene = root_ / "Replica" / "room0";
  write_replica(scene, 4);
  const fs::path third_colour = scene / "results" / "frame000002.jpg";
  write_image(third_colour, colour_image(50, 32, cv::Vec3b(200, 100, 50)));
  expect_error([&] { open_dataset(options(scene)); }, {third_colour.string(), "expected 48x32, got 50x32"});
}

TEST_F(ReplicaFixture, RejectsCorruptCopies) {
  const fs::path scene = root_ / "Replica" / "room0";
  write_replica(scene, 4);
  const fs::path jpg = scene / "results" / "frame000002.jpg";
  truncate(jpg);
  expect_error([&] { open_dataset(options(scene)); }, {jpg.string(), "truncated JPEG"});
  write_image(jpg, colour_image(48, 32, cv::Vec3b(1, 2, 3)));
  fs::remove(scene / "results" / "depth000001.png");
  expect_error([&] { open_dataset(options(scene)); }, {"depth000001.png", "does not exist"});
  write_replica(scene, 4);
  {
    std::string text;
    std::ifstream in(scene / "traj.txt");
    std::string line;
    for (int i = 0; i < 3 && std::getline(in, line); ++i) text += line + "\n";
    write_text(scene / "traj.txt", text);
  }
  expect_error([&] { open_dataset(options(scene)); }, {"traj.txt", "3 poses for 4 frames"});
  write_text(scene / "traj.txt", "1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n1 0 0 0 0 1 0 0 0 0 1\n");
  expect_error([&] { open_dataset(options(scene)); }, {"traj.txt:2", "16 numbers"});
  write_text(scene / "traj.txt", "2 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n");
  expect_error([&] { open_dataset(options(scene)); }, {"traj.txt:1", "not a rigid transform"});
  write_replica(scene, 4);
  write_text(root_ / "Replica" / "cam_params.json", R"({"camera": {"w": 48}})");
  expect_error([&] { open_dataset(options(scene)); }, {"cam_params.json"});
  write_text(root_ / "Replica" / "cam_params.json",
             R"({"camera": {"w": 64, "h": 32, "fx": 40.0, "fy": 41.0, "cx": 23.5, "cy": 15.5, "scale": 6553.5}})");
  expect_error([&] { open_dataset(options(scene)); }, {"depth000000.png", "expected 64x32, got 48x32"});
}

// ---------------- ScanNet ----------------

class ScanNetFixture : public DatasetFiles {
 protected:
  void write_scannet(const fs::path& scene, int frames, int invalid_frame) {
    for (int i = 0; i < frames; ++i) {
      const std::string n = std::to_string(i);
      write_image(scene / "color" / (n + ".jpg"), colour_image(96, 72, cv::Vec3b(0, 128, 255)));
      write_image(scene / "depth" / (n + ".png"), depth_image(48, 36, 1.5, 1000.0));
      std::string text;
      Eigen::Matrix4d m = pose_at(i).matrix();
      for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c)
          text += (i == invalid_frame ? std::string("-inf") : fixed(m(r, c), 12)) + (c == 3 ? "\n" : " ");
      write_text(scene / "pose" / (n + ".txt"), text);
    }
    write_text(scene / "intrinsic" / "intrinsic_depth.txt",
               "44.0 0 23.5 0\n0 45.0 17.5 0\n0 0 1 0\n0 0 0 1\n");
  }
  DatasetOptions options(const fs::path& scene) {
    DatasetOptions o;
    o.type = DatasetType::scannet;
    o.path = scene;
    return o;
  }
};

TEST_F(ScanNetFixture, ResizesColourAndSkipsInvalidPoses) {
  const fs::path scene = root_ / "scene0000_00";
  write_scannet(scene, 12, 2);
  auto dataset = open_dataset(options(scene));
  ASSERT_EQ(dataset->size(), 11u);
  ASSERT_EQ(dataset->warnings().size(), 1u);
  EXPECT_NE(dataset->warnings()[0].find("skipped 1 frames"), std::string::npos) << dataset->warnings()[0];
  Intrinsics k = dataset->intrinsics();
  EXPECT_EQ(k.width, 48u);
  EXPECT_EQ(k.height, 36u);
  EXPECT_DOUBLE_EQ(k.fx, 44.0);
  EXPECT_DOUBLE_EQ(k.cy, 17.5);
  Frame frame = dataset->frame(2);  // the third valid frame is file 3
  EXPECT_NE(frame.rgb_path.find("3.jpg"), std::string::npos);
  EXPECT_EQ(frame.rgb.size(), 48u * 36u * 3u);
  EXPECT_NEAR(frame.rgb[0], 255, 3);
  EXPECT_NEAR(frame.depth[7], 1.5f, 1e-6);
  EXPECT_TRUE(frame.ground_truth->isApprox(pose_at(3), 1e-9));
  EXPECT_NEAR(frame.timestamp, 3 / 30.0, 1e-12);
  // Files sort by number, not by name: 10 comes after 9.
  EXPECT_NE(dataset->frame(10).rgb_path.find("11.jpg"), std::string::npos);
}

TEST_F(ScanNetFixture, RejectsCorruptCopies) {
  const fs::path scene = root_ / "scene0000_00";
  write_scannet(scene, 3, -1);
  fs::remove(scene / "pose" / "1.txt");
  expect_error([&] { open_dataset(options(scene)); }, {(scene / "pose" / "1.txt").string(), "does not exist"});
  write_scannet(scene, 3, -1);
  write_text(scene / "pose" / "1.txt", "1 0 0 0\n0 1 0 0\n0 0 1\n");
  expect_error([&] { open_dataset(options(scene)); }, {"1.txt", "expected 16 numbers"});
  write_scannet(scene, 3, -1);
  truncate(scene / "depth" / "2.png");
  expect_error([&] { open_dataset(options(scene)); }, {(scene / "depth" / "2.png").string(), "truncated"});
  write_scannet(scene, 3, -1);
  fs::remove(scene / "intrinsic" / "intrinsic_depth.txt");
  expect_error([&] { open_dataset(options(scene)); }, {"intrinsic_depth.txt", "does not exist"});
  fs::remove_all(scene);
  write_scannet(scene, 1, 0);
  expect_error([&] { open_dataset(options(scene)); }, {"no frame has a valid pose"});
}

TEST_F(ScanNetFixture, ScalesColourIntrinsicsWhenDepthIntrinsicsAreAbsent) {
  const fs::path scene = root_ / "scene0000_00";
  write_scannet(scene, 2, -1);
  fs::remove(scene / "intrinsic" / "intrinsic_depth.txt");
  write_text(scene / "intrinsic" / "intrinsic_color.txt", "88.0 0 47.5 0\n0 90.0 35.5 0\n0 0 1 0\n0 0 0 1\n");
  auto dataset = open_dataset(options(scene));
  EXPECT_DOUBLE_EQ(dataset->intrinsics().fx, 44.0);
  EXPECT_DOUBLE_EQ(dataset->intrinsics().fy, 45.0);
  EXPECT_DOUBLE_EQ(dataset->intrinsics().cx, 23.5);  // pixel centres scale about the corner
  EXPECT_DOUBLE_EQ(dataset->intrinsics().cy, 17.5);
}

// ---------------- plain folder ----------------

class FolderFixture : public DatasetFiles {
 protected:
  void write_folder(const fs::path& folder, const std::vector<std::string>& names, const std::string& extra = "") {
    for (size_t i = 0; i < names.size(); ++i) {
      write_image(folder / "colour" / (names[i] + ".png"), colour_image(32, 24, cv::Vec3b(9, 8, uint8_t(i))));
      write_image(folder / "depth" / (names[i] + ".png"), depth_image(32, 24, 0.5 + i, 1000.0));
    }
    write_text(folder / "camera.yaml",
               "# Intel RealSense D435, 848x480 scaled down\nwidth: 32\nheight: 24\nfx: 30\nfy: 30\ncx: 15.5\n"
               "cy: 11.5\ndepth_scale: 1000\n" + extra);
  }
  DatasetOptions options(const fs::path& folder) {
    DatasetOptions o;
    o.type = DatasetType::folder;
    o.path = folder;
    return o;
  }
};

TEST_F(FolderFixture, PairsByNameInNumericOrder) {
  write_folder(root_, {"2", "10", "1"}, "fps: 10\n");
  auto dataset = open_dataset(options(root_));
  ASSERT_EQ(dataset->size(), 3u);
  EXPECT_FALSE(dataset->ground_truth().has_value());
  Frame frame = dataset->frame(2);
  EXPECT_NE(frame.rgb_path.find("10.png"), std::string::npos);
  EXPECT_NEAR(frame.timestamp, 0.2, 1e-12);  // index / fps
  EXPECT_FLOAT_EQ(frame.depth[1], 1.5f);    // the second image written
  EXPECT_EQ(frame.rgb[0], 1);
}

TEST_F(FolderFixture, TimestampsFromNamesAndGroundTruth) {
  write_folder(root_, {"100.000", "100.100", "100.200"}, "timestamps: names\n");
  std::string ground_truth;
  for (int k = 0; k <= 20; ++k) {
    double t = 99.95 + 0.01 * k;
    ground_truth += fixed(t) + " " + fixed(t, 6) + " 0 0 0 0 0 1\n";
  }
  write_text(root_ / "groundtruth.txt", ground_truth);
  auto dataset = open_dataset(options(root_));
  ASSERT_EQ(dataset->size(), 3u);
  Frame frame = dataset->frame(1);
  EXPECT_DOUBLE_EQ(frame.timestamp, 100.1);
  ASSERT_TRUE(frame.ground_truth.has_value());
  EXPECT_NEAR(frame.ground_truth->translation().x(), 100.1, 1e-9);
  EXPECT_FALSE(dataset->frame(2).ground_truth.has_value());  // after the last pose
}

TEST_F(FolderFixture, RejectsBadCameraFilesAndMissingPairs) {
  write_folder(root_, {"0", "1"}, "depth_scael: 1000\n");
  expect_error([&] { open_dataset(options(root_)); }, {"camera.yaml", "unknown key 'depth_scael'"});
  write_folder(root_, {"0", "1"}, "fps: fast\n");
  expect_error([&] { open_dataset(options(root_)); }, {"camera.yaml", "key 'fps'", "a number in (0, inf)", "'fast'"});
  write_text(root_ / "camera.yaml", "width: 32\nheight: 24\nfx: 30\nfy: 30\ncx: 15.5\ncy: 11.5\n");
  expect_error([&] { open_dataset(options(root_)); }, {"camera.yaml", "missing required key 'depth_scale'"});
  write_folder(root_, {"0", "1"});
  fs::remove(root_ / "depth" / "1.png");
  expect_error([&] { open_dataset(options(root_)); }, {(root_ / "colour" / "1.png").string(), "no depth image"});
  write_folder(root_, {"0", "1"}, "timestamps: names\n");
  write_image(root_ / "colour" / "x.png", colour_image(32, 24, cv::Vec3b(0, 0, 0)));
  write_image(root_ / "depth" / "x.png", depth_image(32, 24, 1.0, 1000.0));
  expect_error([&] { open_dataset(options(root_)); }, {"timestamps", "number of seconds"});
  fs::remove_all(root_ / "depth");
  expect_error([&] { open_dataset(options(root_)); }, {(root_ / "depth").string(), "does not exist"});
}

// ---------------- options and helpers ----------------

TEST(DatasetOptions, ReadsFromConfigAndRejectsBadValues) {
  const fs::path file = fs::temp_directory_path() / "slaim_dataset_options" / "run.yaml";
  Config config = Config::parse(
      "dataset:\n  type: scannet\n  path: ../data/scene0000_00\n  stride: 2\n  max_frames: 100\n"
      "  first_frame: 5\n  crop: 10\n  depth_scale: 1000\n  association_tolerance: 0.03\n  camera: fr2\n",
      file);
  ConfigReader reader(config);
  DatasetOptions options;
  options.read(reader);
  EXPECT_NO_THROW(reader.reject_unknown_keys());
  EXPECT_EQ(options.type, DatasetType::scannet);
  EXPECT_EQ(options.path, (file.parent_path() / "../data/scene0000_00").lexically_normal());
  EXPECT_EQ(options.stride, 2u);
  EXPECT_EQ(options.max_frames, 100u);
  EXPECT_EQ(options.first_frame, 5u);
  EXPECT_EQ(options.crop, 10u);
  EXPECT_EQ(options.depth_scale, 1000.0);
  EXPECT_DOUBLE_EQ(options.association_tolerance, 0.03);
  EXPECT_EQ(options.camera, "fr2");

  auto reject = [&](const std::string& yaml, std::initializer_list<std::string> parts) {
    Config bad = Config::parse(yaml, file);
    ConfigReader bad_reader(bad);
    DatasetOptions o;
    expect_error([&] { o.read(bad_reader); }, parts);
  };
  reject("dataset:\n  type: kinect\n  path: x\n", {"run.yaml", "key 'dataset.type'", "one of tum, replica"});
  reject("dataset:\n  type: tum\n  path: x\n  stride: 0\n", {"key 'dataset.stride'", "[1, inf)", "'0'"});
  reject("dataset:\n  type: tum\n  path: x\n  depth_scale: -5\n", {"key 'dataset.depth_scale'", "(0, inf)"});
  reject("dataset:\n  type: tum\n  path: x\n  camera: fr4\n", {"key 'dataset.camera'", "fr1, fr2, fr3"});
  reject("dataset:\n  type: tum\n", {"missing required key 'dataset.path'"});
  EXPECT_EQ(dataset_type_name(DatasetType::replica), "replica");
}

TEST(DatasetOptions, MissingFolderIsNamed) {
  DatasetOptions options;
  options.path = "/nonexistent/slaim/dataset";
  expect_error([&] { open_dataset(options); }, {"/nonexistent/slaim/dataset", "does not exist"});
}

TEST(SyntheticDataset, OpensFromAConfigWithItsGroundTruth) {
  Config config = Config::parse(
      "dataset: {type: synthetic, path: ., max_frames: 3}\nsynthetic: {width: 32, height: 24, frames: 5, seed: 7}\n",
      "synthetic.yaml");
  ConfigReader reader(config);
  DatasetOptions options;
  options.read(reader);
  EXPECT_NO_THROW(reader.reject_unknown_keys());
  EXPECT_EQ(options.synthetic.width, 32u);
  EXPECT_EQ(options.synthetic.seed, 7u);
  const std::unique_ptr<Dataset> dataset = open_dataset(options);
  EXPECT_EQ(dataset->name(), "synthetic");
  ASSERT_EQ(dataset->size(), 3u);  // max_frames caps the scene's frames
  EXPECT_EQ(dataset->intrinsics().width, 32u);
  EXPECT_EQ(dataset->intrinsics().height, 24u);
  const Frame frame = dataset->frame(2);
  EXPECT_EQ(frame.rgb.size(), 32u * 24u * 3u);
  ASSERT_EQ(frame.depth.size(), 32u * 24u);
  EXPECT_GT(*std::max_element(frame.depth.begin(), frame.depth.end()), 0.5f);
  const std::optional<Trajectory> truth = dataset->ground_truth();
  ASSERT_TRUE(truth.has_value());
  ASSERT_EQ(truth->size(), 3u);
  ASSERT_TRUE(frame.ground_truth.has_value());
  EXPECT_TRUE(frame.ground_truth->isApprox((*truth)[2].camera_to_world, 1e-12));
  const std::optional<Mesh> mesh = dataset->ground_truth_mesh();
  ASSERT_TRUE(mesh.has_value());
  EXPECT_FALSE(mesh->empty());

  SyntheticScene scene(options.synthetic);
  const Frame direct = scene.render(2);
  EXPECT_EQ(direct.rgb, frame.rgb);
  EXPECT_EQ(direct.depth, frame.depth);
}

TEST(SyntheticDataset, BadSettingsAreNamed) {
  Config config = Config::parse("dataset: {type: synthetic, path: .}\nsynthetic: {width: 8}\n", "bad.yaml");
  ConfigReader reader(config);
  DatasetOptions options;
  expect_error([&] { options.read(reader); }, {"bad.yaml", "key 'synthetic.width'", "[16, 4096]"});
}

TEST(InterpolatePose, SlerpsBetweenNeighboursWithinTheGap) {
  Trajectory trajectory;
  for (double t : {0.0, 1.0, 3.0}) trajectory.push_back(StampedPose{t, pose_at(t)});
  EXPECT_TRUE(interpolate_pose(trajectory, 0.25, 1.5)->isApprox(pose_at(0.25), 1e-12));
  EXPECT_TRUE(interpolate_pose(trajectory, 1.0, 0.0)->isApprox(pose_at(1.0), 1e-12));
  EXPECT_FALSE(interpolate_pose(trajectory, 2.0, 1.5).has_value());  // samples 2 s apart
  EXPECT_TRUE(interpolate_pose(trajectory, 2.0, 2.0)->isApprox(pose_at(2.0), 1e-12));
  EXPECT_FALSE(interpolate_pose(trajectory, -0.1, 10).has_value());
  EXPECT_FALSE(interpolate_pose(trajectory, 3.1, 10).has_value());
}

TEST(TumCamera, HasTheBenchmarkParameters) {
  EXPECT_DOUBLE_EQ(tum_camera("fr2").intrinsics.fy, 521.0);
  EXPECT_DOUBLE_EQ(tum_camera("fr2").distortion.k3, 0.9172);
  EXPECT_FALSE(tum_camera("fr3").distortion.any());
  EXPECT_THROW(tum_camera("fr9"), std::invalid_argument);
}

}  // namespace
}  // namespace slaim::io
