// `slaim render CHECKPOINT_DIR [--keyframe N | --pose "tx ty tz qx qy qz qw" | --trajectory FILE]`:
// colour and depth images of a saved map from its keyframes or any camera-to-world pose.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>

#include "commands.hpp"
#include "slaim/io/checkpoint.hpp"
#include "slaim/io/png.hpp"
#include "slaim/io/trajectory.hpp"
#include "slaim/slam/view_renderer.hpp"

namespace slaim::app {
namespace {

namespace fs = std::filesystem;

struct RenderArguments {
  std::string checkpoint, out = "render", pose, trajectory;
  std::vector<uint32_t> keyframes;  // frame indices; none (and no pose or trajectory): every keyframe
  uint32_t width = 0;               // 0: the stream's width
};

struct NamedPose {
  std::string name;
  Eigen::Isometry3d camera_to_world;
};

Eigen::Isometry3d parse_pose(const std::string& text) {
  std::istringstream in(text);
  double v[7];
  for (double& x : v)
    if (!(in >> x)) throw std::runtime_error("--pose: expected 7 numbers \"tx ty tz qx qy qz qw\", got '" + text + "'");
  std::string rest;
  if (in >> rest) throw std::runtime_error("--pose: expected 7 numbers \"tx ty tz qx qy qz qw\", got '" + text + "'");
  Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);
  if (!(q.norm() > 1e-9)) throw std::runtime_error("--pose: the quaternion is zero");
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = q.normalized().toRotationMatrix();
  pose.translation() = Eigen::Vector3d(v[0], v[1], v[2]);
  return pose;
}

std::vector<NamedPose> chosen_poses(const RenderArguments& args, const io::LoadedCheckpoint& checkpoint) {
  const int sources = !args.pose.empty() + !args.trajectory.empty() + !args.keyframes.empty();
  if (sources > 1) throw std::runtime_error("give at most one of --keyframe, --pose and --trajectory");
  std::vector<NamedPose> poses;
  if (!args.pose.empty()) {
    poses.push_back({"pose", parse_pose(args.pose)});
  } else if (!args.trajectory.empty()) {
    const io::Trajectory trajectory = io::read_tum_trajectory(args.trajectory);
    char name[32];
    for (size_t i = 0; i < trajectory.size(); ++i) {
      std::snprintf(name, sizeof(name), "%06zu", i);
      poses.push_back({name, trajectory[i].camera_to_world});
    }
    if (poses.empty()) throw std::runtime_error(args.trajectory + ": the trajectory holds no pose");
  } else {
    const auto& keyframes = checkpoint.map->keyframes();
    for (const auto& keyframe : keyframes) {
      const bool wanted = args.keyframes.empty() || std::find(args.keyframes.begin(), args.keyframes.end(),
                                                              keyframe.frame_index) != args.keyframes.end();
      if (wanted) poses.push_back({"keyframe_" + std::to_string(keyframe.frame_index), keyframe.pose});
    }
    for (uint32_t wanted : args.keyframes)
      if (std::none_of(keyframes.begin(), keyframes.end(), [&](const auto& k) { return k.frame_index == wanted; }))
        throw std::runtime_error("--keyframe " + std::to_string(wanted) + ": frame " + std::to_string(wanted) +
                                 " is not a keyframe of checkpoint '" + args.checkpoint + "' (see its keyframes.txt)");
  }
  return poses;
}

void render(const GlobalOptions& global, const RenderArguments& args) {
  gpu::Context context(global.context_options());
  io::LoadedCheckpoint checkpoint = io::load_checkpoint(context, args.checkpoint);
  const std::vector<NamedPose> poses = chosen_poses(args, checkpoint);
  const Intrinsics& stream = checkpoint.intrinsics;
  const Intrinsics camera =
      args.width == 0 ? stream : slam::scale_intrinsics(stream, double(args.width) / double(stream.width));
  const fs::path out = args.out;
  fs::create_directories(out);
  slam::ViewRenderer renderer(*checkpoint.map);
  for (const NamedPose& pose : poses) {
    const loss::ImageLevel view = renderer.render(pose.camera_to_world, camera);
    const cv::Size size(int(camera.width), int(camera.height));
    cv::Mat colour, depth;
    cv::Mat(size, CV_32FC3, const_cast<float*>(view.rgb.data())).convertTo(colour, CV_8UC3, 255.0);
    cv::cvtColor(colour, colour, cv::COLOR_RGB2BGR);
    // TUM's convention: 16-bit depth, 5000 per metre, 0 where the ray found no surface.
    cv::Mat(size, CV_32F, const_cast<float*>(view.depth.data())).convertTo(depth, CV_16U, 5000.0);
    io::write_png_atomically(out / ("colour_" + pose.name + ".png"), colour);
    io::write_png_atomically(out / ("depth_" + pose.name + ".png"), depth);
  }
  std::printf("%zu views of %ux%u -> %s (colour_*.png; depth_*.png 16-bit, 5000 per metre)\n", poses.size(), camera.width,
              camera.height, out.string().c_str());
}

}  // namespace

void add_render_command(CLI::App& app, const GlobalOptions& global) {
  CLI::App* command =
      app.add_subcommand("render", "render colour and depth images of a checkpoint that `slaim run` saved");
  auto args = std::make_shared<RenderArguments>();
  command->add_option("checkpoint", args->checkpoint, "checkpoint folder (DIR/checkpoint of a run)")->required();
  command->add_option("--out", args->out, "output folder")->capture_default_str();
  command->add_option("--keyframe", args->keyframes, "frame index of a keyframe to render (repeatable; default: every keyframe)");
  command->add_option("--pose", args->pose, "camera-to-world pose \"tx ty tz qx qy qz qw\" (TUM order)");
  command->add_option("--trajectory", args->trajectory, "render every pose of a TUM-format trajectory file")
      ->check(CLI::ExistingFile);
  command->add_option("--width", args->width, "image width in pixels (default: the stream's; height follows)")
      ->check(CLI::Range(1u, 16384u));
  command->callback([&global, args] { render(global, *args); });
}

}  // namespace slaim::app
