// `slaim eval basin CONFIG [--data DIR] [--out FILE]`: the basin of convergence of tracking.
// A map is fitted to a few keyframes from their ground-truth poses, then held-out frames are
// tracked from their ground-truth poses perturbed by exact offsets, once per coarse-to-fine
// mode, and the share of starts that come back to the truth is tabulated.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <memory>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.hpp"
#include "progress.hpp"
#include "slaim/io/config.hpp"
#include "slaim/io/dataset.hpp"
#include "slaim/io/file.hpp"
#include "slaim/io/slam_options.hpp"
#include "slaim/loss/device_pyramid.hpp"
#include "slaim/loss/pyramid.hpp"
#include "slaim/slam/map.hpp"
#include "slaim/slam/mapper.hpp"
#include "slaim/slam/tracker.hpp"

namespace slaim::app {
namespace {

namespace fs = std::filesystem;

// A tracked pose converges when it is this close to the ground truth.
constexpr double kConvergedMetres = 0.01;
constexpr double kConvergedDegrees = 1.0;

struct Magnitude {
  double metres = 0, degrees = 0;
};

struct BasinArguments {
  std::string config, data, out = "basin.md";
  std::vector<std::string> settings;
  std::vector<uint32_t> keyframes{0, 10, 20, 30, 40};
  std::vector<uint32_t> held_out{15, 25};
  std::string magnitudes = "2:2,5:5,10:8";
  std::string modes = "pyramid,max_grid,none";
  uint32_t perturbations = 20;
  uint32_t fit_steps = 10;
  std::string fit_mode;  // empty: each mode's map fitted with that mode; else one fit in this mode
  std::string scan;  // CSV of the loss along lines of pose offsets per schedule stage; empty: none
};

std::vector<std::string> split(const std::string& text, char separator) {
  std::vector<std::string> parts;
  std::stringstream in(text);
  for (std::string part; std::getline(in, part, separator);) parts.push_back(part);
  return parts;
}

std::vector<Magnitude> parse_magnitudes(const std::string& text) {
  const std::string expected = "--magnitudes: expected CM:DEG pairs separated by commas (say 2:2,5:5,10:8), got '" + text + "'";
  std::vector<Magnitude> magnitudes;
  for (const std::string& pair : split(text, ',')) {
    const std::vector<std::string> parts = split(pair, ':');
    if (parts.size() != 2) throw std::runtime_error(expected);
    Magnitude m;
    try {
      size_t used_cm = 0, used_deg = 0;
      m.metres = std::stod(parts[0], &used_cm) / 100.0;
      m.degrees = std::stod(parts[1], &used_deg);
      if (used_cm != parts[0].size() || used_deg != parts[1].size()) throw std::invalid_argument("trailing text");
    } catch (const std::exception&) {
      throw std::runtime_error(expected);
    }
    if (!(m.metres >= 0 && m.metres <= 1 && m.degrees >= 0 && m.degrees <= 90))
      throw std::runtime_error("--magnitudes: '" + pair + "' is out of range (0..100 cm, 0..90 degrees)");
    magnitudes.push_back(m);
  }
  if (magnitudes.empty()) throw std::runtime_error(expected);
  return magnitudes;
}

std::vector<slam::CoarseToFine> parse_modes(const std::string& text) {
  std::vector<slam::CoarseToFine> modes;
  for (const std::string& name : split(text, ',')) {
    bool known = false;
    for (slam::CoarseToFine mode : {slam::CoarseToFine::pyramid, slam::CoarseToFine::max_grid, slam::CoarseToFine::none})
      if (name == slam::to_string(mode)) {
        if (std::find(modes.begin(), modes.end(), mode) == modes.end()) modes.push_back(mode);
        known = true;
      }
    if (!known)
      throw std::runtime_error("--modes: unknown coarse-to-fine mode '" + name +
                               "' (expected a comma-separated list of pyramid, max_grid, none)");
  }
  if (modes.empty()) throw std::runtime_error("--modes: expected at least one of pyramid, max_grid, none");
  return modes;
}

double rotation_degrees(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle() * 180.0 / M_PI;
}

Eigen::Vector3d random_unit_vector(std::mt19937& rng) {
  std::normal_distribution<double> normal;
  Eigen::Vector3d v;
  do v = Eigen::Vector3d(normal(rng), normal(rng), normal(rng));
  while (v.norm() < 1e-6);
  return v.normalized();
}

// `truth` moved by exactly `m`: its centre along a random direction, its orientation about a
// random axis through the centre (the parametrisation of the tracker's pose offsets).
Eigen::Isometry3d perturbed(const Eigen::Isometry3d& truth, const Magnitude& m, std::mt19937& rng) {
  const Eigen::Vector3d axis = random_unit_vector(rng);
  const Eigen::Vector3d direction = random_unit_vector(rng);
  slam::PoseOffset offset{};
  for (int k = 0; k < 3; ++k) {
    offset[k] = axis[k] * m.degrees * M_PI / 180.0;
    offset[3 + k] = direction[k] * m.metres;
  }
  return slam::apply_offset(truth, offset);
}

double median(std::vector<double> values) {
  if (values.empty()) return 0;
  std::sort(values.begin(), values.end());
  const size_t n = values.size();
  return n % 2 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
}

struct Start {
  uint32_t frame = 0;
  size_t magnitude = 0;
  Eigen::Isometry3d pose;
  double start_metres = 0, start_degrees = 0;  // measured, to show the offsets are exact
};

struct Outcome {
  size_t start = 0;
  slam::CoarseToFine mode = slam::CoarseToFine::pyramid;
  double metres = 0, degrees = 0;
  double loss_first = 0, loss_last = 0;
  bool converged() const { return metres <= kConvergedMetres && degrees <= kConvergedDegrees; }
};

struct FittedMap {
  slam::CoarseToFine mode;
  std::unique_ptr<slam::Map> map;
  std::unique_ptr<slam::Tracker> tracker;
  slam::PhaseLosses first_frame, last_step;
  double seconds = 0;
};

std::string loss_text(const loss::LossValues& v) {
  char text[128];
  std::snprintf(text, sizeof(text), "%.5g (rgb %.4g depth %.4g kl %.4g)", v.total(), v.rgb, v.depth, v.kl);
  return text;
}

std::string loss_json(const loss::LossValues& v) {
  char text[160];
  std::snprintf(text, sizeof(text), "{\"total\": %.9g, \"rgb\": %.9g, \"depth\": %.9g, \"kl\": %.9g}", v.total(), v.rgb,
                v.depth, v.kl);
  return text;
}

std::string magnitude_text(const Magnitude& m) {
  char text[64];
  std::snprintf(text, sizeof(text), "%g cm / %g deg", 100 * m.metres, m.degrees);
  return text;
}

std::string join(const std::vector<uint32_t>& values) {
  std::string text;
  for (size_t i = 0; i < values.size(); ++i) text += (i ? ", " : "") + std::to_string(values[i]);
  return text;
}

struct Cell {
  size_t starts = 0, converged = 0;
  double median_metres = 0, median_degrees = 0;
};

Cell summarise(const std::vector<Start>& starts, const std::vector<Outcome>& outcomes, size_t magnitude,
               slam::CoarseToFine mode) {
  Cell cell;
  std::vector<double> metres, degrees;
  for (const Outcome& o : outcomes)
    if (o.mode == mode && starts[o.start].magnitude == magnitude) {
      ++cell.starts;
      cell.converged += o.converged();
      metres.push_back(o.metres);
      degrees.push_back(o.degrees);
    }
  cell.median_metres = median(metres);
  cell.median_degrees = median(degrees);
  return cell;
}

struct Report {
  std::string config;
  std::vector<uint32_t> keyframes, held_out;
  uint32_t perturbations = 0;
  uint32_t tracking_iterations = 0;
  std::vector<Magnitude> magnitudes;
  std::vector<slam::CoarseToFine> modes;
  std::vector<FittedMap>* maps = nullptr;
  std::string fit_description;
  std::vector<Start> starts;
  std::vector<Outcome> outcomes;
};

std::string markdown(const Report& r) {
  std::ostringstream md;
  md << "# Basin of convergence: " << r.config << "\n\n";
  md << "Map fitted to keyframes " << join(r.keyframes) << " at their ground-truth poses; held-out frames "
     << join(r.held_out) << ", each from " << r.perturbations << " starts per offset (random axis and direction, "
     << "exact magnitudes), tracked with " << r.tracking_iterations << " iterations per start. A start converges "
     << "when the tracked pose is within " << 100 * kConvergedMetres << " cm and " << kConvergedDegrees
     << " deg of the ground truth. Cells: converged / starts (rate), median final translation / rotation error.\n\n";
  md << "| start offset |";
  for (slam::CoarseToFine mode : r.modes) md << ' ' << slam::to_string(mode) << " |";
  md << "\n|---|";
  for (size_t i = 0; i < r.modes.size(); ++i) md << "---|";
  md << '\n';
  for (size_t m = 0; m < r.magnitudes.size(); ++m) {
    md << "| " << magnitude_text(r.magnitudes[m]) << " |";
    for (slam::CoarseToFine mode : r.modes) {
      const Cell c = summarise(r.starts, r.outcomes, m, mode);
      char text[160];
      std::snprintf(text, sizeof(text), " %zu/%zu (%.0f %%), %.2f cm / %.2f deg |", c.converged, c.starts,
                    c.starts ? 100.0 * double(c.converged) / double(c.starts) : 0.0, 100 * c.median_metres,
                    c.median_degrees);
      md << text;
    }
    md << '\n';
  }
  md << "\nFit (" << r.fit_description << "):\n\n";
  for (const FittedMap& f : *r.maps)
    md << "- " << slam::to_string(f.mode) << ": first frame " << loss_text(f.first_frame.last) << ", last step "
       << loss_text(f.last_step.last) << '\n';
  return md.str();
}

std::string json(const Report& r) {
  std::ostringstream j;
  j << std::setprecision(9);
  j << "{\n  \"config\": \"" << r.config << "\",\n";
  j << "  \"keyframes\": [" << join(r.keyframes) << "],\n  \"held_out\": [" << join(r.held_out) << "],\n";
  j << "  \"perturbations\": " << r.perturbations << ",\n  \"tracking_iterations\": " << r.tracking_iterations << ",\n";
  j << "  \"converged_within\": {\"translation_m\": " << kConvergedMetres << ", \"rotation_deg\": " << kConvergedDegrees
    << "},\n";
  j << "  \"fit\": {";
  for (size_t i = 0; i < r.maps->size(); ++i) {
    const FittedMap& f = (*r.maps)[i];
    j << (i ? ", " : "") << '"' << slam::to_string(f.mode) << "\": {\"first_frame\": " << loss_json(f.first_frame.last)
      << ", \"last_step\": " << loss_json(f.last_step.last) << ", \"seconds\": " << f.seconds << '}';
  }
  j << "},\n  \"table\": [";
  bool first = true;
  for (size_t m = 0; m < r.magnitudes.size(); ++m)
    for (slam::CoarseToFine mode : r.modes) {
      const Cell c = summarise(r.starts, r.outcomes, m, mode);
      j << (first ? "\n" : ",\n") << "    {\"translation_m\": " << r.magnitudes[m].metres
        << ", \"rotation_deg\": " << r.magnitudes[m].degrees << ", \"mode\": \"" << slam::to_string(mode)
        << "\", \"starts\": " << c.starts << ", \"converged\": " << c.converged
        << ", \"rate\": " << (c.starts ? double(c.converged) / double(c.starts) : 0.0)
        << ", \"median_translation_m\": " << c.median_metres << ", \"median_rotation_deg\": " << c.median_degrees << '}';
      first = false;
    }
  j << "\n  ],\n  \"starts\": [";
  for (size_t i = 0; i < r.outcomes.size(); ++i) {
    const Outcome& o = r.outcomes[i];
    const Start& s = r.starts[o.start];
    j << (i ? ",\n" : "\n") << "    {\"frame\": " << s.frame << ", \"start\": " << o.start << ", \"mode\": \""
      << slam::to_string(o.mode) << "\", \"start_translation_m\": " << s.start_metres
      << ", \"start_rotation_deg\": " << s.start_degrees << ", \"final_translation_m\": " << o.metres
      << ", \"final_rotation_deg\": " << o.degrees << ", \"converged\": " << (o.converged() ? "true" : "false")
      << ", \"loss_first\": " << o.loss_first << ", \"loss_last\": " << o.loss_last << '}';
  }
  j << "\n  ]\n}\n";
  return j.str();
}

Frame frame_with_truth(const io::Dataset& dataset, uint32_t index, const char* option) {
  if (index >= dataset.size())
    throw std::runtime_error(std::string(option) + " " + std::to_string(index) + ": the sequence has " +
                             std::to_string(dataset.size()) + " frames (" + dataset.name() + ")");
  Frame frame = dataset.frame(index);
  if (!frame.ground_truth)
    throw std::runtime_error((frame.rgb_path.empty() ? dataset.name() : frame.rgb_path) + ": frame " +
                             std::to_string(index) + " has no ground-truth pose, which the basin needs");
  return frame;
}

// The loss and its slope along a line of pose offsets from the ground truth, at every stage
// of each mode's schedule: is the loss tracking sees at the coarse stages wider, and does its
// gradient point home from further away? One iteration per point with the pose held (learning
// rates 0), the rays of each stage drawn from the same generator states at every offset and
// averaged over a few batches. Columns: mode, stage, line (translation: cm along a random
// direction; rotation: degrees about a random axis through the camera centre), offset, loss,
// slope (the loss's derivative along the line per cm or degree; positive beyond 0 points home).
// The frame's pyramid on the device, built as slam::System builds it for tracking.
std::unique_ptr<loss::DevicePyramid> device_pyramid_of(slam::Map& map, const Frame& frame, uint32_t levels) {
  gpu::Recorder& recorder = map.recorder();
  auto pyramid = std::make_unique<loss::DevicePyramid>(recorder.context(), frame.intrinsics.width,
                                                       frame.intrinsics.height, levels);
  recorder.begin();
  pyramid->record_build(recorder, frame);
  recorder.submit_and_wait();
  return pyramid;
}

std::string scan_csv(std::vector<FittedMap>& maps, const Frame& frame, uint32_t levels, const slam::SlamOptions& options) {
  constexpr int kOffsets = 10;       // -10..10 cm or degrees in steps of 2
  constexpr uint32_t kBatches = 4;
  std::mt19937 rng(static_cast<uint32_t>(options.seed) + 7);
  const Eigen::Vector3d direction = random_unit_vector(rng), axis = random_unit_vector(rng);
  const std::unique_ptr<loss::DevicePyramid> pyramid = device_pyramid_of(*maps.front().map, frame, levels);
  const Eigen::Isometry3d& truth = *frame.ground_truth;
  const uint32_t stages = std::max(slam::schedule_levels(options.tracking.schedule, "tracking.schedule"),
                                   options.tracking.pyramid_level + 1);
  std::ostringstream csv;
  csv << "mode,stage,line,offset,loss,slope\n";
  ProgressLine progress;
  for (FittedMap& fitted : maps) {
    for (uint32_t stage = 0; stage < stages; ++stage) {
      if (fitted.mode == slam::CoarseToFine::none && stage > 0) break;  // every stage of none is level 0
      slam::TrackingOptions held = options.tracking;
      held.rotation_learning_rate = held.translation_learning_rate = 0;
      // One iteration at `stage`: the schedule's lists keep their per-stage values.
      held.schedule.iterations.assign(stages, 0);
      held.schedule.iterations[stages - 1 - stage] = 1;
      if (fitted.mode == slam::CoarseToFine::none) held.schedule = {};
      if (fitted.mode == slam::CoarseToFine::none) held.iterations = 1;
      slam::Tracker tracker(*fitted.map, held);
      for (int line = 0; line < 2; ++line)
        for (int k = -kOffsets; k <= kOffsets; k += 2) {
          slam::PoseOffset offset{};
          for (int c = 0; c < 3; ++c) {
            if (line == 0) offset[3 + c] = direction[c] * 0.01 * k;
            else offset[c] = axis[c] * k * M_PI / 180.0;
          }
          const Eigen::Isometry3d pose = slam::apply_offset(truth, offset);
          double loss = 0, slope = 0;
          for (uint32_t b = 0; b < kBatches; ++b) {
            // The same draw at every offset of a stage: the tracking phase of that number.
            const slam::Tracker::Result r = tracker.track(*pyramid, frame.intrinsics, pose, 1000 * (stage + 1) + b);
            const std::vector<float> g = fitted.map->store().download_gradients(slam::kTrackingPose);
            loss += r.losses.last.total() / kBatches;
            // Per cm along the direction, or per degree about the axis.
            const double along = line == 0 ? 0.01 * (g[3] * direction[0] + g[4] * direction[1] + g[5] * direction[2])
                                           : M_PI / 180.0 * (g[0] * axis[0] + g[1] * axis[1] + g[2] * axis[2]);
            slope += along / kBatches;
          }
          csv << slam::to_string(fitted.mode) << ',' << stage << ',' << (line == 0 ? "translation" : "rotation") << ','
              << k << ',' << std::setprecision(9) << loss << ',' << slope << '\n';
          progress.show("scan: " + std::string(slam::to_string(fitted.mode)) + " stage " + std::to_string(stage) +
                        " offset " + std::to_string(k));
        }
    }
  }
  return csv.str();
}

void run_eval_basin(const GlobalOptions& global, const BasinArguments& args) {
  io::Config config = io::Config::load(args.config);
  for (const std::string& setting : args.settings) {
    const size_t eq = setting.find('=');
    if (eq == std::string::npos) throw std::invalid_argument("--set expects KEY=VALUE, got '" + setting + "'");
    config.set(setting.substr(0, eq), setting.substr(eq + 1), "--set");
  }
  if (!args.data.empty()) config.set("dataset.path", "\"" + args.data + "\"", "--data");
  io::ConfigReader reader(config);
  io::DatasetOptions dataset_options;
  dataset_options.read(reader);
  slam::SlamOptions options;
  io::read_slam_options(reader, options);
  // `slaim run`'s output keys may be in the file; the basin has no use for them.
  reader.accept_subtree("output");
  reader.reject_unknown_keys();
  const std::vector<Magnitude> magnitudes = parse_magnitudes(args.magnitudes);
  const std::vector<slam::CoarseToFine> modes = parse_modes(args.modes);
  if (args.keyframes.empty()) throw std::runtime_error("--keyframes: expected at least one frame index");
  if (args.held_out.empty()) throw std::runtime_error("--held-out: expected at least one frame index");

  const std::unique_ptr<io::Dataset> dataset = io::open_dataset(dataset_options);
  std::vector<Frame> keyframes, held_out;
  for (uint32_t i : args.keyframes) keyframes.push_back(frame_with_truth(*dataset, i, "--keyframes"));
  for (uint32_t i : args.held_out) held_out.push_back(frame_with_truth(*dataset, i, "--held-out"));
  // Every mode reads the same pyramids, built to the pyramid mode's coarsest level.
  const uint32_t levels = std::max(options.tracking.pyramid_level, options.mapping.pyramid_level);
  const Intrinsics& intrinsics = keyframes.front().intrinsics;
  render::SceneBox box;
  if (options.scene.box_min) {
    box.minimum = *options.scene.box_min;
    box.maximum = *options.scene.box_max;
  } else {
    box = slam::scene_box_from_depth(keyframes.front(), *keyframes.front().ground_truth, options.scene.margin);
  }
  const fs::path out = args.out;
  const fs::path json_path = fs::path(out).replace_extension(".json");
  const fs::path markdown_path = out.extension() == ".json" ? fs::path(out).replace_extension(".md") : out;

  // The folders are made once the arguments are known to be good, so that the tables of a long
  // evaluation do not fail to land at its end.
  for (const fs::path& file : {markdown_path, fs::path(args.scan)})
    if (!file.parent_path().empty()) fs::create_directories(file.parent_path());

  gpu::Context context(global.context_options());
  auto mode_options = [&](slam::CoarseToFine mode) {
    slam::SlamOptions o = options;
    o.coarse_to_fine = mode;
    // The keyframes stay at their ground-truth poses: the map is the reference the starts are
    // measured against.
    o.mapping.rotation_learning_rate = 0;
    o.mapping.translation_learning_rate = 0;
    o.validate();
    return o;
  };
  auto fit = [&](slam::CoarseToFine mode) {
    FittedMap fitted{mode};
    const slam::SlamOptions o = mode_options(mode);
    const auto start = std::chrono::steady_clock::now();
    fitted.map = std::make_unique<slam::Map>(context, o, box);
    slam::Mapper mapper(*fitted.map, o.mapping);
    fitted.map->add_keyframe(keyframes.front(), *keyframes.front().ground_truth,
                             loss::DevicePyramid::built(context, keyframes.front(), levels));
    fitted.first_frame = mapper.initialise(intrinsics);
    for (size_t k = 1; k < keyframes.size(); ++k)
      fitted.map->add_keyframe(keyframes[k], *keyframes[k].ground_truth,
                               loss::DevicePyramid::built(context, keyframes[k], levels));
    for (uint32_t step = 0; step < args.fit_steps; ++step) {
      const slam::Mapper::StepResult result = mapper.step(intrinsics, nullptr, nullptr);
      fitted.last_step = result.global.iterations ? result.global : result.local;
      if (!fitted.last_step.parameters_finite || !std::isfinite(fitted.last_step.last.total()))
        throw std::runtime_error("fitting the " + std::string(slam::to_string(mode)) +
                                 " map diverged (a non-finite loss or parameter): lower mapping.network_learning_rate");
    }
    fitted.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::fprintf(stderr, "fit (%s): first frame %s, after %u steps over %zu keyframes %s, %.1f s\n",
                 slam::to_string(mode), loss_text(fitted.first_frame.last).c_str(), args.fit_steps, keyframes.size(),
                 loss_text(fitted.last_step.last).c_str(), fitted.seconds);
    return fitted;
  };
  std::vector<FittedMap> maps;
  if (args.fit_mode.empty()) {
    for (slam::CoarseToFine mode : modes) maps.push_back(fit(mode));
  } else {
    // One fit; every mode tracks against a copy of its field and occupancy (the Map fixes its
    // mode when it is made).
    const FittedMap shared = fit(parse_modes(args.fit_mode).front());
    for (slam::CoarseToFine mode : modes) {
      FittedMap copy{mode};
      copy.map = std::make_unique<slam::Map>(context, mode_options(mode), box);
      for (const Frame& k : keyframes) copy.map->add_keyframe(k, *k.ground_truth, {});
      for (field::ParameterGroup group : field::kFieldGroups)
        copy.map->store().upload(group, shared.map->store().download(group));
      copy.first_frame = shared.first_frame;
      copy.last_step = shared.last_step;
      copy.seconds = shared.seconds;
      maps.push_back(std::move(copy));
    }
  }
  for (FittedMap& fitted : maps)
    fitted.tracker = std::make_unique<slam::Tracker>(*fitted.map, fitted.map->options().tracking);

  if (!args.scan.empty()) {
    io::write_file_atomically(args.scan, scan_csv(maps, held_out.front(), levels, options));
    std::fprintf(stderr, "loss scans of frame %u: %s\n", args.held_out.front(), args.scan.c_str());
  }

  Report report;
  report.config = args.config;
  report.keyframes = args.keyframes;
  report.held_out = args.held_out;
  report.perturbations = args.perturbations;
  report.tracking_iterations = slam::scheduled_iterations(options.tracking.iterations, options.tracking.schedule);
  report.magnitudes = magnitudes;
  report.modes = modes;
  report.maps = &maps;
  report.fit_description = args.fit_mode.empty()
                               ? "each mode's map fitted with that mode, as a run of that mode maps"
                               : "one map fitted with mode " + args.fit_mode + ", every mode tracking against it";
  std::mt19937 rng(static_cast<uint32_t>(options.seed));
  for (size_t h = 0; h < held_out.size(); ++h)
    for (size_t m = 0; m < magnitudes.size(); ++m)
      for (uint32_t p = 0; p < args.perturbations; ++p) {
        Start s{args.held_out[h], m, perturbed(*held_out[h].ground_truth, magnitudes[m], rng)};
        s.start_metres = (s.pose.translation() - held_out[h].ground_truth->translation()).norm();
        s.start_degrees = rotation_degrees(s.pose.linear(), held_out[h].ground_truth->linear());
        report.starts.push_back(s);
      }

  ProgressLine progress;
  const auto start_time = std::chrono::steady_clock::now();
  for (size_t h = 0; h < held_out.size(); ++h) {
    const std::unique_ptr<loss::DevicePyramid> pyramid = device_pyramid_of(*maps.front().map, held_out[h], levels);
    const Eigen::Isometry3d& truth = *held_out[h].ground_truth;
    for (size_t i = 0; i < report.starts.size(); ++i) {
      if (report.starts[i].frame != args.held_out[h]) continue;
      for (FittedMap& fitted : maps) {
        // Every mode draws its loss pixels from the same generator states (phase) for the same start.
        const slam::Tracker::Result tracked =
            fitted.tracker->track(*pyramid, held_out[h].intrinsics, report.starts[i].pose, static_cast<uint32_t>(1 + i));
        if (!std::isfinite(tracked.losses.last.total()) || !tracked.pose.matrix().allFinite())
          throw std::runtime_error("tracking frame " + std::to_string(args.held_out[h]) + " (" +
                                   slam::to_string(fitted.mode) +
                                   ") gave a non-finite loss or pose: lower the tracking learning rates");
        Outcome o;
        o.start = i;
        o.mode = fitted.mode;
        o.metres = (tracked.pose.translation() - truth.translation()).norm();
        o.degrees = rotation_degrees(tracked.pose.linear(), truth.linear());
        o.loss_first = tracked.losses.first.total();
        o.loss_last = tracked.losses.last.total();
        report.outcomes.push_back(o);
      }
      const size_t done = report.outcomes.size() / maps.size();
      const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_time).count();
      char line[160];
      std::snprintf(line, sizeof(line), "basin: start %zu/%zu (frame %u), %.0f s", done, report.starts.size(),
                    args.held_out[h], elapsed);
      progress.show(line);
    }
  }
  progress.finish();
  const std::string table = markdown(report);
  io::write_file_atomically(markdown_path, table);
  io::write_file_atomically(json_path, json(report));
  std::printf("%s\n%s and %s written\n", table.c_str(), markdown_path.string().c_str(), json_path.string().c_str());
}

}  // namespace

void add_eval_basin_command(CLI::App& app, const GlobalOptions& global) {
  CLI::App* command = eval_command(app)->add_subcommand(
      "basin",
      "basin of convergence of tracking: held-out frames tracked from perturbed ground-truth poses per coarse-to-fine mode");
  auto args = std::make_shared<BasinArguments>();
  command->add_option("config", args->config, "YAML config (configs/...)")->required()->check(CLI::ExistingFile);
  command->add_option("--data", args->data, "dataset folder, replacing dataset.path");
  command->add_option("--out", args->out,
                      "the table in markdown; the JSON (with every start) goes beside it with the extension .json")
      ->capture_default_str();
  command->add_option("--set", args->settings, "override a config key, KEY=VALUE (repeatable)");
  command->add_option("--keyframes", args->keyframes, "frames the map is fitted to at their ground-truth poses")
      ->delimiter(',')
      ->capture_default_str();
  command->add_option("--held-out", args->held_out, "frames tracked from perturbed ground-truth poses")
      ->delimiter(',')
      ->capture_default_str();
  command->add_option("--magnitudes", args->magnitudes, "start offsets as CM:DEG pairs")->capture_default_str();
  command->add_option("--modes", args->modes, "coarse-to-fine modes compared (pyramid, max_grid, none)")
      ->capture_default_str();
  command->add_option("--perturbations", args->perturbations, "starts per held-out frame and offset")
      ->capture_default_str()
      ->check(CLI::Range(1u, 100000u));
  command->add_option("--fit-steps", args->fit_steps,
                      "mapping steps (local and global BA as configured) over all keyframes after the first frame's fit")
      ->capture_default_str()
      ->check(CLI::Range(0u, 100000u));
  command->add_option("--fit-mode", args->fit_mode,
                      "fit one map in this mode and track every mode against it (default: each mode its own fit)");
  command->add_option("--scan", args->scan,
                      "also write a CSV of the loss and its slope along lines of pose offsets through the first "
                      "held-out frame's ground truth, per mode and schedule stage");
  command->callback([&global, args] { run_eval_basin(global, *args); });
}

}  // namespace slaim::app
