#include <cstdio>
#include <memory>
#include <string>

#include "commands.hpp"
#include "slaim/eval/ate.hpp"
#include "slaim/eval/rpe.hpp"
#include "slaim/io/trajectory.hpp"

namespace slaim::app {

// `eval` groups several metrics (trajectory, mesh); whichever registers first creates it.
CLI::App* eval_command(CLI::App& app) {
  auto existing = app.get_subcommands([](CLI::App* command) { return command->get_name() == "eval"; });
  if (!existing.empty()) return existing.front();
  CLI::App* eval = app.add_subcommand("eval", "evaluate results against ground truth");
  eval->require_subcommand(1);
  return eval;
}

namespace {


struct AteArguments {
  std::string estimate, ground_truth;
  bool json = false, sim3 = false;
  double max_difference = 0.02, rpe_delta = 1.0;
};

void run_eval_ate(const AteArguments& arguments) {
  const io::Trajectory estimate = io::read_tum_trajectory(arguments.estimate);
  const io::Trajectory ground_truth = io::read_tum_trajectory(arguments.ground_truth);
  for (const auto& [trajectory, path] : {std::pair{&estimate, &arguments.estimate}, std::pair{&ground_truth, &arguments.ground_truth}})
    if (trajectory->empty())
      throw std::runtime_error(*path + ": no poses (expected lines 'timestamp tx ty tz qx qy qz qw')");
  const eval::AlignmentKind kind = arguments.sim3 ? eval::AlignmentKind::sim3 : eval::AlignmentKind::se3;
  const eval::AteResult ate =
      eval::absolute_trajectory_error(estimate, ground_truth, eval::AteOptions{kind, arguments.max_difference});
  eval::RpeOptions rpe_options;
  rpe_options.delta_seconds = arguments.rpe_delta;
  rpe_options.max_time_difference = arguments.max_difference;
  const eval::RpeResult rpe = eval::relative_pose_error(estimate, ground_truth, rpe_options);
  if (arguments.json) {
    std::printf("%s\n", eval::trajectory_report_json(ate, &rpe, kind).c_str());
    return;
  }
  const eval::ErrorStatistics& t = ate.translation;
  std::printf("ATE after %s alignment: %zu of %zu estimated poses matched (ground truth: %zu poses)\n",
              arguments.sim3 ? "Sim(3)" : "SE(3)", t.count, ate.estimate_poses, ate.ground_truth_poses);
  std::printf("  rmse %.2f cm  mean %.2f cm  median %.2f cm  max %.2f cm\n", 100 * t.rmse, 100 * t.mean,
              100 * t.median, 100 * t.max);
  if (arguments.sim3) std::printf("  scale %.6f\n", ate.alignment.scale);
  if (rpe.translation.count == 0) {
    std::printf("RPE over %g s: no pose pairs (the matched poses span less than that)\n", rpe.delta_seconds);
  } else {
    std::printf("RPE over %g s (%zu pairs): translation rmse %.2f cm, rotation rmse %.3f deg\n", rpe.delta_seconds,
                rpe.translation.count, 100 * rpe.translation.rmse, rpe.rotation_degrees.rmse);
  }
}

}  // namespace

void add_eval_ate_command(CLI::App& app) {
  CLI::App* command = eval_command(app)->add_subcommand(
      "ate", "absolute trajectory error (and RPE) of a TUM-format trajectory against ground truth");
  auto arguments = std::make_shared<AteArguments>();
  command->add_option("EST", arguments->estimate, "estimated trajectory (timestamp tx ty tz qx qy qz qw)")
      ->required()
      ->check(CLI::ExistingFile);
  command->add_option("GT", arguments->ground_truth, "ground-truth trajectory, same format")
      ->required()
      ->check(CLI::ExistingFile);
  command->add_flag("--json", arguments->json, "print the results as JSON");
  command->add_flag("--sim3", arguments->sim3, "align with scale (Sim(3)) instead of rigidly (SE(3))");
  command->add_option("--max-difference", arguments->max_difference,
                      "largest timestamp difference, in seconds, of an associated pose pair")
      ->capture_default_str()
      ->check(positive_number());
  command->add_option("--rpe-delta", arguments->rpe_delta, "time step of the relative pose error, in seconds")
      ->capture_default_str()
      ->check(positive_number());
  command->callback([arguments] { run_eval_ate(*arguments); });
}

}  // namespace slaim::app
