// slaim_viewer: an application that owns its Vulkan instance and device (and, with a display, a
// window and swapchain), adopts them into slaim, streams a sequence through slam::System frame
// by frame, and shows each frame: the input beside the map rendered from the tracked pose,
// with the trajectory so far. slaim's view rendering is recorded into the application's command
// buffers and joined to the presentation through its semaphores. Without a display (or with
// --headless) the same pictures go to PNG files.
#include <CLI/CLI.hpp>

#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "application_vulkan.hpp"
#include "picture.hpp"
#include "slaim/eval/ate.hpp"
#include "slaim/eval/trajectory_plot.hpp"
#include "slaim/eval/view_metrics.hpp"
#include "slaim/gpu/context.hpp"
#include "slaim/gpu/recorder.hpp"
#include "slaim/io/config.hpp"
#include "slaim/io/dataset.hpp"
#include "slaim/io/file.hpp"
#include "slaim/io/png.hpp"
#include "slaim/io/slam_options.hpp"
#include "slaim/io/synthetic.hpp"
#include "slaim/slam/system.hpp"
#include "slaim/slam/view_renderer.hpp"

namespace slaim::viewer {
namespace {

namespace fs = std::filesystem;

std::atomic<bool> g_interrupted{false};
extern "C" void on_interrupt(int) { g_interrupted = true; }

struct Arguments {
  std::string config, data, png_dir;
  std::vector<std::string> settings;
  uint32_t max_frames = 0;
  bool headless = false, validate = false;
  std::optional<double> max_ate_cm;
  double view_scale = 1.0;
  int panel_height = 240;
  double hold_seconds = -1;
};

// Depth as a depth camera gives it: uint16, 5000 units per metre (TUM's and many sensors'
// scale), 0 where there is none or it is out of range.
constexpr float kDepthUnitsPerMetre = 5000.0f;

// The one place a frame enters slaim: the loader's frame goes to the device as a camera's would
// (RGBA8 colour, uint16 depth, uploaded by the application, which signals a semaphore), and
// slaim tracks and maps it from there.
slam::FrameResult track_and_map(slam::System& system, ApplicationVulkan& application, const Frame& frame) {
  const size_t pixels = size_t(frame.intrinsics.width) * frame.intrinsics.height;
  std::vector<uint8_t> rgba(pixels * 4, 255);
  std::vector<uint16_t> depth(pixels, 0);
  for (size_t i = 0; i < pixels; ++i) {
    for (int c = 0; c < 3; ++c) rgba[4 * i + c] = frame.rgb[3 * i + c];
    const float units = frame.depth[i] * kDepthUnitsPerMetre;
    if (units > 0 && units < 65535.5f) depth[i] = static_cast<uint16_t>(std::lround(units));
  }
  const ApplicationVulkan::CameraFrame camera = application.upload_camera_frame(rgba, depth);
  slam::DeviceFrame device_frame;
  device_frame.index = frame.index;
  device_frame.timestamp = frame.timestamp;
  device_frame.intrinsics = frame.intrinsics;
  device_frame.colour = camera.colour;
  device_frame.colour_layout = loss::ColourLayout::rgba8;
  device_frame.depth = camera.depth;
  device_frame.depth_layout = loss::DepthLayout::uint16;
  device_frame.depth_scale = 1.0f / kDepthUnitsPerMetre;
  device_frame.ready = {{camera.uploaded, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT}};
  device_frame.ground_truth = frame.ground_truth;
  device_frame.name = frame.rgb_path.empty() ? "frame " + std::to_string(frame.index) : frame.rgb_path;
  return system.process(device_frame);
}

io::Trajectory trajectory_of(const std::vector<slam::TrajectoryPose>& poses, std::vector<size_t>* keyframes) {
  io::Trajectory trajectory;
  for (size_t i = 0; i < poses.size(); ++i) {
    trajectory.push_back({poses[i].timestamp, poses[i].pose});
    if (poses[i].keyframe && keyframes) keyframes->push_back(i);
  }
  return trajectory;
}

std::optional<eval::AteResult> ate_of(const io::Trajectory& estimate, const std::optional<io::Trajectory>& truth) {
  if (!truth || estimate.size() < 3) return std::nullopt;
  try {
    return eval::absolute_trajectory_error(estimate, *truth);
  } catch (const std::exception&) {
    return std::nullopt;  // too few poses paired in time yet
  }
}

bool has_display() {
  const char* x11 = std::getenv("DISPLAY");
  const char* wayland = std::getenv("WAYLAND_DISPLAY");
  return (x11 && *x11) || (wayland && *wayland);
}

int run(const Arguments& args) {
  io::Config config = args.config.empty() ? io::Config::parse(io::kSyntheticDemoConfig, "built-in demo")
                                          : io::Config::load(args.config);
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
  reader.accept_subtree("output");  // the outputs of `slaim run`; the viewer writes none of them
  reader.reject_unknown_keys();
  const std::unique_ptr<io::Dataset> dataset = io::open_dataset(dataset_options);
  const std::optional<io::Trajectory> truth = dataset->ground_truth();

  const Intrinsics input = dataset->intrinsics();
  const Intrinsics view_camera = slam::scale_intrinsics(input, args.view_scale);
  const PictureLayout layout = PictureLayout::for_input(input, args.panel_height);
  const bool window = !args.headless && has_display();
  if (!args.png_dir.empty()) fs::create_directories(args.png_dir);

  ValidationLog log;
  std::optional<eval::AteResult> ate;
  size_t frames = 0;
  uint64_t view_batches = 0;
  std::string error;
  {
    std::optional<WindowOptions> window_options;
    if (window) window_options = WindowOptions{layout.width(), layout.height(), "slaim viewer"};
    ApplicationVulkan application(args.validate, log, window_options);
    gpu::Context context(application.adopted());
    std::fprintf(stderr, "slaim_viewer: %s on %s, %s; %zu frames of %s, %ux%u, the map rendered at %ux%u\n",
                 window ? "a window" : "headless", application.device_name().c_str(),
                 args.validate ? "validation on" : "validation off", dataset->size(), dataset->name().c_str(),
                 input.width, input.height, view_camera.width, view_camera.height);
    slam::System system(context, options);
    std::unique_ptr<slam::ViewRenderer> views;
    gpu::Recorder view_recorder(context);  // records slaim's view batches into the application's command buffer
    auto submit_batch = [&](const std::function<void(gpu::Recorder&)>& record, bool last) {
      application.submit_slaim_batch(view_recorder, record, last);
    };
    std::vector<slam::TrajectoryPose> poses;
    cv::Mat picture;
    const auto start = std::chrono::steady_clock::now();
    io::FrameReader reader(*dataset);
    for (size_t i = 0; i < dataset->size() && !g_interrupted; ++i) {
      const Frame frame = reader.next();
      const slam::FrameResult result = track_and_map(system, application, frame);
      if (!result.pose.matrix().allFinite()) {
        error = "frame " + std::to_string(i) + ": the tracked pose is not finite (the optimisation diverged)";
        break;
      }
      if (!views) views = std::make_unique<slam::ViewRenderer>(*system.map());
      const loss::ImageLevel view = views->render(result.pose, view_camera, submit_batch);
      poses = system.trajectory();
      ++frames;

      std::vector<size_t> keyframes;
      const io::Trajectory estimate = trajectory_of(poses, &keyframes);
      std::optional<io::Trajectory> truth_so_far;
      if (truth) {
        truth_so_far.emplace();
        for (const io::StampedPose& pose : *truth)
          if (pose.timestamp <= frame.timestamp + dataset_options.association_tolerance) truth_so_far->push_back(pose);
      }
      ate = ate_of(estimate, truth);
      eval::TrajectoryPlotOptions plot;
      plot.width = layout.trajectory_width;
      plot.height = layout.panel_height;
      plot.keyframes = keyframes;
      plot.title = "frame " + std::to_string(i + 1) + "/" + std::to_string(dataset->size()) + ": input | map";
      picture = compose_picture(layout, frame, view, eval::draw_trajectory_top_down(estimate, truth_so_far, plot).image);
      if (!args.png_dir.empty()) {
        char name[32];
        std::snprintf(name, sizeof(name), "frame_%04zu.png", i);
        io::write_png_atomically(fs::path(args.png_dir) / name, picture);
      }
      if (window) {
        cv::Mat bgra;
        cv::cvtColor(picture, bgra, cv::COLOR_BGR2BGRA);
        application.present(bgra);
        if (!application.poll_window()) {
          std::fprintf(stderr, "slaim_viewer: the window was closed after frame %zu\n", i + 1);
          break;
        }
      }
      const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      std::fprintf(stderr, "frame %zu/%zu  %.2f fps", i + 1, dataset->size(), frames / std::max(1e-9, seconds));
      if (ate) std::fprintf(stderr, "  ATE %.2f cm", ate->translation.rmse * 100);
      if (view.width == frame.intrinsics.width && view.height == frame.intrinsics.height)
        if (const auto errors = eval::view_errors(frame.rgb, frame.depth, view.rgb, view.depth))
          std::fprintf(stderr, "  view PSNR %.2f dB", errors->colour_psnr_db);
      if (result.state == slam::TrackingState::lost) std::fprintf(stderr, "  tracking lost (%s)", slam::to_string(result.lost_reason));
      std::fprintf(stderr, "\n");
    }
    if (window && !picture.empty() && error.empty()) {
      // The last frame stays on screen until the window is closed or --hold runs out; shown
      // again now and then, so that a window uncovered in the meantime gets it back.
      std::fprintf(stderr, "slaim_viewer: holding the last frame%s\n",
                   args.hold_seconds >= 0 ? "" : " until the window is closed");
      cv::Mat bgra;
      cv::cvtColor(picture, bgra, cv::COLOR_BGR2BGRA);
      const auto hold_start = std::chrono::steady_clock::now();
      auto held = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - hold_start).count(); };
      while (!g_interrupted && application.poll_window() && (args.hold_seconds < 0 || held() < args.hold_seconds)) {
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        application.present(bgra);
      }
    }
    view_batches = application.slaim_batches();
  }  // slaim's objects, then the application's device and instance: the layer reports on their destruction too

  if (!error.empty()) {
    std::fprintf(stderr, "slaim_viewer: error: %s\n", error.c_str());
    return 1;
  }
  std::printf("%zu frames", frames);
  if (ate) std::printf("; ATE RMSE %.2f cm over %zu poses", ate->translation.rmse * 100, ate->translation.count);
  std::printf("; %llu view batches in the application's command buffers", static_cast<unsigned long long>(view_batches));
  if (args.validate) std::printf("; %llu validation messages", static_cast<unsigned long long>(log.messages.load()));
  std::printf("\n");
  if (args.validate && log.messages > 0) {
    std::fprintf(stderr, "slaim_viewer: error: the validation layer reported %llu messages (see above)\n",
                 static_cast<unsigned long long>(log.messages.load()));
    return 1;
  }
  if (args.max_ate_cm) {
    if (!ate) {
      std::fprintf(stderr, "slaim_viewer: error: --max-ate-cm needs a dataset with ground truth and at least 3 frames\n");
      return 1;
    }
    if (!(ate->translation.rmse * 100 <= *args.max_ate_cm)) {
      std::fprintf(stderr, "slaim_viewer: error: ATE RMSE %.2f cm is above --max-ate-cm %.2f\n",
                   ate->translation.rmse * 100, *args.max_ate_cm);
      return 1;
    }
  }
  if (g_interrupted) {
    std::fprintf(stderr, "slaim_viewer: interrupted after %zu frames\n", frames);
    return 130;
  }
  return 0;
}

}  // namespace
}  // namespace slaim::viewer

int main(int argc, char** argv) {
  using slaim::viewer::Arguments;
  CLI::App app{"slaim_viewer: SLAM on a sequence, each frame shown as input | map from the tracked pose | trajectory"};
  Arguments args;
  app.add_option("config", args.config, "YAML config as for `slaim run`; none: the built-in synthetic room");
  app.add_option("--data", args.data, "dataset folder, replacing dataset.path");
  app.add_option("--set", args.settings, "override a config key, KEY=VALUE (repeatable)");
  app.add_option("--max-frames", args.max_frames, "process at most this many frames");
  app.add_option("--png-dir", args.png_dir, "also write each frame's picture as DIR/frame_NNNN.png");
  app.add_flag("--headless", args.headless, "no window even where a display exists (also without DISPLAY/WAYLAND_DISPLAY)");
  app.add_flag("--validate", args.validate, "Khronos validation layer on; any message makes the exit status 1");
  app.add_option("--max-ate-cm", args.max_ate_cm, "exit with status 1 when the final ATE RMSE is above this")
      ->check(CLI::PositiveNumber);
  app.add_option("--view-scale", args.view_scale, "the map is rendered at this fraction of the input's size")
      ->check(CLI::Range(0.01, 1.0))
      ->capture_default_str();
  app.add_option("--panel-height", args.panel_height, "pixels; the trajectory's axes need at least 240")
      ->check(CLI::Range(240, 4096))
      ->capture_default_str();
  app.add_option("--hold", args.hold_seconds, "seconds the window keeps the last frame (default: until closed)")
      ->check(CLI::NonNegativeNumber);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  std::signal(SIGINT, slaim::viewer::on_interrupt);
  try {
    return slaim::viewer::run(args);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "slaim_viewer: error: %s\n", slaim::io::one_line(e.what()).c_str());
    return 1;
  }
}
