// `slaim run [CONFIG] [--data PATH] [--out DIR]`: the SLAM system over a dataset, with its
// outputs written into DIR as the run goes (trajectory after every keyframe, so an interrupted
// run keeps what it computed).
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iomanip>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <unistd.h>

#include "commands.hpp"
#include "map_outputs.hpp"
#include "progress.hpp"
#include "slaim/eval/ate.hpp"
#include "slaim/eval/trajectory_plot.hpp"
#include "slaim/eval/view_metrics.hpp"
#include "slaim/io/checkpoint.hpp"
#include "slaim/io/config.hpp"
#include "slaim/io/dataset.hpp"
#include "slaim/io/file.hpp"
#include "slaim/io/ply.hpp"
#include "slaim/io/png.hpp"
#include "slaim/io/slam_options.hpp"
#include "slaim/io/synthetic.hpp"
#include "slaim/io/trajectory.hpp"
#include "slaim/slam/depth_time.hpp"
#include "slaim/slam/system.hpp"
#include "slaim/slam/view_renderer.hpp"

namespace slaim::app {

namespace fs = std::filesystem;

namespace {

// The first Ctrl-C lets the current frame finish and every output be written; a second one
// ends the process at once.
std::atomic<int> g_interrupts{0};
extern "C" void on_interrupt(int) {
  if (g_interrupts.fetch_add(1) == 0) return;
  static const char message[] = "\nslaim: second interrupt: aborting now; the outputs may be incomplete\n";
  (void)!write(STDERR_FILENO, message, sizeof(message) - 1);
  _exit(130);
}

// Keeps on_interrupt installed for the whole run, outputs included.
class InterruptHandler {
 public:
  // The count is cleared before the handler can see a signal of this run.
  InterruptHandler() : previous_((g_interrupts = 0, std::signal(SIGINT, on_interrupt))) {}
  ~InterruptHandler() { std::signal(SIGINT, previous_); }
  InterruptHandler(const InterruptHandler&) = delete;
  InterruptHandler& operator=(const InterruptHandler&) = delete;
  bool interrupted() const { return g_interrupts > 0; }

 private:
  void (*previous_)(int);
};

// What `slaim run` writes into its folder; --overwrite removes these (and nothing else).
constexpr const char* kRunOutputs[] = {"config.yaml",  "camera.yaml", "groundtruth.txt", "ground_truth_mesh.ply",
                                       "trajectory.txt", "keyframes.txt", "frames.csv", "metrics.json", "checkpoint",
                                       "trajectory.png", "mesh.ply",      "views"};

// An output folder must be new or empty, unless `overwrite` allows replacing a run's files.
void prepare_output_folder(const fs::path& out, bool overwrite) {
  if (fs::exists(out) && !fs::is_directory(out))
    throw std::runtime_error(out.string() + ": --out names a file, expected a folder");
  if (fs::exists(out) && !fs::is_empty(out)) {
    if (!overwrite)
      throw std::runtime_error(out.string() + ": output folder is not empty; choose a new --out, or pass --overwrite to "
                               "replace the files of an earlier run there");
    for (const char* name : kRunOutputs) {
      fs::remove_all(out / name);
      fs::path temporary = out / name;
      temporary += ".tmp";
      fs::remove_all(temporary);
    }
  }
  fs::create_directories(out);
}

// Whether a phase ended with finite losses and map parameters.
bool phase_is_finite(const slam::PhaseLosses& losses) {
  return std::isfinite(losses.first.total()) && std::isfinite(losses.last.total()) && losses.parameters_finite;
}

// Which phase of a frame produced a non-finite loss, pose or map parameter, or nullptr when
// all are finite.
const char* non_finite_phase(const slam::FrameResult& result) {
  if (!phase_is_finite(result.tracking)) return "tracking";
  if (!phase_is_finite(result.local_ba)) return "local bundle adjustment";
  if (!phase_is_finite(result.global_ba)) return "global bundle adjustment";
  if (!result.pose.matrix().allFinite()) return result.mapped ? "mapping" : "tracking";
  return nullptr;
}

bool trajectory_is_finite(const std::vector<slam::TrajectoryPose>& poses) {
  for (const auto& p : poses)
    if (!p.pose.matrix().allFinite()) return false;
  return true;
}

struct OutputOptions {
  double mesh_voxel_size = 0.02;
  bool checkpoint = true;
  uint32_t views = 4;         // keyframes rendered into views/, evenly spaced; 0 = none
  uint32_t view_width = 320;  // pixels; views are never rendered larger than the input
  uint32_t quality_views = 8; // frames that were not keyframes measured against their input; 0 = none
  bool guided_quality_views = false;  // each also rendered with the input's depth guiding its samples
  bool kernel_profile = false;        // metrics.json's kernel_profile: device time per kernel and phase
};

struct RunArguments {
  std::string config, data, out = "slaim_out";
  std::string map;  // a checkpoint folder: localisation against it
  std::vector<std::string> settings;
  uint32_t max_frames = 0;
  bool overwrite = false;
};

std::optional<eval::AteResult> running_ate(const io::Trajectory& estimate, const std::optional<io::Trajectory>& truth) {
  if (!truth || estimate.size() < 3) return std::nullopt;
  try {
    return eval::absolute_trajectory_error(estimate, *truth);
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

void write_keyframes(const fs::path& path, const std::vector<slam::TrajectoryPose>& poses) {
  std::ostringstream text;
  text << "# keyframes: stream index, timestamp\n";
  for (const auto& p : poses)
    if (p.keyframe) text << p.index << ' ' << std::fixed << p.timestamp << '\n';
  io::write_file_atomically(path, text.str());
}

// One line per processed frame: what tracking and mapping did with it, so that a lost frame
// or a phase whose loss rose can be looked at after the run.
void write_frame_log(const fs::path& path, const std::vector<slam::FrameResult>& results) {
  std::ostringstream text;
  text << "index,timestamp,keyframe,mapped,state,lost_reason,valid_depth_fraction,tracking_s,mapping_s,"
          "tracking_loss_first,tracking_loss_last,same_rays_loss_before,same_rays_loss_after,"
          "local_ba_loss_first,local_ba_loss_last,global_ba_loss_first,global_ba_loss_last,"
          "correction_rotation_deg,correction_translation_cm,reach_boost_rotation,reach_boost_translation,"
          "large_correction_schedule\n";
  text << std::setprecision(9);
  for (const slam::FrameResult& r : results) {
    auto losses = [&](const slam::PhaseLosses& phase) {
      if (phase.iterations == 0) return std::string(",");
      std::ostringstream pair;
      pair << std::setprecision(9) << phase.first.total() << ',' << phase.last.total();
      return pair.str();
    };
    text << r.index << ',' << std::fixed << std::setprecision(6) << r.timestamp << std::defaultfloat
         << std::setprecision(9) << ',' << r.keyframe << ',' << r.mapped << ','
         << (r.state == slam::TrackingState::lost ? "lost" : "tracking") << ',' << slam::to_string(r.lost_reason) << ','
         << r.valid_depth_fraction << ',' << r.tracking_seconds << ',' << r.mapping_seconds << ','
         << losses(r.tracking) << ',';
    if (r.same_rays_loss_before > 0 || r.same_rays_loss_after > 0)
      text << r.same_rays_loss_before << ',' << r.same_rays_loss_after;
    else
      text << ',';
    text << ',' << losses(r.local_ba) << ',' << losses(r.global_ba) << ',';
    if (r.tracking.iterations > 0)
      text << r.tracking_correction.rotation * 180.0 / M_PI << ',' << r.tracking_correction.translation * 100.0 << ','
           << r.tracking_reach_boost.rotation << ',' << r.tracking_reach_boost.translation << ','
           << r.tracking_large_correction;
    else
      text << ",,,,";
    text << '\n';
  }
  io::write_file_atomically(path, text.str());
}

std::string format_duration(double seconds) {
  char text[32];
  const int s = static_cast<int>(std::lround(seconds));
  std::snprintf(text, sizeof(text), "%d:%02d", s / 60, s % 60);
  return text;
}

// `count` (at most `size`) positions of 0..size-1 evenly spaced, first and last included; one
// alone is the middle one.
std::vector<size_t> evenly_spaced(size_t count, size_t size) {
  count = std::min(count, size);
  std::vector<size_t> chosen;
  for (size_t i = 0; i < count; ++i)
    chosen.push_back(count == 1 ? size / 2 : (i * (size - 1) + (count - 1) / 2) / (count - 1));
  return chosen;
}

// For `views` keyframes evenly spaced over the run (first and last included), writes
// views/view_<frame index>.png: input colour | rendered colour over input depth | rendered
// depth, both depths colour-mapped over the input depth's range. Returns the seconds spent.
double write_views(slam::System& system, const io::Dataset& dataset, const OutputOptions& output, const fs::path& folder) {
  const auto start = std::chrono::steady_clock::now();
  slam::Map& map = *system.map();
  const auto& keyframes = map.keyframes();
  const std::vector<size_t> chosen = evenly_spaced(output.views, keyframes.size());
  const size_t count = chosen.size();
  if (count == 0) return 0;
  fs::create_directories(folder);
  slam::ViewRenderer renderer(map);
  ProgressLine progress;
  for (size_t i = 0; i < count; ++i) {
    const slam::Keyframe& keyframe = keyframes[chosen[i]];
    const Frame input = dataset.frame(keyframe.frame_index);
    const Intrinsics k = slam::scale_intrinsics(
        input.intrinsics, std::min(1.0, double(output.view_width) / input.intrinsics.width));
    const loss::ImageLevel view = renderer.render(keyframe.pose, k);
    const cv::Size size(int(k.width), int(k.height));

    cv::Mat input_rgb(int(input.intrinsics.height), int(input.intrinsics.width), CV_8UC3,
                      const_cast<uint8_t*>(input.rgb.data()));
    cv::Mat input_depth(int(input.intrinsics.height), int(input.intrinsics.width), CV_32F,
                        const_cast<float*>(input.depth.data()));
    cv::Mat input_colour, scaled_depth, rendered_colour;
    cv::resize(input_rgb, input_colour, size, 0, 0, cv::INTER_AREA);
    // Nearest keeps holes and depth edges as they are instead of averaging across them.
    cv::resize(input_depth, scaled_depth, size, 0, 0, cv::INTER_NEAREST);
    cv::Mat(size, CV_32FC3, const_cast<float*>(view.rgb.data())).convertTo(rendered_colour, CV_8UC3, 255.0);
    cv::Mat rendered_depth(size, CV_32F, const_cast<float*>(view.depth.data()));

    auto valid_depths = [](const cv::Mat& depth) {
      std::vector<float> values;
      for (auto it = depth.begin<float>(); it != depth.end<float>(); ++it)
        if (*it > 0) values.push_back(*it);
      return values;
    };
    std::vector<float> valid = valid_depths(scaled_depth);
    if (valid.empty()) valid = valid_depths(rendered_depth);
    float lowest = 0, highest = 1;
    if (!valid.empty()) {
      // Percentiles, so that a few stray depths do not wash out the map.
      std::sort(valid.begin(), valid.end());
      lowest = valid[valid.size() / 100];
      highest = std::max(valid[valid.size() - 1 - valid.size() / 100], lowest + 1e-3f);
    }
    auto colour_map = [&](const cv::Mat& depth) {
      cv::Mat scaled, mapped;
      depth.convertTo(scaled, CV_8U, 255.0 / (highest - lowest), -255.0 * lowest / (highest - lowest));
      cv::applyColorMap(scaled, mapped, cv::COLORMAP_TURBO);
      mapped.setTo(cv::Scalar::all(0), depth <= 0);
      return mapped;
    };
    cv::Mat top, bottom, grid;
    cv::hconcat(input_colour, rendered_colour, top);
    cv::cvtColor(top, top, cv::COLOR_RGB2BGR);
    cv::hconcat(colour_map(scaled_depth), colour_map(rendered_depth), bottom);
    cv::vconcat(top, bottom, grid);
    io::write_png_atomically(folder / ("view_" + std::to_string(keyframe.frame_index) + ".png"), grid);
    progress.show("views " + std::to_string(i + 1) + "/" + std::to_string(count));
  }
  progress.finish();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

struct ViewQuality {
  std::vector<uint32_t> frames;  // stream indices
  std::vector<eval::ViewErrors> errors;
  // The same frames with the input's depth guiding each pixel's samples as it guides mapping's
  // rays: the map as training sees it, against `errors`, what a camera without depth sees.
  // Empty unless output.guided_quality_views.
  std::vector<eval::ViewErrors> guided_errors;
  double seconds = 0;
};

// Rendering quality away from what the map keeps training on: `count` frames that were not
// keyframes, evenly spaced over the run, each rendered from the final map at its estimated pose
// and at the input resolution, against the input frame. A frame without valid input depth is
// left out.
ViewQuality measure_view_quality(slam::System& system, const io::Dataset& dataset,
                                 const std::vector<slam::TrajectoryPose>& poses, size_t count, bool guided) {
  const auto start = std::chrono::steady_clock::now();
  std::vector<size_t> candidates;  // positions in `poses`
  for (size_t position = 0; position < poses.size(); ++position)
    if (!poses[position].keyframe) candidates.push_back(position);
  const std::vector<size_t> chosen = evenly_spaced(count, candidates.size());
  ViewQuality quality;
  if (chosen.empty()) return quality;
  slam::ViewRenderer renderer(*system.map());
  ProgressLine progress;
  for (size_t i = 0; i < chosen.size(); ++i) {
    const size_t position = candidates[chosen[i]];
    const slam::TrajectoryPose& pose = poses[position];
    Frame input = dataset.frame(pose.index);
    if (system.options().align_depth_to_colour_time) {
      // The depth the run used was moved to the colour time; measured against the depth as
      // captured, a pose at the colour time would be charged for the offset between them. The
      // trajectory's poses on either side give the motion.
      const slam::TrajectoryPose& before = poses[position > 0 ? position - 1 : position];
      const slam::TrajectoryPose& after = poses[position + 1 < poses.size() ? position + 1 : position];
      input.depth = slam::depth_at_colour_time(input, before.pose, before.timestamp, after.pose, after.timestamp);
    }
    auto measured = [&](std::span<const float> guide) {
      const loss::ImageLevel view = renderer.render(pose.pose, input.intrinsics, guide);
      std::optional<eval::ViewErrors> errors = eval::view_errors(input.rgb, input.depth, view.rgb, view.depth);
      if (errors && (!std::isfinite(errors->colour_psnr_db) || (errors->depth_l1_m && !std::isfinite(*errors->depth_l1_m))))
        throw std::runtime_error("the rendering of frame " + std::to_string(pose.index) + " is not finite");
      return errors;
    };
    if (const std::optional<eval::ViewErrors> errors = measured({})) {
      quality.frames.push_back(pose.index);
      quality.errors.push_back(*errors);
      if (guided) quality.guided_errors.push_back(*measured(input.depth));
    }
    progress.show("view quality " + std::to_string(i + 1) + "/" + std::to_string(chosen.size()));
  }
  progress.finish();
  quality.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return quality;
}

// Means over the measured frames; the depth error over those where the rendering has depth.
struct ViewQualityMeans {
  double colour_psnr_db = 0, depth_missing_fraction = 0;
  std::optional<double> depth_l1_m;
};

std::optional<ViewQualityMeans> view_quality_means(const std::vector<eval::ViewErrors>& errors) {
  if (errors.empty()) return std::nullopt;
  ViewQualityMeans means;
  double depth_sum = 0;
  size_t depth_frames = 0;
  for (const eval::ViewErrors& e : errors) {
    means.colour_psnr_db += e.colour_psnr_db;
    means.depth_missing_fraction += e.depth_missing_fraction;
    if (e.depth_l1_m) {
      depth_sum += *e.depth_l1_m;
      ++depth_frames;
    }
  }
  means.colour_psnr_db /= double(errors.size());
  means.depth_missing_fraction /= double(errors.size());
  if (depth_frames) means.depth_l1_m = depth_sum / double(depth_frames);
  return means;
}

struct Totals {
  double tracking = 0, mapping = 0, wall = 0;
  double frame_read_wait = 0;  // seconds the run waited for a frame still being read from disk
  size_t frames = 0, keyframes = 0;
  std::vector<double> latencies;  // seconds from a frame handed to the system to its pose returned
  // mapping.final_global_steps: the steps run after the last frame, their time and the first
  // and last losses of the first and the last step.
  uint32_t final_steps = 0;
  double final_seconds = 0;
  std::optional<loss::LossValues> final_first_loss, final_last_loss;
};

// How the run was made, for metrics.json.
struct RunMode {
  bool asynchronous = false;
  std::string map;                 // localisation: the checkpoint folder
  bool first_pose_from_truth = false;  // localisation: the first frame placed at its ground truth
};

// A JSON string literal of `text`.
std::string json_string(const std::string& text) {
  std::string quoted = "\"";
  for (char c : text) {
    if (c == '"' || c == '\\') {
      quoted += '\\';
      quoted += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char escaped[8];
      std::snprintf(escaped, sizeof(escaped), "\\u%04x", c);
      quoted += escaped;
    } else {
      quoted += c;
    }
  }
  return quoted + "\"";
}

std::string json_number(const std::optional<double>& value) {
  if (!value) return "null";
  std::ostringstream text;
  text.precision(9);
  text << *value;
  return text.str();
}

std::string view_quality_json(const std::optional<ViewQuality>& quality) {
  if (!quality) return "null";
  std::ostringstream j;
  j << "{\"frames\": [";
  for (size_t i = 0; i < quality->frames.size(); ++i) j << (i ? ", " : "") << quality->frames[i];
  j << "]";
  if (const std::optional<ViewQualityMeans> means = view_quality_means(quality->errors)) {
    const std::optional<ViewQualityMeans> guided = view_quality_means(quality->guided_errors);
    j << ", \"colour_psnr_db\": " << json_number(means->colour_psnr_db)
      << ", \"depth_l1_m\": " << json_number(means->depth_l1_m)
      << ", \"depth_missing_fraction\": " << json_number(means->depth_missing_fraction);
    if (guided)
      j << ", \"guided_colour_psnr_db\": " << json_number(guided->colour_psnr_db)
        << ", \"guided_depth_l1_m\": " << json_number(guided->depth_l1_m);
    j << ", \"per_frame\": [";
    for (size_t i = 0; i < quality->errors.size(); ++i) {
      const eval::ViewErrors& e = quality->errors[i];
      j << (i ? ",\n    " : "\n    ") << "{\"frame\": " << quality->frames[i]
        << ", \"colour_psnr_db\": " << json_number(e.colour_psnr_db) << ", \"depth_l1_m\": " << json_number(e.depth_l1_m)
        << ", \"depth_missing_fraction\": " << json_number(e.depth_missing_fraction);
      if (guided) {
        const eval::ViewErrors& g = quality->guided_errors[i];
        j << ", \"guided_colour_psnr_db\": " << json_number(g.colour_psnr_db)
          << ", \"guided_depth_l1_m\": " << json_number(g.depth_l1_m);
      }
      j << ", \"pixels\": " << e.pixels << "}";
    }
    j << "], \"seconds\": " << json_number(quality->seconds);
  }
  j << "}";
  return j.str();
}

// Per phase (gpu::Recorder::section_profiles), kernels by descending device time, with the
// phase's device time per frame; null when output.kernel_profile is off.
std::string kernel_profile_json(const slam::System& system, size_t frames) {
  if (!system.kernel_profiles_enabled()) return "null";
  std::ostringstream j;
  j.precision(6);
  j << "{\"frames\": " << frames << ", \"phases\": [";
  bool first_section = true;
  for (gpu::Recorder::SectionProfile section : system.kernel_profiles()) {
    std::sort(section.kernels.begin(), section.kernels.end(), [](const auto& a, const auto& b) { return a.ms > b.ms; });
    double total = 0;
    for (const auto& k : section.kernels) total += k.ms;
    j << (first_section ? "\n    " : ",\n    ") << "{\"phase\": " << json_string(section.section.empty() ? "other" : section.section)
      << ", \"submissions\": " << section.submissions << ", \"device_ms\": " << total
      << ", \"device_ms_per_frame\": " << total / double(std::max<size_t>(1, frames))
      << ", \"untimed_commands\": " << section.untimed_commands << ", \"kernels\": [";
    for (size_t i = 0; i < section.kernels.size(); ++i)
      j << (i ? ", " : "") << "{\"kernel\": " << json_string(section.kernels[i].kernel) << ", \"ms\": " << section.kernels[i].ms
        << ", \"dispatches\": " << section.kernels[i].dispatches << "}";
    j << "]}";
    first_section = false;
  }
  j << "]}";
  return j.str();
}

std::string latency_json(const std::vector<double>& per_frame) {
  if (per_frame.empty()) return "null";
  std::vector<double> latencies = per_frame;
  std::sort(latencies.begin(), latencies.end());
  double sum = 0;
  for (double l : latencies) sum += l;
  const size_t n = latencies.size();
  const double median = n % 2 ? latencies[n / 2] : 0.5 * (latencies[n / 2 - 1] + latencies[n / 2]);
  std::ostringstream j;
  j.precision(9);
  j << "{\"mean\": " << sum / double(n) << ", \"median\": " << median << ", \"max\": " << latencies.back()
    << ", \"frames\": " << n << ", \"per_frame\": [";
  for (size_t i = 0; i < per_frame.size(); ++i) j << (i ? ", " : "") << per_frame[i];
  j << "]}";
  return j.str();
}

std::string metrics_json(const Totals& totals, const RunMode& mode, const std::optional<eval::AteResult>& ate,
                         const slam::System& system, const gpu::Context& context, bool interrupted,
                         const std::string& error, size_t mesh_faces, const std::optional<ViewQuality>& view_quality) {
  std::ostringstream j;
  j.precision(9);
  j << "{\n";
  j << "  \"mode\": " << (mode.map.empty() ? "\"slam\"" : "\"localisation\"") << ",\n";
  if (!mode.map.empty())
    j << "  \"map\": " << json_string(mode.map) << ",\n  \"first_pose\": \""
      << (mode.first_pose_from_truth ? "ground truth" : "identity") << "\",\n";
  else
    j << "  \"mapping\": \"" << (mode.asynchronous ? "asynchronous" : "sequential") << "\",\n";
  j << "  \"poses\": \"" << slam::to_string(system.options().poses) << "\",\n";
  if (ate) {
    const auto& t = ate->translation;
    j << "  \"ate\": {\"rmse_m\": " << t.rmse << ", \"mean_m\": " << t.mean << ", \"median_m\": " << t.median
      << ", \"max_m\": " << t.max << ", \"poses\": " << t.count << "},\n";
  } else {
    j << "  \"ate\": null,\n";
  }
  const double frames = std::max<double>(1.0, double(totals.frames));
  j << "  \"frames\": " << totals.frames << ",\n  \"keyframes\": " << totals.keyframes << ",\n";
  j << "  \"interrupted\": " << (interrupted ? "true" : "false") << ",\n";
  j << "  \"error\": " << (error.empty() ? "null" : json_string(error)) << ",\n";
  j << "  \"timings\": {\"wall_s\": " << totals.wall << ", \"tracking_s\": " << totals.tracking
    << ", \"mapping_s\": " << totals.mapping << ", \"tracking_per_frame_s\": " << totals.tracking / frames
    << ", \"mapping_per_frame_s\": " << totals.mapping / frames << ", \"frame_read_wait_s\": " << totals.frame_read_wait
    << ", \"fps\": " << totals.frames / std::max(1e-9, totals.wall)
    << "},\n";
  j << "  \"final_global_ba\": {\"steps\": " << totals.final_steps << ", \"seconds\": " << totals.final_seconds;
  auto loss_json = [](const std::optional<loss::LossValues>& l) {
    if (!l) return std::string("null");
    std::ostringstream o;
    o << "{\"rgb\": " << l->rgb << ", \"depth\": " << l->depth << ", \"kl\": " << l->kl << "}";
    return o.str();
  };
  j << ", \"first_loss\": " << loss_json(totals.final_first_loss) << ", \"last_loss\": " << loss_json(totals.final_last_loss)
    << "},\n";
  // Frame in to pose out: the whole of process() when sequential, tracking (and any wait for the
  // mapping phase in flight or for room in the queue) when asynchronous.
  j << "  \"latency_s\": " << latency_json(totals.latencies) << ",\n";
  j << "  \"peak_device_memory_bytes\": " << context.peak_allocated_bytes() << ",\n";
  size_t parameters = 0;
  if (system.map())
    for (field::ParameterGroup g : field::kFieldGroups) parameters += system.map()->store().count(g);
  j << "  \"parameter_count\": " << parameters << ",\n";
  // Lost frames (slam::TrackingState::lost): too little depth, or a loss tracking made worse.
  j << "  \"tracking_lost\": {\"count\": " << system.lost_frames().size() << ", \"frames\": [";
  for (size_t i = 0; i < system.lost_frames().size(); ++i) j << (i ? ", " : "") << system.lost_frames()[i];
  j << "]},\n";
  j << "  \"keyframe_device_bytes\": " << (system.map() ? system.map()->keyframe_bytes() : 0) << ",\n";
  j << "  \"mesh_faces\": " << mesh_faces << ",\n";
  j << "  \"view_quality\": " << view_quality_json(view_quality) << ",\n";
  j << "  \"kernel_profile\": " << kernel_profile_json(system, totals.frames) << "\n}\n";
  return j.str();
}

void run(const GlobalOptions& global, const RunArguments& args) {
  io::Config config = args.config.empty() ? io::Config::parse(io::kSyntheticDemoConfig, "built-in demo") : io::Config::load(args.config);
  for (const std::string& setting : args.settings) {
    const size_t eq = setting.find('=');
    if (eq == std::string::npos) throw std::invalid_argument("--set expects KEY=VALUE, got '" + setting + "'");
    config.set(setting.substr(0, eq), setting.substr(eq + 1), "--set");
  }
  if (!args.data.empty()) config.set("dataset.path", "\"" + args.data + "\"", "--data");
  if (args.max_frames > 0) config.set("dataset.max_frames", std::to_string(args.max_frames), "--max-frames");

  io::ConfigReader reader(config);
  io::DatasetOptions dataset_options;
  dataset_options.read(reader);
  slam::SlamOptions options;
  io::read_slam_options(reader, options);
  OutputOptions output;
  reader.read("output.mesh_voxel_size", output.mesh_voxel_size, io::Range::positive());
  reader.read("output.checkpoint", output.checkpoint);
  reader.read("output.views", output.views, io::Range{0, 100000});
  reader.read("output.view_width", output.view_width, io::Range{1, 16384});
  reader.read("output.quality_views", output.quality_views, io::Range{0, 100000});
  reader.read("output.guided_quality_views", output.guided_quality_views);
  reader.read("output.kernel_profile", output.kernel_profile);
  reader.reject_unknown_keys();

  // Nothing is written before the configuration, the dataset and the map have been checked.
  const std::unique_ptr<io::Dataset> dataset = io::open_dataset(dataset_options);
  if (options.poses == slam::PoseSource::ground_truth && !dataset->ground_truth())
    throw std::invalid_argument("poses: ground_truth needs a ground-truth trajectory, and the dataset " +
                                (dataset_options.path.empty() ? std::string("given") : dataset_options.path.string()) +
                                " has none (use poses: tracked)");
  gpu::Context context(global.context_options());
  slam::System system(context, options);
  system.set_kernel_profiling(output.kernel_profile);
  RunMode mode;
  mode.asynchronous = options.mapping.asynchronous;
  if (!args.map.empty()) {
    system.load_map(io::load_checkpoint(context, args.map, options).map);
    mode.map = args.map;
  }
  const fs::path out = args.out;
  prepare_output_folder(out, args.overwrite);
  config.write_resolved(out / "config.yaml");
  if (const std::optional<Mesh> truth_mesh = dataset->ground_truth_mesh())
    io::write_ply(out / "ground_truth_mesh.ply", *truth_mesh);
  const std::optional<io::Trajectory> truth = dataset->ground_truth();
  if (truth) io::write_tum_trajectory(out / "groundtruth.txt", *truth);
  // The intrinsics of the frames as tracked (after cropping and undistortion), for `slaim eval mesh --camera`.
  io::write_camera_file(out / "camera.yaml", io::CameraFile{dataset->intrinsics(), 5000});

  InterruptHandler interrupt;
  Totals totals;
  const auto start = std::chrono::steady_clock::now();
  const size_t n = dataset->size();
  std::optional<eval::AteResult> ate;
  // The trajectory as of the last frame whose numbers were all finite.
  std::vector<slam::TrajectoryPose> poses;
  std::string error;
  bool map_broken = false;
  ProgressLine progress;
  std::vector<slam::FrameResult> results;
  // Whether a frame's tracking or mapping produced non-finite numbers (then `error` says so).
  auto diverged = [&](const slam::FrameResult& result) {
    const char* phase = non_finite_phase(result);
    if (!phase) return false;
    error = "frame " + std::to_string(result.index) + ": " + phase +
            " produced a non-finite loss, pose or map parameter: the optimisation diverged (a learning rate too high? "
            "tracking.rotation_learning_rate, tracking.translation_learning_rate, mapping.network_learning_rate)";
    map_broken = true;
    return true;
  };
  // Frames whose asynchronous mapping ended: their mapping time and their complete line of
  // frames.csv, unless one diverged.
  auto count_mapped = [&](const std::vector<slam::FrameResult>& mapped) {
    for (const slam::FrameResult& r : mapped) {
      if (diverged(r)) return false;
      totals.mapping += r.mapping_seconds;
      if (r.index < results.size()) results[r.index] = r;
    }
    return true;
  };
  io::FrameReader frame_reader(*dataset);
  for (size_t i = 0; i < n && !interrupt.interrupted(); ++i) {
    slam::FrameResult result;
    std::vector<slam::FrameResult> mapped;
    try {
      Frame frame = frame_reader.next();
      totals.frame_read_wait = frame_reader.waited_seconds();
      if (i == 0) mode.first_pose_from_truth = frame.ground_truth.has_value();
      const auto handed = std::chrono::steady_clock::now();
      result = mode.asynchronous ? system.track(frame) : system.process(frame);
      totals.latencies.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - handed).count());
      mapped = system.take_mapped_results();
    } catch (const std::exception& e) {
      error = "frame " + std::to_string(i) + ": " + e.what();
      break;
    }
    if (diverged(result) || !count_mapped(mapped)) break;
    totals.tracking += result.tracking_seconds;
    totals.mapping += result.mapping_seconds;
    ++totals.frames;
    totals.keyframes += result.keyframe ? 1 : 0;
    totals.wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::vector<slam::TrajectoryPose> current = system.trajectory();
    if (!trajectory_is_finite(current)) {
      error = "frame " + std::to_string(i) + ": bundle adjustment moved a keyframe to a non-finite pose: the optimisation "
              "diverged (a learning rate too high? mapping.rotation_learning_rate, mapping.translation_learning_rate)";
      map_broken = true;
      break;
    }
    poses = std::move(current);
    results.push_back(result);
    // A localisation has no keyframes: its trajectory is kept after every frame.
    if (result.keyframe || system.localising() || i + 1 == n) {
      io::write_tum_trajectory(out / "trajectory.txt", to_trajectory(poses));
      write_keyframes(out / "keyframes.txt", poses);
      write_frame_log(out / "frames.csv", results);
      ate = running_ate(to_trajectory(poses), truth);
    }
    const double fps = totals.frames / std::max(1e-9, totals.wall);
    char line[256];
    int length = std::snprintf(line, sizeof(line), "frame %zu/%zu  %.2f fps  ETA %s", i + 1, n, fps,
                               format_duration((n - i - 1) / fps).c_str());
    if (ate) length += std::snprintf(line + length, sizeof(line) - length, "  ATE %.2f cm", ate->translation.rmse * 100);
    if (!system.lost_frames().empty())
      length += std::snprintf(line + length, sizeof(line) - length, "  lost %zu", system.lost_frames().size());
    if (result.state == slam::TrackingState::lost)
      std::snprintf(line + length, sizeof(line) - length, "  tracking lost (%s)", slam::to_string(result.lost_reason));
    progress.show(line);
  }
  progress.finish();
  if (mode.asynchronous) {
    // The frames still queued are mapped before anything reads the map.
    try {
      system.wait_until_mapped();
    } catch (const std::exception& e) {
      if (error.empty()) error = e.what();
    }
    if (count_mapped(system.take_mapped_results()) && !map_broken) {
      std::vector<slam::TrajectoryPose> current = system.trajectory();
      if (trajectory_is_finite(current))
        poses = std::move(current);
      else if (error.empty()) {
        error = "bundle adjustment moved a keyframe to a non-finite pose: the optimisation diverged (a learning rate "
                "too high? mapping.rotation_learning_rate, mapping.translation_learning_rate)";
        map_broken = true;
      }
    }
  }
  if (error.empty() && !interrupt.interrupted() && system.map() && !system.localising()) {
    const uint32_t steps = options.mapping.final_global_steps;
    const auto refine_start = std::chrono::steady_clock::now();
    for (uint32_t k = 0; k < steps && !interrupt.interrupted(); ++k) {
      slam::PhaseLosses losses;
      try {
        losses = system.refine_map();
      } catch (const std::exception& e) {
        error = "final global BA step " + std::to_string(k + 1) + ": " + e.what();
        break;
      }
      if (!phase_is_finite(losses)) {
        error = "final global BA step " + std::to_string(k + 1) + " of mapping.final_global_steps produced a non-finite "
                "loss or map parameter: the optimisation diverged (a learning rate too high? mapping.network_learning_rate)";
        map_broken = true;
        break;
      }
      std::vector<slam::TrajectoryPose> current = system.trajectory();
      if (!trajectory_is_finite(current)) {
        error = "final global BA step " + std::to_string(k + 1) + " moved a keyframe to a non-finite pose: the "
                "optimisation diverged (a learning rate too high? mapping.rotation_learning_rate, "
                "mapping.translation_learning_rate)";
        map_broken = true;
        break;
      }
      poses = std::move(current);
      if (k == 0) totals.final_first_loss = losses.first;
      totals.final_last_loss = losses.last;
      totals.final_steps = k + 1;
      totals.final_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - refine_start).count();
      progress.show("final global BA " + std::to_string(k + 1) + "/" + std::to_string(steps) + "  loss " +
                    std::to_string(losses.last.total()));
    }
    progress.finish();
  }
  if (!error.empty()) {
    std::fprintf(stderr,
                 "stopped by an error (named once the outputs are written): writing what was computed for %zu "
                 "frames%s\n",
                 totals.frames, map_broken ? " (the map is not finite: no checkpoint, mesh, views or view quality)" : "");
  } else if (interrupt.interrupted()) {
    std::fprintf(stderr, "interrupted: writing what was computed for %zu frames (Ctrl-C again aborts)\n", totals.frames);
  }

  io::write_tum_trajectory(out / "trajectory.txt", to_trajectory(poses));
  write_keyframes(out / "keyframes.txt", poses);
  write_frame_log(out / "frames.csv", results);
  ate = running_ate(to_trajectory(poses), truth);
  size_t faces = 0;
  std::optional<ViewQuality> view_quality;
  auto write_metrics = [&] {
    io::write_file_atomically(out / "metrics.json", metrics_json(totals, mode, ate, system, context,
                                                                 interrupt.interrupted(), error, faces, view_quality));
  };
  // Written before the slower outputs, so that a failure or an abort among them keeps it.
  write_metrics();
  if (system.map() && !map_broken) {
    // One output failing (out of memory, a full disk) leaves the others to be written.
    auto attempt = [&](const char* what, const std::function<void()>& write) {
      try {
        write();
      } catch (const std::exception& e) {
        const std::string message = std::string("writing ") + what + ": " + e.what();
        std::fprintf(stderr, "slaim: error: %s\n", message.c_str());
        if (error.empty()) error = message;
      }
    };
    // Localisation leaves the map as it was loaded: its checkpoint, mesh and keyframe views are the first run's.
    const bool new_map = !system.localising();
    if (output.checkpoint && new_map)
      attempt("the checkpoint", [&] { io::save_checkpoint(out / "checkpoint", system, config); });
    attempt("trajectory.png", [&] {
      eval::TrajectoryPlotOptions plot;
      plot.keyframes = keyframe_indices(poses);
      plot.title = "slaim: " + dataset->name() + ", " + std::to_string(poses.size()) + " frames (top-down)";
      eval::plot_trajectory_top_down(to_trajectory(poses), truth, out / "trajectory.png", plot);
    });
    if (new_map) attempt("mesh.ply", [&] {
      ProgressLine progress;
      const Mesh mesh = extract_mesh(*system.map(), system.intrinsics(), output.mesh_voxel_size, progress);
      faces = mesh.faces.size();
      if (!mesh.empty()) io::write_ply(out / "mesh.ply", mesh);
    });
    if (new_map) attempt("views", [&] {
      if (const size_t views = std::min<size_t>(output.views, system.map()->keyframes().size()))
        std::fprintf(stderr, "%zu views in %.2f s\n", views, write_views(system, *dataset, output, out / "views"));
    });
    if (output.quality_views > 0)
      attempt("the view quality", [&] {
        view_quality = measure_view_quality(system, *dataset, poses, output.quality_views, output.guided_quality_views);
        std::fprintf(stderr, "view quality of %zu frames in %.2f s\n", view_quality->frames.size(),
                     view_quality->seconds);
      });
    write_metrics();
  }
  std::printf("%zu frames (%zu keyframes) in %.1f s (%.2f fps; tracking %.3f s, mapping %.3f s per frame)", totals.frames,
              totals.keyframes, totals.wall, totals.frames / std::max(1e-9, totals.wall),
              totals.tracking / std::max<size_t>(1, totals.frames), totals.mapping / std::max<size_t>(1, totals.frames));
  if (totals.final_steps > 0)
    std::printf("; then %u final global BA steps in %.1f s", totals.final_steps, totals.final_seconds);
  if (ate && options.poses == slam::PoseSource::ground_truth)
    std::printf("; poses from the ground truth (ATE RMSE %.2f cm)", ate->translation.rmse * 100);
  else if (ate)
    std::printf("; ATE RMSE %.2f cm", ate->translation.rmse * 100);
  if (const std::optional<ViewQualityMeans> means = view_quality ? view_quality_means(view_quality->errors) : std::nullopt) {
    std::printf("; non-keyframe views: PSNR %.2f dB", means->colour_psnr_db);
    if (means->depth_l1_m) std::printf(", depth L1 %.2f cm", *means->depth_l1_m * 100);
    std::printf(", %.1f%% depth missing", means->depth_missing_fraction * 100);
    if (const std::optional<ViewQualityMeans> guided = view_quality_means(view_quality->guided_errors)) {
      std::printf(" (guided by the input's depth: %.2f dB", guided->colour_psnr_db);
      if (guided->depth_l1_m) std::printf(", %.2f cm", *guided->depth_l1_m * 100);
      std::printf(")");
    }
  }
  std::printf("; outputs in %s\n", out.string().c_str());
  if (!error.empty()) throw std::runtime_error(error + " (what was computed before it is in " + out.string() + ")");
  if (interrupt.interrupted()) throw Interrupted("interrupted after " + std::to_string(totals.frames) + " frames");
}

}  // namespace

void add_run_command(CLI::App& app, const GlobalOptions& global) {
  CLI::App* command = app.add_subcommand("run", "run SLAM over a dataset (no arguments: the built-in synthetic room)");
  auto args = std::make_shared<RunArguments>();
  command->add_option("config", args->config, "YAML config (configs/...); none: the built-in synthetic demo");
  command->add_option("--data", args->data, "dataset folder, replacing dataset.path");
  command->add_option("--out", args->out, "output folder")->capture_default_str();
  command->add_option("--set", args->settings, "override a config key, KEY=VALUE (repeatable)");
  command->add_option("--max-frames", args->max_frames, "process at most this many frames");
  command->add_option("--map", args->map,
                      "localisation: track every frame against this checkpoint (RUN_DIR/checkpoint), the map frozen");
  command->add_flag("--overwrite", args->overwrite, "replace the files of an earlier run in a non-empty --out folder");
  command->callback([&global, args] { run(global, *args); });
}

}  // namespace slaim::app
