#pragma once
#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "slaim/gpu/buffer.hpp"
#include "slaim/gpu/recorder.hpp"
#include "slaim/shaders/field.h"

namespace slaim::gpu {
class Context;
}

namespace slaim::field {

// Named parameter groups in device buffers: parameters, gradients and Adam moments, each group
// with its own learning rate and freeze flag. Everything is recorded into a caller's recorder.
class ParameterStore {
 public:
  explicit ParameterStore(gpu::Context& context);
  ParameterStore(const ParameterStore&) = delete;
  ParameterStore& operator=(const ParameterStore&) = delete;

  // instant-ngp's Adam defaults. skip_zero_gradients leaves entries whose gradient is exactly
  // zero untouched (moments included), as instant-ngp does for hash tables.
  struct AdamSettings {
    float learning_rate = 1e-2f, beta1 = 0.9f, beta2 = 0.99f, epsilon = 1e-15f, l2 = 1e-6f;
    bool skip_zero_gradients = false;
  };

  // Adds a group of `initial.size()` floats; throws if the name is taken or the group is empty.
  void add_group(const std::string& name, const std::vector<float>& initial, AdamSettings adam);
  bool has_group(const std::string& name) const;
  std::vector<std::string> group_names() const;  // in the order they were added
  size_t count(const std::string& name) const;

  gpu::BufferRange parameters(const std::string& name) const;
  gpu::BufferRange gradients(const std::string& name) const;  // float accumulators (CAS-compatible bits)
  gpu::BufferRange first_moments(const std::string& name) const;
  gpu::BufferRange second_moments(const std::string& name) const;

  void set_frozen(const std::string& name, bool frozen);  // frozen: Adam skips it
  bool frozen(const std::string& name) const;
  void set_learning_rate(const std::string& name, float learning_rate);
  const AdamSettings& adam_settings(const std::string& name) const;
  uint64_t adam_steps(const std::string& name) const;

  void record_zero_gradients(gpu::Recorder& recorder, const std::string& name = "");  // "" = all groups
  // One Adam step for every unfrozen group; the step counts advance as it is recorded.
  void record_adam_step(gpu::Recorder& recorder);
  void reset_adam(const std::string& name);  // zero moments and step count

  std::vector<float> download(const std::string& name) const;
  std::vector<float> download_gradients(const std::string& name) const;
  void upload(const std::string& name, const std::vector<float>& values);
  void upload_gradients(const std::string& name, const std::vector<float>& values);

  // Versioned binary file with every group's parameters, moments, settings and a checksum,
  // written atomically. load() requires the same groups with the same sizes and throws naming
  // the file and what differs (shape, version, damage).
  void save(const std::filesystem::path& path) const;
  void load(const std::filesystem::path& path);

  size_t parameter_count() const;  // all groups

 private:
  struct Group {
    std::string name;
    size_t count = 0;
    AdamSettings adam;
    bool frozen = false;
    uint64_t steps = 0;
    gpu::Buffer storage;  // [parameters | gradients | first moments | second moments], 256-aligned
    VkDeviceSize stride = 0;
  };
  Group& group(const std::string& name);
  const Group& group(const std::string& name) const;
  gpu::BufferRange section(const Group& g, int index) const;

  gpu::Context& context_;
  gpu::KernelRef<shaders::AdamPush> adam_;
  std::vector<Group> groups_;
  std::map<std::string, size_t> index_;
};

}  // namespace slaim::field
