#pragma once
#include <array>
#include <cstdint>
#include <initializer_list>
#include <optional>
#include <vector>

#include "slaim/field/adam.hpp"
#include "slaim/field/parameter_store.hpp"
#include "slaim/gpu/buffer.hpp"
#include "slaim/gpu/primitives.hpp"
#include "slaim/gpu/recorder.hpp"
#include "slaim/shaders/field.h"

namespace slaim::field {

struct HashGridConfig {
  uint32_t levels = 16, features_per_level = 2, log2_table_size = 16, base_resolution = 16;
  uint32_t finest_resolution = 512;  // per scene; b = exp(ln(Rmax/Rmin)/(L-1))
  uint32_t max_active_level = 16;    // MG variant: levels >= this contribute zeros
  uint32_t seed = 1;
};

struct FieldConfig {
  HashGridConfig grid;
  uint32_t geometry_hidden = 32, geometry_outputs = 16, colour_hidden = 32;
};

// One level of the grid as both the device and the reference use it (instant-ngp layout:
// a level holds min(res^3 rounded up to 8, 2^T) entries of F floats, levels back to back).
struct GridLevel {
  float scale = 0;          // s_l = R_min * b^l - 1, rounded to float once
  uint32_t resolution = 0;  // ceil(s_l) + 1
  uint32_t offset = 0;      // first entry
  uint32_t size = 0;        // entries
  bool hashed = false;      // res^3 > 2^T
};
std::vector<GridLevel> grid_levels(const HashGridConfig& config);
// Throws std::invalid_argument naming the setting that is out of range.
void validate(const HashGridConfig& config);
void validate(const FieldConfig& config);

// The three parameter groups of a field, with their sizes and seeded initial values.
size_t hash_grid_parameter_count(const HashGridConfig& config);
size_t geometry_parameter_count(const FieldConfig& config);
size_t colour_parameter_count(const FieldConfig& config);
std::vector<float> initial_hash_grid(const HashGridConfig& config);  // uniform in [-1e-4, 1e-4]
std::vector<float> initial_geometry_mlp(const FieldConfig& config);  // Xavier uniform
std::vector<float> initial_colour_mlp(const FieldConfig& config);

// The multiresolution hash-grid encoding on the device.
class HashGrid {
 public:
  HashGrid(gpu::Context& context, const HashGridConfig& config);

  const HashGridConfig& config() const { return config_; }
  uint32_t output_width() const { return config_.levels * config_.features_per_level; }
  void set_max_active_level(uint32_t level) { config_.max_active_level = level; }
  static constexpr uint32_t kGroupSize = 64;  // samples per workgroup of the forward (for the indirect args)
  // Samples one invocation of the backward walks, one level after the other: their table
  // contributions are summed while the walk stays among a cell's corners, so a longer walk
  // scatters less but leaves fewer invocations to run side by side. On a CPU device (lavapipe)
  // the benchmark's hash-grid backward took 112 ms with the earlier walk of 8 samples, 83-85,
  // 77-78 and 72-73 ms with walks of 16, 32 and 64; a GPU, which needs many invocations in
  // flight, walks 16.
  uint32_t backward_walk() const { return backward_walk_; }
  void set_backward_walk(uint32_t samples);  // the device's choice by default
  uint32_t backward_group_size() const { return kBackwardInvocations * backward_walk_; }  // samples per workgroup
  // What a kernel that encodes its own inputs binds: the levels' uniform buffer
  // (FieldLevel[SLAIM_FIELD_MAX_LEVELS]) and the table as texels of features_per_level floats.
  gpu::BufferRange levels() const { return levels_.range(); }
  gpu::BufferRange table_texels(gpu::BufferRange table) const;

  // features float[n][output_width()] from positions vec4[n]; `args` holds the indirect group
  // counts for n / kGroupSize (gpu::Primitives::dispatch_args).
  void record_forward(gpu::Recorder& recorder, gpu::BufferRange table, gpu::BufferRange positions,
                      gpu::BufferRange count, gpu::BufferRange args, gpu::BufferRange features) const;
  // From dL/d(features): adds dL/d(table) into table_gradients and/or writes dL/d(position)
  // vec4[n]; `args` holds the indirect group counts for n / backward_group_size(). At least one of
  // the two outputs must be given. With sample_index (uint per item), item c
  // of the `count` is sample sample_index[c]: its position and position gradient sit at that
  // index, its feature gradient at c.
  void record_backward(gpu::Recorder& recorder, gpu::BufferRange table, gpu::BufferRange positions,
                       gpu::BufferRange count, gpu::BufferRange args, gpu::BufferRange feature_gradients,
                       std::optional<gpu::BufferRange> table_gradients,
                       std::optional<gpu::BufferRange> position_gradients,
                       std::optional<gpu::BufferRange> sample_index = std::nullopt) const;

 private:
  gpu::KernelRef<shaders::FieldEncodePush> encode_backward_kernel(bool table_gradients, bool position_gradients,
                                                                 bool indexed) const;

  gpu::Context& context_;
  HashGridConfig config_;
  gpu::Buffer levels_;  // FieldLevel[SLAIM_FIELD_MAX_LEVELS], a uniform buffer
  // Pipelines are built on first use (a tracker never needs table gradients) and kept.
  mutable gpu::KernelRef<shaders::FieldEncodePush> encode_;
  mutable std::array<gpu::KernelRef<shaders::FieldEncodePush>, 8> encode_backward_;  // by the three flags
  static constexpr uint32_t kBackwardInvocations = 64;
  uint32_t backward_walk_;
};

// The field's parameter groups.
inline constexpr ParameterGroup kHashGrid{"hash_grid"};
inline constexpr ParameterGroup kGeometryMlp{"geometry_mlp"};
inline constexpr ParameterGroup kColourMlp{"color_mlp"};
inline constexpr ParameterGroup kFieldGroups[] = {kHashGrid, kGeometryMlp, kColourMlp};

// Adds the field groups to an optimiser with instant-ngp's settings (sparse hash-table steps).
void add_field_groups(Adam& adam, float learning_rate);

// Which of the field's parameters a backward pass adds gradients to: none (tracking, the
// network fixed: position gradients only), the hash grid's alone (decoders held fixed, as
// local BA may hold them), or every group's (mapping).
enum class ParameterGradients { skip, hash_grid, compute };

// Hash grid + geometry MLP + colour MLP; its parameters live in the store as the groups
// kFieldGroups (added by the constructor unless present).
class NeuralField {
 public:
  NeuralField(gpu::Context& context, const FieldConfig& config, ParameterStore& store);

  const FieldConfig& config() const { return config_; }
  HashGrid& grid() { return grid_; }
  ParameterStore& store() { return store_; }
  // MG variant: levels >= level contribute zeros (and receive no gradient).
  void set_max_active_level(uint32_t level);

  // What a workspace serves: training keeps what backward passes read (about 1 KB a sample);
  // rendering serves only record_colour and record_density, which keep nothing.
  enum class WorkspaceUse { training, rendering };

  // Activations saved for backward, for up to max_samples points.
  class Workspace {
   public:
    uint32_t max_samples() const { return max_samples_; }

   private:
    friend class NeuralField;
    uint32_t max_samples_ = 0;
    WorkspaceUse use_ = WorkspaceUse::training;
    // What the last forward pass kept for a backward pass; nothing after record_colour or
    // record_density.
    std::optional<ParameterGradients> saved_for_;
    gpu::Buffer features, hidden1, geometry_out, hidden2;
    gpu::Buffer colour_and_o0, relu_masks;  // all a backward pass without parameter gradients reads
    gpu::Buffer grad_hidden1, grad_geometry_out, grad_hidden2, grad_colour, grad_features;
    gpu::Buffer partials, args;
  };
  Workspace make_workspace(uint32_t max_samples, WorkspaceUse use = WorkspaceUse::training) const;

  // positions: vec4[n] (xyz in the unit cube, w ignored); n is read on the device from `count`.
  // Outputs: density float[n] (sigma = exp(o0)), rgb vec4[n] (sigmoid rgb, w = 0).
  // `backward` says what the backward pass that follows will do: with
  // ParameterGradients::compute every layer's activations are kept for the weight gradients;
  // otherwise (decoders held fixed, or the network fixed) only the ReLU masks, the
  // colour and o0, a ninth of the memory traffic. The hash-grid features are computed in the
  // decoders' kernel; with compute they are kept too.
  void record_forward(gpu::Recorder& recorder, Workspace& workspace, gpu::BufferRange positions,
                      gpu::BufferRange count, gpu::BufferRange density, gpu::BufferRange rgb,
                      ParameterGradients backward);
  // The same outputs with nothing kept, for a rendering that no backward pass follows.
  void record_colour(gpu::Recorder& recorder, Workspace& workspace, gpu::BufferRange positions,
                     gpu::BufferRange count, gpu::BufferRange density, gpu::BufferRange rgb);
  // Density only, nothing kept.
  void record_density(gpu::Recorder& recorder, Workspace& workspace, gpu::BufferRange positions,
                      gpu::BufferRange count, gpu::BufferRange density);
  // From dL/d(density) float[n] and dL/d(rgb) vec4[n], after record_forward on the same
  // workspace and positions: adds the gradients of the field groups that
  // `parameter_gradients` names (compute needs a forward pass recorded with compute too) and,
  // when position_gradients is given, writes dL/d(position) vec4[n].
  // With sample_index (uint per item) the pass differentiates only the samples it lists: `count`
  // then counts the items, and item c is sample sample_index[c], whose position, upstream
  // gradients, saved activations and position gradient sit at that index. Samples left out
  // get no position gradient written; leaving out samples whose upstream gradients are zero
  // changes no result (the renderer's live samples, Renderer::record_live_samples). The index's
  // range is whole 16-byte texels (the weight gradients read four indices at a time).
  void record_backward(gpu::Recorder& recorder, Workspace& workspace, gpu::BufferRange positions,
                       gpu::BufferRange count, gpu::BufferRange grad_density, gpu::BufferRange grad_rgb,
                       ParameterGradients parameter_gradients, std::optional<gpu::BufferRange> position_gradients,
                       std::optional<gpu::BufferRange> sample_index = std::nullopt);

 private:
  // The indirect group counts for `count` items in the given slots of the workspace's args.
  void record_args(gpu::Recorder& recorder, Workspace& workspace, gpu::BufferRange count,
                   std::initializer_list<int> slots) const;
  gpu::BufferRange args_range(const Workspace& workspace, int which) const;
  // The decoders' kernels by the optional constants they declare: every backward kernel but
  // the input gradients' (backward_inputs) the sample index's, and those that run the hash-grid
  // encoding (every forward kernel, the backward one for a network held fixed) the grid's
  // features per level.
  enum class MlpKernelKind { forward, backward, backward_through_encoding, backward_inputs };
  std::vector<gpu::SpecializationConstant> mlp_specialization(uint32_t samples, MlpKernelKind kind, bool indexed) const;
  // `kernel`, built from `shader` on first use, each invocation on `samples` consecutive samples.
  gpu::KernelRef<shaders::FieldMlpPush>& mlp_kernel(gpu::KernelRef<shaders::FieldMlpPush>& kernel, const char* shader,
                                                     uint32_t samples, MlpKernelKind kind, bool indexed = false);
  shaders::FieldMlpPush mlp_push(const Workspace& workspace) const;

  gpu::Context& context_;
  FieldConfig config_;
  ParameterStore& store_;
  HashGrid grid_;
  mutable gpu::Primitives primitives_;
  // Pipelines are built on first use (meshing needs only density, tracking no layer
  // gradients) and kept.
  gpu::KernelRef<shaders::FieldMlpPush> mlp_forward_, mlp_forward_masks_, mlp_forward_colour_, mlp_density_;
  // Backward pipelines by whether they read through a sample index.
  std::array<gpu::KernelRef<shaders::FieldMlpPush>, 2> mlp_backward_, mlp_backward_masks_, mlp_backward_masks_features_;
  gpu::KernelRef<shaders::FieldMlpPush> mlp_backward_inputs_;  // after mlp_backward_: its items are dense
  std::array<gpu::KernelRef<shaders::FieldWeightGradPush>, 2> weight_grad_;
  gpu::KernelRef<shaders::FieldWeightReducePush> weight_reduce_;
};

}  // namespace slaim::field
