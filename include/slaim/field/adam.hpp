#pragma once
#include <cstdint>
#include <map>
#include <span>
#include <string>
#include <vector>

#include "slaim/field/parameter_store.hpp"
#include "slaim/gpu/buffer.hpp"
#include "slaim/gpu/kernel.hpp"
#include "slaim/gpu/recorder.hpp"
#include "slaim/shaders/field.h"

namespace slaim::field {

// instant-ngp's Adam defaults. skip_zero_gradients leaves entries whose gradient is exactly
// zero untouched (moments included), as instant-ngp does for hash tables.
struct AdamSettings {
  float learning_rate = 1e-2f, beta1 = 0.9f, beta2 = 0.99f, epsilon = 1e-15f, l2 = 1e-6f;
  bool skip_zero_gradients = false;
  // block > 0 splits the group into blocks of `block` entries (pose offsets: 6 per slot), each
  // with an active flag; a block's first `split` entries step at learning_rate, the others at
  // tail_learning_rate (rotation and translation).
  uint32_t block = 0, split = 0;
  float tail_learning_rate = 0;
};

// Adam on the device for groups of a parameter store; the moments and step counts live in the
// store (parameter files keep them), the settings and freeze flags here.
class Adam {
 public:
  Adam(gpu::Context& context, ParameterStore& store);
  Adam(const Adam&) = delete;
  Adam& operator=(const Adam&) = delete;

  // The group must be in the store; throws if it is here already or its blocks don't tile it.
  void add_group(ParameterGroup group, const AdamSettings& settings);
  bool has_group(ParameterGroup group) const;
  const AdamSettings& settings(ParameterGroup group) const;
  void set_learning_rate(ParameterGroup group, float learning_rate);
  // A group with blocks: the rate of each block's first `split` entries and of the others.
  void set_learning_rates(ParameterGroup group, float learning_rate, float tail_learning_rate);
  void set_epsilon(ParameterGroup group, float epsilon);
  void set_frozen(ParameterGroup group, bool frozen);  // frozen: steps skip it
  bool frozen(ParameterGroup group) const;
  // For a group with blocks: blocks b < active.size() with active[b] and no others step
  // (the others keep parameters and moments). Every block starts active.
  void set_active_blocks(ParameterGroup group, const std::vector<bool>& active);

  // One step of every unfrozen group of this optimiser, or of the given ones that are not
  // frozen; the step counts advance as it is recorded.
  void record_step(gpu::Recorder& recorder);
  void record_step(gpu::Recorder& recorder, std::span<const ParameterGroup> groups);
  void record_step(gpu::Recorder& recorder, ParameterGroup group);
  void reset(ParameterGroup group);  // zero moments and step count

 private:
  struct Group {
    ParameterGroup handle{""};
    AdamSettings settings;
    bool frozen = false;
    gpu::Buffer active_blocks;  // uint per block, only with blocks
  };
  Group& group(ParameterGroup handle);
  const Group& group(ParameterGroup handle) const;
  void record_group_step(gpu::Recorder& recorder, const Group& g);

  gpu::Context& context_;
  ParameterStore& store_;
  gpu::KernelRef<shaders::AdamPush> adam_, adam_vec4_;
  std::vector<Group> groups_;
  std::map<std::string, size_t, std::less<>> index_;
  gpu::Buffer stand_in_;  // bound as the active flags of groups without blocks, never read
};

}  // namespace slaim::field
