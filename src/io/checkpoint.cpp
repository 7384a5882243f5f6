#include "slaim/io/checkpoint.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <iomanip>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "slaim/io/file.hpp"
#include "slaim/io/slam_options.hpp"
#include "slaim/slam/system.hpp"
#include "checkpoint_files.hpp"
#include "yaml_file.hpp"

namespace slaim::io {

namespace fs = std::filesystem;

namespace {

constexpr char kOccupancyMagic[8] = {'S', 'L', 'A', 'I', 'M', 'O', 'C', 'C'};
// Version 2: forced bits, seen bits and optical thickness (version 1 held the forced bits only).
constexpr uint32_t kOccupancyVersion = 2;

uint64_t fnv1a(const uint8_t* data, size_t size) {
  uint64_t hash = 1469598103934665603ull;
  for (size_t i = 0; i < size; ++i) hash = (hash ^ data[i]) * 1099511628211ull;
  return hash;
}

template <typename T>
void append(std::string& bytes, const T& value) {
  bytes.append(reinterpret_cast<const char*>(&value), sizeof(T));
}

// Doubles written with enough digits to read back bit for bit.
std::ostream& exact(std::ostream& out) { return out << std::setprecision(std::numeric_limits<double>::max_digits10); }

std::string vector_yaml(const Eigen::Vector3d& v) {
  std::ostringstream text;
  exact(text) << '[' << v.x() << ", " << v.y() << ", " << v.z() << ']';
  return text.str();
}

std::string map_yaml(const slam::Map& map, const Intrinsics& k) {
  std::ostringstream text;
  exact(text);
  text << "# slaim map checkpoint (see include/slaim/io/checkpoint.hpp)\n";
  text << "format_version: " << kCheckpointFormatVersion << '\n';
  text << "box_min: " << vector_yaml(map.box().minimum) << '\n';
  text << "box_max: " << vector_yaml(map.box().maximum) << '\n';
  text << "intrinsics: {width: " << k.width << ", height: " << k.height << ", fx: " << k.fx << ", fy: " << k.fy
       << ", cx: " << k.cx << ", cy: " << k.cy << "}\n";
  text << "grid_resolution: " << map.occupancy().resolution() << '\n';
  text << "keyframes: " << map.keyframes().size() << '\n';
  return text.str();
}

std::string occupancy_bytes(const render::OccupancyGrid& grid) {
  std::string bytes(kOccupancyMagic, sizeof(kOccupancyMagic));
  append(bytes, kOccupancyVersion);
  append(bytes, grid.resolution());
  append(bytes, static_cast<uint64_t>(grid.word_count()));
  auto append_array = [&](const auto& values) {
    bytes.append(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(values[0]));
  };
  append_array(grid.host_bits());
  append_array(grid.host_seen_bits());
  append_array(grid.download_thickness());
  append(bytes, fnv1a(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size()));
  return bytes;
}

std::string keyframes_text(const std::vector<slam::Keyframe>& keyframes) {
  std::ostringstream text;
  text << "# keyframes: frame index, timestamp, camera-to-world rows r00 r01 r02 tx r10 r11 r12 ty r20 r21 r22 tz\n";
  exact(text);
  for (const auto& k : keyframes) {
    text << k.frame_index << ' ' << k.timestamp;
    const Eigen::Matrix<double, 3, 4> m = k.pose.matrix().topRows<3>();
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) text << ' ' << m(r, c);
    text << '\n';
  }
  return text.str();
}

slam::SlamOptions options_of(const Config& config) {
  ConfigReader reader(config);
  slam::SlamOptions options;
  read_slam_options(reader, options);
  options.validate();
  return options;
}

}  // namespace

// --- reading ---

namespace detail {

CheckpointMapFile read_checkpoint_map(const fs::path& path) {
  const std::string name = path.string();
  if (!fs::exists(path)) throw std::runtime_error(name + ": missing (expected the checkpoint's map.yaml)");
  const YAML::Node root = load_yaml_file(path, "the checkpoint's map.yaml");
  if (!root.IsMap())
    throw std::runtime_error(name + ": expected a map of format_version, box_min, box_max, intrinsics, grid_resolution, keyframes");
  auto node = [&](const YAML::Node& parent, const std::string& key, const std::string& full_key) {
    const YAML::Node child = parent[key];
    if (!child) throw std::runtime_error(name + ": missing key '" + full_key + "'");
    return child;
  };
  auto number = [&](const YAML::Node& n, const std::string& key) {
    double value = 0;
    try {
      value = n.as<double>();
    } catch (const YAML::Exception&) {
      throw std::runtime_error(name + ": key '" + key + "' is not a number");
    }
    if (!std::isfinite(value)) throw std::runtime_error(name + ": key '" + key + "' is not finite");
    return value;
  };
  auto whole = [&](const YAML::Node& n, const std::string& key, double low) {
    const double value = number(n, key);
    if (value != std::floor(value) || value < low || value > double(std::numeric_limits<uint32_t>::max()))
      throw std::runtime_error(name + ": key '" + key + "' must be a whole number of at least " +
                               std::to_string(static_cast<long long>(low)));
    return static_cast<uint32_t>(value);
  };
  auto vector3 = [&](const std::string& key) {
    const YAML::Node n = node(root, key, key);
    if (!n.IsSequence() || n.size() != 3) throw std::runtime_error(name + ": key '" + key + "' must be a list of 3 numbers");
    return Eigen::Vector3d(number(n[0], key), number(n[1], key), number(n[2], key));
  };

  const uint32_t version = whole(node(root, "format_version", "format_version"), "format_version", 0);
  if (version != static_cast<uint32_t>(kCheckpointFormatVersion))
    throw std::runtime_error(name + ": checkpoint format version " + std::to_string(version) + "; this build reads version " +
                             std::to_string(kCheckpointFormatVersion));
  CheckpointMapFile file;
  file.box.minimum = vector3("box_min");
  file.box.maximum = vector3("box_max");
  if (!(file.box.maximum.array() > file.box.minimum.array()).all())
    throw std::runtime_error(name + ": box_max must exceed box_min on every axis");
  const YAML::Node k = node(root, "intrinsics", "intrinsics");
  if (!k.IsMap()) throw std::runtime_error(name + ": key 'intrinsics' must be a map of width height fx fy cx cy");
  file.intrinsics.width = whole(node(k, "width", "intrinsics.width"), "intrinsics.width", 1);
  file.intrinsics.height = whole(node(k, "height", "intrinsics.height"), "intrinsics.height", 1);
  file.intrinsics.fx = number(node(k, "fx", "intrinsics.fx"), "intrinsics.fx");
  file.intrinsics.fy = number(node(k, "fy", "intrinsics.fy"), "intrinsics.fy");
  file.intrinsics.cx = number(node(k, "cx", "intrinsics.cx"), "intrinsics.cx");
  file.intrinsics.cy = number(node(k, "cy", "intrinsics.cy"), "intrinsics.cy");
  if (!(file.intrinsics.fx > 0 && file.intrinsics.fy > 0))
    throw std::runtime_error(name + ": intrinsics fx and fy must be positive");
  file.grid_resolution = whole(node(root, "grid_resolution", "grid_resolution"), "grid_resolution", 1);
  file.keyframes = whole(node(root, "keyframes", "keyframes"), "keyframes", 1);
  return file;
}

OccupancyFile parse_occupancy_file(const std::string& bytes, const std::string& name, uint32_t expected_resolution,
                                   size_t expected_words, size_t expected_cells) {
  const size_t header = sizeof(kOccupancyMagic) + 2 * sizeof(uint32_t) + sizeof(uint64_t);
  if (bytes.size() < header + sizeof(uint64_t) || std::memcmp(bytes.data(), kOccupancyMagic, sizeof(kOccupancyMagic)) != 0)
    throw std::runtime_error(name + ": not a slaim occupancy file (bad magic)");
  uint32_t version = 0, resolution = 0;
  uint64_t word_count = 0, stored_checksum = 0;
  std::memcpy(&version, bytes.data() + 8, 4);
  std::memcpy(&resolution, bytes.data() + 12, 4);
  std::memcpy(&word_count, bytes.data() + 16, 8);
  if (version != kOccupancyVersion)
    throw std::runtime_error(name + ": occupancy format version " + std::to_string(version) + "; this build reads version " +
                             std::to_string(kOccupancyVersion));
  if (resolution != expected_resolution)
    throw std::runtime_error(name + ": occupancy grid of resolution " + std::to_string(resolution) +
                             "; the configuration's render.grid_resolution is " + std::to_string(expected_resolution));
  const size_t cells = expected_cells;
  if (word_count != expected_words || bytes.size() != header + 2 * word_count * 4 + cells * 4 + sizeof(uint64_t))
    throw std::runtime_error(name + ": damaged (expected " + std::to_string(expected_words) +
                             " words of forced and of seen bits and " + std::to_string(cells) +
                             " thickness values for resolution " + std::to_string(resolution) + ")");
  const size_t payload = bytes.size() - sizeof(uint64_t);
  std::memcpy(&stored_checksum, bytes.data() + payload, sizeof(uint64_t));
  if (stored_checksum != fnv1a(reinterpret_cast<const uint8_t*>(bytes.data()), payload))
    throw std::runtime_error(name + ": damaged (checksum mismatch)");

  OccupancyFile file;
  file.forced.resize(word_count);
  file.seen.resize(word_count);
  file.thickness.resize(cells);
  std::memcpy(file.forced.data(), bytes.data() + header, word_count * 4);
  std::memcpy(file.seen.data(), bytes.data() + header + word_count * 4, word_count * 4);
  std::memcpy(file.thickness.data(), bytes.data() + header + 2 * word_count * 4, cells * 4);
  return file;
}

}  // namespace detail

namespace {

void restore_occupancy(slam::Map& map, const fs::path& path) {
  render::OccupancyGrid& grid = map.occupancy();
  const detail::OccupancyFile file =
      detail::parse_occupancy_file(read_file(path, "the checkpoint's occupancy grid"), path.string(), grid.resolution(),
                                   grid.word_count(), grid.cell_count());
  grid.restore_host_bits(file.forced, file.seen);
  grid.upload();
  grid.upload_thickness(file.thickness);
  if (map.density_driven_occupancy()) {
    // The marcher's bits combine thickness, seen and forced cells; rebuild them as mapping left them.
    map.recorder().begin();
    grid.record_refresh(map.recorder(), map.options().render.occupancy);
    map.recorder().submit_and_wait();
  }
}

}  // namespace

namespace detail {

std::vector<slam::Keyframe> read_checkpoint_keyframes(const fs::path& path) {
  if (!fs::exists(path)) throw std::runtime_error(path.string() + ": missing (expected the checkpoint's keyframe list)");
  std::vector<slam::Keyframe> keyframes;
  for_each_data_line(path, [&](std::istringstream& fields, size_t line) {
    slam::Keyframe k;
    Eigen::Matrix<double, 3, 4> m;
    fields >> k.frame_index >> k.timestamp;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) fields >> m(r, c);
    std::string rest;
    if (!fields || (fields >> rest) || !m.allFinite())
      throw std::runtime_error(path.string() + ":" + std::to_string(line) +
                               ": expected frame index, timestamp and 12 numbers of a camera-to-world 3x4 matrix");
    const Eigen::Matrix3d rotation = m.leftCols<3>();
    if (!(rotation.transpose() * rotation).isApprox(Eigen::Matrix3d::Identity(), 1e-6))
      throw std::runtime_error(path.string() + ":" + std::to_string(line) + ": the pose's rotation is not orthonormal");
    k.pose.linear() = rotation;
    k.pose.translation() = m.col(3);
    keyframes.push_back(std::move(k));
  });
  return keyframes;
}

}  // namespace detail

void save_checkpoint(const fs::path& dir, const slam::System& system, const Config& config) {
  const slam::Map* map = system.map();
  if (!map) throw std::logic_error("save_checkpoint: the system has processed no frame, so there is no map to save");
  fs::create_directories(dir);
  // Overwriting an older checkpoint: without its map.yaml it reads as incomplete until this one is.
  fs::remove(dir / "map.yaml");
  map->store().save(dir / "parameters.bin");
  write_file_atomically(dir / "occupancy.bin", occupancy_bytes(map->occupancy()));
  config.write_resolved(dir / "config.yaml");
  Trajectory trajectory;
  for (const auto& p : system.trajectory()) trajectory.push_back({p.timestamp, p.pose});
  write_tum_trajectory(dir / "trajectory.txt", trajectory);
  write_file_atomically(dir / "keyframes.txt", keyframes_text(map->keyframes()));
  // Last, so that a map.yaml means every other file of this checkpoint is in place.
  write_file_atomically(dir / "map.yaml", map_yaml(*map, system.intrinsics()));
}

namespace {

LoadedCheckpoint load(gpu::Context& context, const fs::path& dir, const slam::SlamOptions* run) {
  if (!fs::is_directory(dir)) throw std::runtime_error(dir.string() + ": not a folder (expected a checkpoint folder)");
  const detail::CheckpointMapFile file = detail::read_checkpoint_map(dir / "map.yaml");

  const fs::path config_path = dir / "config.yaml";
  if (!fs::exists(config_path)) throw std::runtime_error(config_path.string() + ": missing (expected the run's configuration)");
  LoadedCheckpoint loaded;
  loaded.config = Config::load(config_path);
  slam::SlamOptions options;
  try {
    options = options_of(loaded.config);
  } catch (const ConfigError&) {
    throw;
  } catch (const std::exception& e) {
    throw std::runtime_error(config_path.string() + ": " + e.what());
  }
  const std::string map_name = (dir / "map.yaml").string();
  if (options.render.grid_resolution != file.grid_resolution)
    throw std::runtime_error(map_name + ": grid_resolution " + std::to_string(file.grid_resolution) + " disagrees with " +
                             config_path.string() + " (render.grid_resolution " +
                             std::to_string(options.render.grid_resolution) + ")");
  // The configuration's box went through its YAML text, so it may differ in the last digit.
  auto same = [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) { return (a - b).cwiseAbs().maxCoeff() <= 1e-9; };
  if (options.scene.box_min && !(same(*options.scene.box_min, file.box.minimum) && same(*options.scene.box_max, file.box.maximum)))
    throw std::runtime_error(map_name + ": box " + vector_yaml(file.box.minimum) + " - " + vector_yaml(file.box.maximum) +
                             " disagrees with scene.box_min / scene.box_max of " + config_path.string());
  if (file.keyframes > options.mapping.max_keyframes)
    throw std::runtime_error(map_name + ": " + std::to_string(file.keyframes) + " keyframes exceed mapping.max_keyframes (" +
                             std::to_string(options.mapping.max_keyframes) + ") of " + config_path.string());

  std::vector<slam::Keyframe> keyframes = detail::read_checkpoint_keyframes(dir / "keyframes.txt");
  if (keyframes.size() != file.keyframes)
    throw std::runtime_error((dir / "keyframes.txt").string() + ": " + std::to_string(keyframes.size()) +
                             " keyframes; map.yaml expects " + std::to_string(file.keyframes));
  const fs::path trajectory_path = dir / "trajectory.txt";
  if (!fs::exists(trajectory_path))
    throw std::runtime_error(trajectory_path.string() + ": missing (expected the checkpoint's trajectory)");
  loaded.trajectory = read_tum_trajectory(trajectory_path);
  const fs::path parameters_path = dir / "parameters.bin";
  if (!fs::exists(parameters_path))
    throw std::runtime_error(parameters_path.string() + ": missing (expected the checkpoint's parameter store)");

  if (run && run->scene.box_min && !(same(*run->scene.box_min, file.box.minimum) && same(*run->scene.box_max, file.box.maximum)))
    throw std::runtime_error(map_name + ": box " + vector_yaml(file.box.minimum) + " - " + vector_yaml(file.box.maximum) +
                             " disagrees with the run's scene.box_min / scene.box_max (" + vector_yaml(*run->scene.box_min) +
                             " - " + vector_yaml(*run->scene.box_max) + "): a map is tracked against in its own box");
  if (run) {
    try {
      options = slam::localisation_options(options, *run);
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(config_path.string() + ": " + e.what());
    }
  }
  loaded.map = std::make_unique<slam::Map>(context, options, file.box);
  loaded.map->store().load(parameters_path);
  restore_occupancy(*loaded.map, dir / "occupancy.bin");
  loaded.map->keyframes() = std::move(keyframes);
  loaded.intrinsics = file.intrinsics;
  return loaded;
}

}  // namespace

LoadedCheckpoint load_checkpoint(gpu::Context& context, const fs::path& dir) { return load(context, dir, nullptr); }

LoadedCheckpoint load_checkpoint(gpu::Context& context, const fs::path& dir, const slam::SlamOptions& run) {
  return load(context, dir, &run);
}

}  // namespace slaim::io
