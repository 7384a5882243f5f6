#include "slaim/field/adam.hpp"

#include <cmath>
#include <stdexcept>

#include "slaim/gpu/context.hpp"

namespace slaim::field {
namespace {

constexpr uint32_t kAdamGroupSize = 256;

}  // namespace

Adam::Adam(gpu::Context& context, ParameterStore& store)
    : context_(context),
      store_(store),
      adam_(context.kernel<shaders::AdamPush>({"adam", kAdamGroupSize})),
      adam_vec4_(context.kernel<shaders::AdamPush>({"adam_vec4", kAdamGroupSize})),
      stand_in_(context, sizeof(uint32_t), "adam stand-in") {}

void Adam::add_group(ParameterGroup handle, const AdamSettings& settings) {
  const std::string name(handle.name());
  if (index_.count(name)) throw std::invalid_argument("Adam has parameter group '" + name + "' already");
  const size_t count = store_.count(handle);
  Group g;
  g.handle = handle;
  g.settings = settings;
  if (settings.block > 0) {
    if (count % settings.block != 0 || settings.split > settings.block)
      throw std::invalid_argument("parameter group '" + name + "' of " + std::to_string(count) +
                                  " floats does not split into Adam blocks of " + std::to_string(settings.block));
    g.active_blocks = gpu::Buffer(context_, count / settings.block * sizeof(uint32_t), "adam blocks '" + name + "'");
    const std::vector<uint32_t> all(count / settings.block, 1u);
    g.active_blocks.upload(all.data(), all.size() * sizeof(uint32_t));
  }
  index_[name] = groups_.size();
  groups_.push_back(std::move(g));
}

bool Adam::has_group(ParameterGroup handle) const { return index_.find(handle.name()) != index_.end(); }

Adam::Group& Adam::group(ParameterGroup handle) {
  auto it = index_.find(handle.name());
  if (it == index_.end()) throw std::invalid_argument("Adam has no parameter group '" + std::string(handle.name()) + "'");
  return groups_[it->second];
}
const Adam::Group& Adam::group(ParameterGroup handle) const { return const_cast<Adam*>(this)->group(handle); }

const AdamSettings& Adam::settings(ParameterGroup handle) const { return group(handle).settings; }
void Adam::set_learning_rate(ParameterGroup handle, float learning_rate) {
  group(handle).settings.learning_rate = learning_rate;
}
void Adam::set_learning_rates(ParameterGroup handle, float learning_rate, float tail_learning_rate) {
  AdamSettings& settings = group(handle).settings;
  settings.learning_rate = learning_rate;
  settings.tail_learning_rate = tail_learning_rate;
}
void Adam::set_epsilon(ParameterGroup handle, float epsilon) { group(handle).settings.epsilon = epsilon; }
void Adam::set_frozen(ParameterGroup handle, bool frozen) { group(handle).frozen = frozen; }
bool Adam::frozen(ParameterGroup handle) const { return group(handle).frozen; }

void Adam::set_active_blocks(ParameterGroup handle, const std::vector<bool>& active) {
  Group& g = group(handle);
  if (g.settings.block == 0)
    throw std::invalid_argument("parameter group '" + std::string(handle.name()) + "' has no Adam blocks");
  std::vector<uint32_t> flags(g.active_blocks.size() / sizeof(uint32_t), 0u);
  if (active.size() > flags.size())
    throw std::invalid_argument("parameter group '" + std::string(handle.name()) + "' has " +
                                std::to_string(flags.size()) + " Adam blocks, got flags for " +
                                std::to_string(active.size()));
  for (size_t b = 0; b < active.size(); ++b) flags[b] = active[b] ? 1u : 0u;
  g.active_blocks.upload(flags.data(), flags.size() * sizeof(uint32_t));
}

void Adam::record_group_step(gpu::Recorder& recorder, const Group& g) {
  const uint64_t steps = store_.optimiser_steps(g.handle) + 1;
  store_.set_optimiser_steps(g.handle, steps);
  const AdamSettings& s = g.settings;
  shaders::AdamPush push{};
  push.count = static_cast<uint32_t>(store_.count(g.handle));
  push.learning_rate = s.learning_rate;
  push.beta1 = s.beta1;
  push.beta2 = s.beta2;
  push.epsilon = s.epsilon;
  push.l2 = s.l2;
  push.bias_correction1 = static_cast<float>(1.0 - std::pow(double(s.beta1), double(steps)));
  push.bias_correction2 = static_cast<float>(1.0 - std::pow(double(s.beta2), double(steps)));
  push.skip_zero_gradients = s.skip_zero_gradients ? 1u : 0u;
  push.block = s.block;
  push.split = s.split;
  push.tail_learning_rate = s.tail_learning_rate;
  const gpu::BufferRange active = s.block > 0 ? g.active_blocks.range() : stand_in_.range();
  // adam_vec4 counts in vec4s.
  const bool four_an_invocation = s.block == 0 && push.count % 4 == 0;
  if (four_an_invocation) push.count /= 4;
  recorder.dispatch_items(four_an_invocation ? adam_vec4_ : adam_,
                          {store_.parameters(g.handle), store_.gradients(g.handle), store_.first_moments(g.handle),
                           store_.second_moments(g.handle), active},
                          push, push.count);
}

void Adam::record_step(gpu::Recorder& recorder) {
  for (const Group& g : groups_)
    if (!g.frozen) record_group_step(recorder, g);
}

void Adam::record_step(gpu::Recorder& recorder, std::span<const ParameterGroup> handles) {
  for (ParameterGroup handle : handles) {
    const Group& g = group(handle);
    if (!g.frozen) record_group_step(recorder, g);
  }
}

void Adam::record_step(gpu::Recorder& recorder, ParameterGroup handle) { record_step(recorder, {&handle, 1}); }

void Adam::reset(ParameterGroup handle) {
  group(handle);  // throws for a group this optimiser lacks
  store_.clear_optimiser_state(handle);
}

}  // namespace slaim::field
