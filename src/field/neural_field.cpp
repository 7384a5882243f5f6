#include "slaim/field/neural_field.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <stdexcept>
#include <string>

#include "slaim/gpu/context.hpp"
#include "slaim/gpu/error.hpp"
#include "slaim/gpu/limits.hpp"
#include "slaim/shaders/field.h"

namespace slaim::field {
namespace {

constexpr uint32_t kMlpGroupSize = 64;
// Samples per invocation of the decoders. Measured on lavapipe (a mapping iteration of the
// benchmark): forward 4 -> 8 took 45 to 71 ms, backward 4 -> 8 took 58 to 48 ms.
constexpr uint32_t kMlpForwardSamples = 4;
constexpr uint32_t kMlpBackwardSamples = 8;
constexpr uint32_t kReduceGroupSize = 64;
constexpr uint32_t kWeightGradGroupSize = 64;
// Indirect-argument slots of a workspace, one per items-per-workgroup in use.
enum ArgsSlot { kArgsEncodeBackward = 0, kArgsMlpForward = 1, kArgsWeightGrad = 2, kArgsMlpBackward = 3, kArgsSlots = 4 };
// Items one workgroup of each slot's kernels takes; the hash-grid backward's depends on the device.
constexpr uint32_t kItemsPerGroup[kArgsSlots] = {0, kMlpGroupSize * kMlpForwardSamples,
                                                 SLAIM_FIELD_WEIGHT_GRAD_CHUNK, kMlpGroupSize * kMlpBackwardSamples};

void require(bool ok, const std::string& message) {
  if (!ok) throw std::invalid_argument(message);
}

VkFormat table_format(uint32_t features) {
  switch (features) {
    case 1: return VK_FORMAT_R32_SFLOAT;
    case 2: return VK_FORMAT_R32G32_SFLOAT;
    case 4: return VK_FORMAT_R32G32B32A32_SFLOAT;
  }
  throw std::invalid_argument("hash grid features_per_level must be 1, 2 or 4, got " + std::to_string(features));
}

std::vector<float> uniform_values(size_t count, float limit, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> uniform(-limit, limit);
  std::vector<float> values(count);
  for (float& v : values) v = uniform(rng);
  return values;
}

std::vector<float> xavier_layers(const std::vector<std::pair<uint32_t, uint32_t>>& layers, uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<float> values;
  for (auto [outputs, inputs] : layers) {
    std::uniform_real_distribution<float> uniform(-1.0f, 1.0f);
    float limit = std::sqrt(6.0f / float(inputs + outputs));
    for (uint32_t i = 0; i < outputs * inputs; ++i) values.push_back(limit * uniform(rng));
  }
  return values;
}

gpu::BufferRange uniform_range(gpu::BufferRange range) {
  // The store's sections are 256-aligned, so rounding up to whole vec4s stays inside it.
  range.size = (range.size + 15) / 16 * 16;
  return range;
}

// The float with the upper 12 of value's 24 significant bits, so that value - result is exact
// and both halves multiply a 12-bit number without rounding.
float split_high_bits(float value) {
  uint32_t bits;
  std::memcpy(&bits, &value, 4);
  bits &= ~uint32_t(0xFFF);
  float high;
  std::memcpy(&high, &bits, 4);
  return high;
}

// Per-sample activations and their gradients, four floats a texel (every width is a multiple of 4).
gpu::BufferRange vec4_texels(gpu::BufferRange range) { return range.as_texels(VK_FORMAT_R32G32B32A32_SFLOAT); }
gpu::BufferRange vec4_texels(const gpu::Buffer& buffer) { return vec4_texels(buffer.range()); }
gpu::BufferRange uvec4_texels(const gpu::Buffer& buffer) { return buffer.range().as_texels(VK_FORMAT_R32G32B32A32_UINT); }

uint32_t vec4_count(size_t floats) { return static_cast<uint32_t>((floats + 3) / 4); }

// Set to true to end every field kernel with a labelled recorder timestamp (the per-kernel
// breakdown `slaim bench field` prints); off, recordings carry no extra commands.
constexpr bool kKernelTimestamps = false;
void mark(gpu::Recorder& recorder, const char* label) {
  if constexpr (kKernelTimestamps) recorder.timestamp(label);
}

}  // namespace

void validate(const HashGridConfig& c) {
  require(c.levels >= 1 && c.levels <= SLAIM_FIELD_MAX_LEVELS,
          "hash grid levels must be 1.." + std::to_string(SLAIM_FIELD_MAX_LEVELS) + ", got " + std::to_string(c.levels));
  table_format(c.features_per_level);
  require(c.log2_table_size >= 3 && c.log2_table_size <= 24,
          "hash grid log2_table_size must be 3..24, got " + std::to_string(c.log2_table_size));
  require(c.base_resolution >= 2, "hash grid base_resolution must be at least 2, got " + std::to_string(c.base_resolution));
  require(c.levels * c.features_per_level % 4 == 0,
          "hash grid levels x features_per_level must be a multiple of 4 (the field's kernels move features four at a "
          "time), got " + std::to_string(c.levels) + " x " + std::to_string(c.features_per_level));
  require(c.finest_resolution >= c.base_resolution,
          "hash grid finest_resolution (" + std::to_string(c.finest_resolution) + ") must be at least base_resolution (" +
              std::to_string(c.base_resolution) + ")");
}

void validate(const FieldConfig& c) {
  validate(c.grid);
  // The kernels move activations four floats at a time.
  auto width = [](uint32_t value, uint32_t low, uint32_t high) { return value >= low && value <= high && value % 4 == 0; };
  require(width(c.geometry_hidden, 4, 128), "field geometry_hidden must be a multiple of 4 in 4..128, got " +
                                                std::to_string(c.geometry_hidden));
  require(width(c.geometry_outputs, 4, 64), "field geometry_outputs must be a multiple of 4 in 4..64, got " +
                                                std::to_string(c.geometry_outputs));
  require(width(c.colour_hidden, 4, 128), "field color_hidden must be a multiple of 4 in 4..128, got " +
                                              std::to_string(c.colour_hidden));
}

std::vector<GridLevel> grid_levels(const HashGridConfig& config) {
  validate(config);
  std::vector<GridLevel> levels(config.levels);
  double growth = config.levels > 1 ? std::exp(std::log(double(config.finest_resolution) / config.base_resolution) /
                                               double(config.levels - 1))
                                    : 1.0;
  uint64_t table = uint64_t(1) << config.log2_table_size;
  uint32_t offset = 0;
  for (uint32_t l = 0; l < config.levels; ++l) {
    GridLevel& level = levels[l];
    level.scale = static_cast<float>(config.base_resolution * std::pow(growth, double(l)) - 1.0);
    level.resolution = static_cast<uint32_t>(std::ceil(double(level.scale))) + 1;
    uint64_t dense = uint64_t(level.resolution) * level.resolution * level.resolution;
    uint64_t size = std::min<uint64_t>((dense + 7) / 8 * 8, table);
    level.size = static_cast<uint32_t>(size);
    level.hashed = dense > size;
    level.offset = offset;
    offset += level.size;
  }
  return levels;
}

size_t hash_grid_parameter_count(const HashGridConfig& config) {
  auto levels = grid_levels(config);
  return size_t(levels.back().offset + levels.back().size) * config.features_per_level;
}
size_t geometry_parameter_count(const FieldConfig& c) {
  return size_t(c.geometry_hidden) * c.grid.levels * c.grid.features_per_level + size_t(c.geometry_outputs) * c.geometry_hidden;
}
size_t colour_parameter_count(const FieldConfig& c) {
  return size_t(c.colour_hidden) * (c.geometry_outputs - 1) + 3 * size_t(c.colour_hidden);
}
std::vector<float> initial_hash_grid(const HashGridConfig& config) {
  return uniform_values(hash_grid_parameter_count(config), 1e-4f, config.seed);
}
std::vector<float> initial_geometry_mlp(const FieldConfig& c) {
  return xavier_layers({{c.geometry_hidden, c.grid.levels * c.grid.features_per_level}, {c.geometry_outputs, c.geometry_hidden}},
                       c.grid.seed + 1);
}
std::vector<float> initial_colour_mlp(const FieldConfig& c) {
  return xavier_layers({{c.colour_hidden, c.geometry_outputs - 1}, {3, c.colour_hidden}}, c.grid.seed + 2);
}

// ---------------------------------------------------------------------------------------------
HashGrid::HashGrid(gpu::Context& context, const HashGridConfig& config)
    : context_(context),
      config_(config),
      levels_(context, sizeof(shaders::FieldLevel) * SLAIM_FIELD_MAX_LEVELS, "hash grid levels"),
      backward_walk_(context.caps().device_type == VK_PHYSICAL_DEVICE_TYPE_CPU ? 64 : 16) {
  std::vector<shaders::FieldLevel> uniform(SLAIM_FIELD_MAX_LEVELS);
  auto levels = grid_levels(config);
  uint64_t entries = uint64_t(levels.back().offset) + levels.back().size;
  if (entries > context.caps().max_texel_buffer_elements)
    throw gpu::UnsupportedError("hash grid of " + std::to_string(entries) + " entries exceeds the device's " +
                                std::to_string(context.caps().max_texel_buffer_elements) + " texel-buffer elements");
  for (size_t l = 0; l < levels.size(); ++l) {
    float scale_hi = split_high_bits(levels[l].scale);
    uniform[l] = {levels[l].scale, levels[l].resolution, levels[l].offset,  levels[l].size,
                  levels[l].hashed ? 1u : 0u, scale_hi, levels[l].scale - scale_hi, 0};
  }
  levels_.upload(uniform);
}

gpu::BufferRange HashGrid::table_texels(gpu::BufferRange table) const {
  return table.as_texels(table_format(config_.features_per_level));
}

void HashGrid::record_forward(gpu::Recorder& recorder, gpu::BufferRange table, gpu::BufferRange positions,
                              gpu::BufferRange count, gpu::BufferRange args, gpu::BufferRange features) const {
  if (!encode_)
    encode_ = context_.kernel<shaders::FieldEncodePush>(
        {"field_encode", kGroupSize,
         {{SLAIM_FIELD_SPEC_LEVELS, config_.levels}, {SLAIM_FIELD_SPEC_FEATURES, config_.features_per_level}}});
  shaders::FieldEncodePush push{config_.max_active_level, output_width(),
                                static_cast<uint32_t>(features.size / (sizeof(float) * output_width()))};
  recorder.dispatch_indirect(encode_, {levels_.range(), table_texels(table), count,
                                       positions.as_texels(VK_FORMAT_R32G32B32A32_SFLOAT), vec4_texels(features)},
                             push, args);
}

void HashGrid::set_backward_walk(uint32_t samples) {
  if (samples == 0) throw std::invalid_argument("hash grid backward: a walk needs at least one sample");
  if (samples == backward_walk_) return;
  backward_walk_ = samples;
  encode_backward_ = {};
}

gpu::KernelRef<shaders::FieldEncodePush> HashGrid::encode_backward_kernel(bool table_gradients, bool position_gradients,
                                                                         bool indexed) const {
  auto& kernel = encode_backward_[(table_gradients ? 1 : 0) + (position_gradients ? 2 : 0) + (indexed ? 4 : 0)];
  if (!kernel)
    kernel = context_.kernel<shaders::FieldEncodePush>(
        {context_.atomic_variant("field_encode_backward"),
         kBackwardInvocations,
         {{SLAIM_FIELD_SPEC_LEVELS, config_.levels},
          {SLAIM_FIELD_SPEC_FEATURES, config_.features_per_level},
          {SLAIM_FIELD_SPEC_TABLE_GRADIENTS, table_gradients ? 1u : 0u},
          {SLAIM_FIELD_SPEC_POSITION_GRADIENTS, position_gradients ? 1u : 0u},
          {SLAIM_FIELD_SPEC_ENCODE_SAMPLES, backward_walk_},
          {SLAIM_FIELD_SPEC_INDEXED, indexed ? 1u : 0u}}});
  return kernel;
}

void HashGrid::record_backward(gpu::Recorder& recorder, gpu::BufferRange table, gpu::BufferRange positions,
                               gpu::BufferRange count, gpu::BufferRange args, gpu::BufferRange feature_gradients,
                               std::optional<gpu::BufferRange> table_gradients,
                               std::optional<gpu::BufferRange> position_gradients,
                               std::optional<gpu::BufferRange> sample_index) const {
  if (!table_gradients && !position_gradients)
    throw std::invalid_argument("hash grid backward needs table gradients, position gradients or both");
  shaders::FieldEncodePush push{config_.max_active_level, output_width(),
                                static_cast<uint32_t>(feature_gradients.size / (sizeof(float) * output_width()))};
  // The unused output binds a harmless stand-in: the kernel never touches it.
  gpu::BufferRange stand_in = levels_.range();
  recorder.dispatch_indirect(
      encode_backward_kernel(table_gradients.has_value(), position_gradients.has_value(), sample_index.has_value()),
      {levels_.range(), table_texels(table), count, positions.as_texels(VK_FORMAT_R32G32B32A32_SFLOAT),
       feature_gradients.as_texels(table_format(config_.features_per_level)), table_gradients.value_or(stand_in),
       position_gradients.value_or(stand_in), sample_index.value_or(count).as_texels(VK_FORMAT_R32_UINT)},
      push, args);
}

// ---------------------------------------------------------------------------------------------
NeuralField::NeuralField(gpu::Context& context, const FieldConfig& config, ParameterStore& store)
    : context_(context), config_(config), store_(store), grid_(context, config.grid), primitives_(context) {
  validate(config);
  const std::pair<ParameterGroup, size_t> groups[] = {{kHashGrid, hash_grid_parameter_count(config.grid)},
                                                      {kGeometryMlp, geometry_parameter_count(config)},
                                                      {kColourMlp, colour_parameter_count(config)}};
  for (auto [group, size] : groups) {
    if (store.has_group(group)) {
      if (store.count(group) != size)
        throw std::invalid_argument("parameter group '" + std::string(group.name()) + "' holds " +
                                    std::to_string(store.count(group)) + " floats; this field needs " + std::to_string(size));
      continue;
    }
    store.add_group(group, group == kHashGrid      ? initial_hash_grid(config.grid)
                           : group == kGeometryMlp ? initial_geometry_mlp(config)
                                                   : initial_colour_mlp(config));
  }
  for (size_t bytes : {geometry_parameter_count(config) * 4, colour_parameter_count(config) * 4})
    if (vec4_count(bytes / 4) * 16 > context.caps().max_uniform_buffer_range)
      throw gpu::UnsupportedError("decoder weights of " + std::to_string(bytes) + " bytes exceed the device's uniform buffer range");
}

void add_field_groups(Adam& adam, float learning_rate) {
  for (ParameterGroup group : kFieldGroups) {
    AdamSettings settings;
    settings.learning_rate = learning_rate;
    settings.skip_zero_gradients = group == kHashGrid;
    adam.add_group(group, settings);
  }
}

void NeuralField::set_max_active_level(uint32_t level) {
  config_.grid.max_active_level = level;
  grid_.set_max_active_level(level);
}

gpu::KernelRef<shaders::FieldMlpPush>& NeuralField::mlp_kernel(gpu::KernelRef<shaders::FieldMlpPush>& kernel,
                                                                const char* shader, uint32_t samples, MlpKernelKind kind,
                                                                bool indexed) {
  if (!kernel)
    kernel = context_.kernel<shaders::FieldMlpPush>({shader, kMlpGroupSize, mlp_specialization(samples, kind, indexed)});
  return kernel;
}

shaders::FieldMlpPush NeuralField::mlp_push(const Workspace& workspace) const {
  return {workspace.max_samples(), config_.grid.max_active_level};
}

std::vector<gpu::SpecializationConstant> NeuralField::mlp_specialization(uint32_t samples, MlpKernelKind kind,
                                                                         bool indexed) const {
  std::vector<gpu::SpecializationConstant> constants = {
      {SLAIM_MLP_SPEC_INPUTS, grid_.output_width()},
          {SLAIM_MLP_SPEC_GEOMETRY_HIDDEN, config_.geometry_hidden},
          {SLAIM_MLP_SPEC_GEOMETRY_OUTPUTS, config_.geometry_outputs},
          {SLAIM_MLP_SPEC_COLOUR_HIDDEN, config_.colour_hidden},
          {SLAIM_MLP_SPEC_SAMPLES, samples},
          {SLAIM_MLP_SPEC_GEOMETRY_VEC4, vec4_count(geometry_parameter_count(config_))},
      {SLAIM_MLP_SPEC_COLOUR_VEC4, vec4_count(colour_parameter_count(config_))}};
  if (kind == MlpKernelKind::backward || kind == MlpKernelKind::backward_through_encoding)
    constants.push_back({SLAIM_MLP_SPEC_INDEXED, indexed ? 1u : 0u});
  if (kind == MlpKernelKind::forward || kind == MlpKernelKind::backward_through_encoding)
    constants.push_back({SLAIM_MLP_SPEC_GRID_FEATURES, config_.grid.features_per_level});
  return constants;
}

NeuralField::Workspace NeuralField::make_workspace(uint32_t max_samples, WorkspaceUse use) const {
  if (max_samples == 0) throw std::invalid_argument("field workspace needs room for at least one sample");
  Workspace w;
  w.max_samples_ = max_samples;
  w.use_ = use;
  w.args = gpu::Buffer(context_, kArgsSlots * gpu::kBindingAlignment, "field indirect args");
  if (use == WorkspaceUse::rendering) return w;
  const VkDeviceSize n = max_samples;
  const uint32_t widest = std::max({grid_.output_width(), config_.geometry_hidden, config_.colour_hidden});
  gpu::check_device_demands(context_.caps(), {{"the field's workspace for " + std::to_string(n) + " samples x " +
                                                    std::to_string(widest) + " values",
                                                uint64_t(n) * widest * 4, uint64_t(n) * widest, 8}});
  auto make = [&](VkDeviceSize floats, const char* name) { return gpu::Buffer(context_, floats * 4, name); };
  w.features = make(n * grid_.output_width(), "field features");
  w.hidden1 = make(n * config_.geometry_hidden, "field hidden1");
  w.geometry_out = make(n * config_.geometry_outputs, "field geometry out");
  w.hidden2 = make(n * config_.colour_hidden, "field hidden2");
  w.grad_hidden1 = make(n * config_.geometry_hidden, "field grad hidden1");
  w.grad_geometry_out = make(n * config_.geometry_outputs, "field grad geometry out");
  w.grad_hidden2 = make(n * config_.colour_hidden, "field grad hidden2");
  w.grad_colour = make(n * 4, "field grad color");
  w.grad_features = make(n * grid_.output_width(), "field grad features");
  w.colour_and_o0 = make(n * 4, "field colour and o0");
  w.relu_masks = make(n * 8, "field relu masks");
  VkDeviceSize chunks = (n + SLAIM_FIELD_WEIGHT_GRAD_CHUNK - 1) / SLAIM_FIELD_WEIGHT_GRAD_CHUNK;
  w.partials = make(chunks * (geometry_parameter_count(config_) + colour_parameter_count(config_)), "field weight partials");
  return w;
}

gpu::BufferRange NeuralField::args_range(const Workspace& workspace, int which) const {
  return workspace.args.range(which * gpu::kBindingAlignment, 3 * sizeof(uint32_t));
}

void NeuralField::record_args(gpu::Recorder& recorder, Workspace& workspace, gpu::BufferRange count,
                              std::initializer_list<int> slots) const {
  for (int slot : slots)
    primitives_.dispatch_args(recorder, count, 0, slot == kArgsEncodeBackward ? grid_.backward_group_size() : kItemsPerGroup[slot],
                              args_range(workspace, slot));
}

void NeuralField::record_forward(gpu::Recorder& recorder, Workspace& w, gpu::BufferRange positions, gpu::BufferRange count,
                                 gpu::BufferRange density, gpu::BufferRange rgb, ParameterGradients backward) {
  if (w.use_ == WorkspaceUse::rendering)
    throw std::logic_error("a field forward pass for a backward one on a rendering workspace (record_colour keeps nothing)");
  record_args(recorder, w, count, {kArgsMlpForward});
  mark(recorder, "args");
  const gpu::BufferRange geometry = uniform_range(store_.parameters(kGeometryMlp));
  const gpu::BufferRange colour = uniform_range(store_.parameters(kColourMlp));
  const gpu::BufferRange table = grid_.table_texels(store_.parameters(kHashGrid));
  const gpu::BufferRange points = vec4_texels(positions);
  if (backward == ParameterGradients::compute) {
    recorder.dispatch_indirect(mlp_kernel(mlp_forward_, "field_mlp_forward", kMlpForwardSamples, MlpKernelKind::forward),
                               {geometry, colour, count, points, density, rgb, vec4_texels(w.hidden1),
                                vec4_texels(w.geometry_out), vec4_texels(w.hidden2), vec4_texels(w.features),
                                grid_.levels(), table},
                               mlp_push(w), args_range(w, kArgsMlpForward));
  } else {
    recorder.dispatch_indirect(
        mlp_kernel(mlp_forward_masks_, "field_mlp_forward_masks", kMlpForwardSamples, MlpKernelKind::forward),
        {geometry, colour, count, points, density, rgb, vec4_texels(w.colour_and_o0), uvec4_texels(w.relu_masks),
         grid_.levels(), table},
        mlp_push(w), args_range(w, kArgsMlpForward));
  }
  w.saved_for_ = backward;
  mark(recorder, "mlp forward");
}

void NeuralField::record_colour(gpu::Recorder& recorder, Workspace& w, gpu::BufferRange positions, gpu::BufferRange count,
                                gpu::BufferRange density, gpu::BufferRange rgb) {
  w.saved_for_.reset();
  record_args(recorder, w, count, {kArgsMlpForward});
  recorder.dispatch_indirect(
      mlp_kernel(mlp_forward_colour_, "field_mlp_forward_colour", kMlpForwardSamples, MlpKernelKind::forward),
      {uniform_range(store_.parameters(kGeometryMlp)), uniform_range(store_.parameters(kColourMlp)), count,
       vec4_texels(positions), density, rgb, grid_.levels(), grid_.table_texels(store_.parameters(kHashGrid))},
      mlp_push(w), args_range(w, kArgsMlpForward));
  mark(recorder, "mlp forward");
}

void NeuralField::record_density(gpu::Recorder& recorder, Workspace& w, gpu::BufferRange positions, gpu::BufferRange count,
                                 gpu::BufferRange density) {
  w.saved_for_.reset();
  record_args(recorder, w, count, {kArgsMlpForward});
  recorder.dispatch_indirect(mlp_kernel(mlp_density_, "field_mlp_density", kMlpForwardSamples, MlpKernelKind::forward),
                             {uniform_range(store_.parameters(kGeometryMlp)), uniform_range(store_.parameters(kColourMlp)),
                              count, vec4_texels(positions), density, grid_.levels(),
                              grid_.table_texels(store_.parameters(kHashGrid))},
                             mlp_push(w), args_range(w, kArgsMlpForward));
}

void NeuralField::record_backward(gpu::Recorder& recorder, Workspace& w, gpu::BufferRange positions, gpu::BufferRange count,
                                  gpu::BufferRange grad_density, gpu::BufferRange grad_rgb,
                                  ParameterGradients parameter_gradients,
                                  std::optional<gpu::BufferRange> position_gradients,
                                  std::optional<gpu::BufferRange> sample_index) {
  const bool train_decoders = parameter_gradients == ParameterGradients::compute;
  const bool train_grid = parameter_gradients != ParameterGradients::skip;
  const bool indexed = sample_index.has_value();
  if (indexed && sample_index->size % 16 != 0)
    throw std::invalid_argument("field backward: the sample index range must be whole 16-byte texels, got " +
                                std::to_string(sample_index->size) + " bytes");
  // The unused index binds a harmless stand-in: the kernels never read it.
  const gpu::BufferRange index = sample_index.value_or(count).as_texels(VK_FORMAT_R32_UINT);
  if (!train_grid && !position_gradients) return;
  if (!w.saved_for_)
    throw std::logic_error("field backward after a forward pass that kept nothing (record_colour or record_density)");
  if (train_decoders && *w.saved_for_ != ParameterGradients::compute)
    throw std::logic_error("field backward with parameter gradients after a forward pass that kept only the ReLU masks");
  const gpu::BufferRange geometry = uniform_range(store_.parameters(kGeometryMlp));
  const gpu::BufferRange colour = uniform_range(store_.parameters(kColourMlp));
  const bool masks_only = *w.saved_for_ != ParameterGradients::compute;
  if (masks_only && !train_grid) {
    // A network held fixed: the decoders and the encoding backward in one kernel, to the
    // position gradients (the only output wanted: no parameter gradients, so position_gradients is
    // given).
    record_args(recorder, w, count, {kArgsMlpBackward});
    recorder.dispatch_indirect(mlp_kernel(mlp_backward_masks_[indexed], "field_mlp_backward_masks", kMlpBackwardSamples,
                                          MlpKernelKind::backward_through_encoding, indexed),
                               {geometry, colour, count, grad_density.as_texels(VK_FORMAT_R32_SFLOAT), vec4_texels(grad_rgb),
                                vec4_texels(w.colour_and_o0), uvec4_texels(w.relu_masks), *position_gradients, index,
                                grid_.levels(), grid_.table_texels(store_.parameters(kHashGrid)), vec4_texels(positions)},
                               mlp_push(w), args_range(w, kArgsMlpBackward));
    mark(recorder, "mlp and encode backward");
    return;
  }
  if (train_decoders) record_args(recorder, w, count, {kArgsMlpBackward, kArgsWeightGrad, kArgsEncodeBackward});
  else record_args(recorder, w, count, {kArgsMlpBackward, kArgsEncodeBackward});
  if (masks_only) {
    // Decoders held fixed under a trained hash grid: their backward needs only the masks, and
    // no layer's gradients are kept for weight gradients.
    recorder.dispatch_indirect(mlp_kernel(mlp_backward_masks_features_[indexed], "field_mlp_backward_masks_features",
                                          kMlpBackwardSamples, MlpKernelKind::backward, indexed),
                               {geometry, colour, count, grad_density.as_texels(VK_FORMAT_R32_SFLOAT), vec4_texels(grad_rgb),
                                vec4_texels(w.colour_and_o0), uvec4_texels(w.relu_masks), vec4_texels(w.grad_features),
                                index},
                               mlp_push(w), args_range(w, kArgsMlpBackward));
  } else {
    recorder.dispatch_indirect(mlp_kernel(mlp_backward_[indexed], "field_mlp_backward", kMlpBackwardSamples,
                                          MlpKernelKind::backward, indexed),
                               {geometry, colour, count, grad_density.as_texels(VK_FORMAT_R32_SFLOAT), vec4_texels(grad_rgb),
                                vec4_texels(w.hidden1), vec4_texels(w.geometry_out), vec4_texels(w.hidden2),
                                vec4_texels(w.grad_hidden1), vec4_texels(w.grad_geometry_out), vec4_texels(w.grad_hidden2),
                                vec4_texels(w.grad_colour), index},
                               mlp_push(w), args_range(w, kArgsMlpBackward));
    recorder.dispatch_indirect(mlp_kernel(mlp_backward_inputs_, "field_mlp_backward_inputs", kMlpBackwardSamples,
                                          MlpKernelKind::backward_inputs),
                               {geometry, colour, count, vec4_texels(w.grad_hidden1), vec4_texels(w.grad_features)},
                               mlp_push(w), args_range(w, kArgsMlpBackward));
  }
  mark(recorder, "mlp backward");

  if (train_decoders) {
    const uint32_t in = grid_.output_width(), gh = config_.geometry_hidden, go = config_.geometry_outputs,
                   ch = config_.colour_hidden;
    const uint32_t geometry_count = static_cast<uint32_t>(geometry_parameter_count(config_));
    const uint32_t stride = geometry_count + static_cast<uint32_t>(colour_parameter_count(config_));
    auto& weight_grad = weight_grad_[indexed];
    if (!weight_grad)
      weight_grad = context_.kernel<shaders::FieldWeightGradPush>(
          {"field_weight_grad", kWeightGradGroupSize, {{SLAIM_WEIGHT_GRAD_SPEC_INDEXED, indexed ? 1u : 0u}}});
    if (!weight_reduce_)
      weight_reduce_ = context_.kernel<shaders::FieldWeightReducePush>({"field_weight_grad_reduce", kReduceGroupSize});
    // Four items' sample indices a texel (the range is whole texels, checked above).
    const gpu::BufferRange index4 =
        indexed ? sample_index->as_texels(VK_FORMAT_R32G32B32A32_UINT) : uvec4_texels(w.relu_masks);
    auto layer = [&](const gpu::Buffer& out_grad, const gpu::Buffer& input, shaders::FieldWeightGradPush push) {
      push.group_stride = stride;
      push.max_samples = w.max_samples();
      recorder.dispatch_indirect(weight_grad,
                                 {count, vec4_texels(out_grad), vec4_texels(input), w.partials, index4},
                                 push, args_range(w, kArgsWeightGrad));
      mark(recorder, "weight grad layer");
    };
    layer(w.grad_hidden1, w.features, {gh, in, gh, in, 0, 0});
    layer(w.grad_geometry_out, w.hidden1, {go, gh, go, gh, 0, gh * in});
    recorder.dispatch_items(weight_reduce_, {count, w.partials, store_.gradients(kGeometryMlp)},
                            shaders::FieldWeightReducePush{geometry_count, stride, 0, w.max_samples()}, geometry_count);
    mark(recorder, "weight grad reduce");
    layer(w.grad_hidden2, w.geometry_out, {ch, go - 1, ch, go, 1, geometry_count});
    layer(w.grad_colour, w.hidden2, {3, ch, 4, ch, 0, geometry_count + ch * (go - 1)});
    const uint32_t colour_count = stride - geometry_count;
    recorder.dispatch_items(weight_reduce_, {count, w.partials, store_.gradients(kColourMlp)},
                            shaders::FieldWeightReducePush{colour_count, stride, geometry_count, w.max_samples()},
                            colour_count);
    mark(recorder, "weight grad reduce");
  }

  std::optional<gpu::BufferRange> table_gradients;
  if (train_grid) table_gradients = store_.gradients(kHashGrid);
  grid_.record_backward(recorder, store_.parameters(kHashGrid), positions, count, args_range(w, kArgsEncodeBackward),
                        w.grad_features, table_gradients, position_gradients, sample_index);
  mark(recorder, "encode backward");
}

}  // namespace slaim::field
