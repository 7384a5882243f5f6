#include <cstdio>
#include <memory>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.hpp"
#include "slaim/eval/cull.hpp"
#include "slaim/eval/mesh_metrics.hpp"
#include "slaim/io/ply.hpp"
#include "slaim/io/synthetic.hpp"
#include "slaim/io/trajectory.hpp"

namespace slaim::app {
namespace {

Intrinsics parse_intrinsics(const std::string& text) {
  std::vector<double> values;
  std::stringstream fields(text);
  std::string field;
  while (std::getline(fields, field, ',')) {
    size_t used = 0;
    double value = 0;
    try {
      value = std::stod(field, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != field.size()) throw std::runtime_error("--intrinsics: '" + field + "' is not a number");
    values.push_back(value);
  }
  if (values.size() != 6 || !(values[0] > 0 && values[1] > 0 && values[4] >= 1 && values[5] >= 1))
    throw std::runtime_error("--intrinsics: expected fx,fy,cx,cy,width,height with positive values");
  Intrinsics k;
  k.fx = values[0];
  k.fy = values[1];
  k.cx = values[2];
  k.cy = values[3];
  k.width = static_cast<uint32_t>(values[4]);
  k.height = static_cast<uint32_t>(values[5]);
  return k;
}

struct EvalMeshArguments {
  std::string reconstruction, ground_truth, poses, camera, intrinsics;
  bool cull = false, cull_ground_truth = false, json = false, no_occlusion = false;
  uint32_t view_stride = 1;
  eval::MeshMetricsOptions metrics;
};

void run_eval_mesh(const EvalMeshArguments& args) {
  Mesh reconstruction = io::read_ply(args.reconstruction);
  Mesh ground_truth = io::read_ply(args.ground_truth);
  std::vector<Eigen::Isometry3d> views;
  Intrinsics intrinsics;
  if (!args.poses.empty()) {
    if (args.camera.empty() == args.intrinsics.empty())
      throw std::runtime_error("--poses needs the camera: give exactly one of --camera and --intrinsics");
    intrinsics = args.camera.empty() ? parse_intrinsics(args.intrinsics) : io::read_camera_file(args.camera).intrinsics;
    const io::Trajectory trajectory = io::read_tum_trajectory(args.poses);
    for (size_t i = 0; i < trajectory.size(); i += args.view_stride) views.push_back(trajectory[i].camera_to_world);
    if (views.empty()) throw std::runtime_error(args.poses + ": trajectory has no poses");
  } else if (args.cull || args.cull_ground_truth) {
    throw std::runtime_error("--cull needs --poses and the camera");
  }
  const size_t rec_faces_before = reconstruction.faces.size(), gt_faces_before = ground_truth.faces.size();
  // Depth L1 renders the meshes at the views, which already hides what they did not see;
  // culling would only add holes where faces straddle a frustum's edge.
  std::optional<eval::DepthL1> depth_l1;
  if (!views.empty()) depth_l1 = eval::depth_l1(reconstruction, ground_truth, views, intrinsics);
  if (args.cull || args.cull_ground_truth) {
    eval::CullOptions cull_options;
    cull_options.occlusion = !args.no_occlusion;
    const std::vector<eval::CullView> cull_views = eval::render_cull_views(ground_truth, views, intrinsics);
    if (args.cull) reconstruction = eval::cull_mesh(reconstruction, cull_views, intrinsics, cull_options);
    if (args.cull_ground_truth) ground_truth = eval::cull_mesh(ground_truth, cull_views, intrinsics, cull_options);
    if (reconstruction.empty()) throw std::runtime_error(args.reconstruction + ": no face survives culling to the camera views");
  }
  eval::MeshMetrics metrics = eval::reconstruction_metrics(reconstruction, ground_truth, args.metrics);
  metrics.depth_views = depth_l1 ? views.size() : 0;
  if (args.json) {
    std::printf("{\"accuracy_m\": %.6f, \"completion_m\": %.6f, \"completion_ratio\": %.6f, \"completion_threshold_m\": %.4f, "
                "\"samples\": %zu, \"depth_l1_m\": %s, \"depth_l1_covered_m\": %s, \"depth_missing_fraction\": %s, \"depth_views\": %zu, \"reconstruction_faces\": %zu, "
                "\"reconstruction_faces_evaluated\": %zu, \"ground_truth_faces\": %zu, \"ground_truth_faces_evaluated\": %zu}\n",
                metrics.accuracy, metrics.completion, metrics.completion_ratio, args.metrics.completion_threshold,
                metrics.samples, depth_l1 ? std::to_string(depth_l1->all).c_str() : "null",
                depth_l1 ? std::to_string(depth_l1->covered).c_str() : "null",
                depth_l1 ? std::to_string(depth_l1->missing_fraction).c_str() : "null",
                metrics.depth_views, rec_faces_before, reconstruction.faces.size(), gt_faces_before,
                ground_truth.faces.size());
    return;
  }
  std::printf("accuracy:         %.3f cm\n", 100 * metrics.accuracy);
  std::printf("completion:       %.3f cm\n", 100 * metrics.completion);
  std::printf("completion ratio: %.2f %% (within %.1f cm)\n", 100 * metrics.completion_ratio,
              100 * args.metrics.completion_threshold);
  if (depth_l1)
    std::printf("depth L1:         %.3f cm over %zu views (%.3f cm where both meshes render; %.2f %% of pixels missing)\n",
                100 * depth_l1->all, metrics.depth_views, 100 * depth_l1->covered, 100 * depth_l1->missing_fraction);
  std::printf("faces:            reconstruction %zu of %zu, ground truth %zu of %zu; %zu samples each\n",
              reconstruction.faces.size(), rec_faces_before, ground_truth.faces.size(), gt_faces_before, metrics.samples);
}

}  // namespace

void add_eval_mesh_command(CLI::App& app) {
  CLI::App* command = eval_command(app)->add_subcommand(
      "mesh", "accuracy, completion, completion ratio and depth L1 of a reconstructed mesh against ground truth");
  auto args = std::make_shared<EvalMeshArguments>();
  command->add_option("REC", args->reconstruction, "reconstructed mesh (PLY)")->required()->check(CLI::ExistingFile);
  command->add_option("GT", args->ground_truth, "ground-truth mesh (PLY)")->required()->check(CLI::ExistingFile);
  command->add_option("--poses", args->poses, "camera-to-world trajectory (TUM format): views for culling and depth L1");
  command->add_option("--camera", args->camera, "camera.yaml with fx fy cx cy width height (as slaim synth writes)");
  command->add_option("--intrinsics", args->intrinsics, "fx,fy,cx,cy,width,height");
  command->add_option("--view-stride", args->view_stride, "use every n-th pose")->capture_default_str()->check(positive_number());
  command->add_flag("--cull", args->cull, "cull the reconstruction to the views' frusta, occluded by the ground truth");
  command->add_flag("--cull-gt", args->cull_ground_truth, "cull the ground truth the same way");
  command->add_flag("--no-occlusion", args->no_occlusion, "cull by the frusta only");
  // 10^8 points of 12 bytes each, and their k-d tree, are what a 24 GB machine holds.
  command->add_option("--samples", args->metrics.samples, "points sampled on each mesh")
      ->capture_default_str()
      ->check(CLI::Range(size_t(1), size_t(100000000)));
  command->add_option("--seed", args->metrics.seed, "sampling seed")->capture_default_str();
  command->add_option("--threshold", args->metrics.completion_threshold, "completion ratio distance in metres")
      ->capture_default_str()->check(positive_number());
  command->add_flag("--json", args->json, "print one JSON object (metres) instead of text");
  command->callback([args] { run_eval_mesh(*args); });
}

}  // namespace slaim::app
