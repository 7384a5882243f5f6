#pragma once
#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "slaim/gpu/buffer.hpp"
#include "slaim/gpu/recorder.hpp"

namespace slaim::gpu {
class Context;
}

namespace slaim::field {

// The handle of a parameter group. Its name is the group's name in parameter files and in
// messages; it must outlive the stores that hold the group (the groups are constants, declared
// once: the field's in neural_field.hpp, the poses' in slam/map.hpp).
class ParameterGroup {
 public:
  constexpr explicit ParameterGroup(std::string_view name) : name_(name) {}
  constexpr std::string_view name() const { return name_; }
  friend constexpr bool operator==(ParameterGroup, ParameterGroup) = default;

 private:
  std::string_view name_;
};

// Parameter groups in device buffers: parameters, gradients and the optimiser's state (Adam
// moments and step count, stepped by field::Adam), which parameter files hold too.
class ParameterStore {
 public:
  explicit ParameterStore(gpu::Context& context);
  ParameterStore(const ParameterStore&) = delete;
  ParameterStore& operator=(const ParameterStore&) = delete;

  // Adds a group of `initial.size()` floats; throws if the name is taken or the group is empty.
  void add_group(ParameterGroup group, const std::vector<float>& initial);
  bool has_group(ParameterGroup group) const;
  std::vector<ParameterGroup> groups() const;  // in the order they were added
  size_t count(ParameterGroup group) const;

  gpu::BufferRange parameters(ParameterGroup group) const;
  gpu::BufferRange gradients(ParameterGroup group) const;  // float accumulators (CAS-compatible bits)
  gpu::BufferRange first_moments(ParameterGroup group) const;
  gpu::BufferRange second_moments(ParameterGroup group) const;
  uint64_t optimiser_steps(ParameterGroup group) const;
  void set_optimiser_steps(ParameterGroup group, uint64_t steps);
  void clear_optimiser_state(ParameterGroup group);  // zero moments and step count

  void record_zero_gradients(gpu::Recorder& recorder);  // all groups
  void record_zero_gradients(gpu::Recorder& recorder, ParameterGroup group);

  std::vector<float> download(ParameterGroup group) const;
  std::vector<float> download_gradients(ParameterGroup group) const;
  void upload(ParameterGroup group, const std::vector<float>& values);
  void upload_gradients(ParameterGroup group, const std::vector<float>& values);

  // Versioned binary file with every group's parameters, moments, step count and a checksum,
  // written atomically. load() requires the same groups with the same sizes and throws naming
  // the file and what differs (shape, version, damage).
  void save(const std::filesystem::path& path) const;
  void load(const std::filesystem::path& path);

  size_t parameter_count() const;  // all groups

 private:
  struct Group {
    ParameterGroup handle{""};
    size_t count = 0;
    uint64_t steps = 0;
    gpu::Buffer storage;  // [parameters | gradients | first moments | second moments], 256-aligned
    VkDeviceSize stride = 0;
  };
  Group& group(std::string_view name);
  const Group& group(std::string_view name) const;
  gpu::BufferRange section(const Group& g, int index) const;

  gpu::Context& context_;
  std::vector<Group> groups_;
  std::map<std::string, size_t, std::less<>> index_;
};

}  // namespace slaim::field
