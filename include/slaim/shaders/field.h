// Push constants and uniform layouts of the neural-field kernels (field_*.comp, adam.comp).
#ifndef SLAIM_SHADERS_FIELD_H
#define SLAIM_SHADERS_FIELD_H
#include "interface.h"

#define SLAIM_FIELD_MAX_LEVELS 32
// Samples one weight-gradient workgroup reduces before writing its partial sums.
#define SLAIM_FIELD_WEIGHT_GRAD_CHUNK 512

// Specialisation-constant ids of field_encode*.comp.
#define SLAIM_FIELD_SPEC_LEVELS 1
#define SLAIM_FIELD_SPEC_FEATURES 2
#define SLAIM_FIELD_SPEC_TABLE_GRADIENTS 3     // backward: scatter dL/d(table)
#define SLAIM_FIELD_SPEC_POSITION_GRADIENTS 4  // backward: write dL/d(position)
#define SLAIM_FIELD_SPEC_ENCODE_SAMPLES 5      // backward: consecutive samples per invocation
// Backward kernels (field_encode_backward, field_mlp_backward*, field_weight_grad): invocation
// item c works on sample sample_index[c] (the live samples of a compacted batch) instead of c.
#define SLAIM_FIELD_SPEC_INDEXED 6
#define SLAIM_WEIGHT_GRAD_SPEC_INDEXED 1
// Specialisation-constant ids of field_mlp_*.comp (lib/field_mlp.glsl): the decoder shapes.
#define SLAIM_MLP_SPEC_INPUTS 1
#define SLAIM_MLP_SPEC_GEOMETRY_HIDDEN 2
#define SLAIM_MLP_SPEC_GEOMETRY_OUTPUTS 3
#define SLAIM_MLP_SPEC_COLOUR_HIDDEN 4
#define SLAIM_MLP_SPEC_SAMPLES 5        // consecutive samples per invocation
#define SLAIM_MLP_SPEC_GEOMETRY_VEC4 6  // vec4s of the geometry decoder's uniform buffer
#define SLAIM_MLP_SPEC_COLOUR_VEC4 7
#define SLAIM_MLP_SPEC_INDEXED 8        // backward: see SLAIM_FIELD_SPEC_INDEXED
#define SLAIM_MLP_SPEC_GRID_FEATURES 9  // kernels that encode their inputs: features per grid level

SLAIM_SHADER_NAMESPACE_BEGIN

// One hash-grid level, std140 (16 bytes): table entries [offset, offset + size).
struct FieldLevel {
  float scale;       // s_l = R_min * b^l - 1
  uint resolution;   // ceil(s_l) + 1
  uint offset;       // first entry of the level
  uint size;         // entries of the level; index = (dense or hashed index) % size
  uint hashed;       // 0: dense indexing, 1: spatial hash
  float scale_hi;    // scale = scale_hi + scale_lo exactly, 12 significant bits each
  float scale_lo;
  uint pad0;
};

// field_encode*.comp: positions vec4[n] -> features float[n][levels * features].
struct FieldEncodePush {
  uint max_active_level;  // levels >= this write zeros and get no gradient
  uint feature_stride;    // floats per sample in the feature buffer
  uint max_samples;       // samples the feature buffer holds; the device count is clamped to it
};
SLAIM_CHECK_PUSH(FieldEncodePush, (max_active_level, feature_stride, max_samples))

// field_mlp_*.comp: positions -> features -> activations, density, rgb (and back).
struct FieldMlpPush {
  uint max_samples;
  uint max_active_level;  // kernels that encode: as FieldEncodePush's
};
SLAIM_CHECK_PUSH(FieldMlpPush, (max_samples, max_active_level))

// field_weight_grad.comp: partial[group][r][c] = sum over the group's samples of
// out_grad[s][r] * input[s][input_offset + c].
struct FieldWeightGradPush {
  uint rows;
  uint cols;
  uint out_stride;
  uint input_stride;
  uint input_offset;
  uint partial_offset;  // where this matrix starts inside one group's partial sums
  uint group_stride;    // floats between consecutive groups' partial sums
  uint max_samples;
};
SLAIM_CHECK_PUSH(FieldWeightGradPush, (rows, cols, out_stride, input_stride, input_offset,
                                       partial_offset, group_stride, max_samples))

// field_weight_grad_reduce.comp: gradient[i] += sum over groups of partial[group][i].
struct FieldWeightReducePush {
  uint weights;
  uint group_stride;     // floats between consecutive groups' partial sums
  uint partial_offset;   // first partial sum of this parameter group
  uint max_samples;
};
SLAIM_CHECK_PUSH(FieldWeightReducePush, (weights, group_stride, partial_offset, max_samples))

// adam.comp: one Adam step over `count` parameters.
struct AdamPush {
  uint count;
  float learning_rate;
  float beta1;
  float beta2;
  float epsilon;
  float l2;
  float bias_correction1;  // 1 - beta1^t
  float bias_correction2;  // 1 - beta2^t
  uint skip_zero_gradients;
  uint block;  // 0: one learning rate, no active flags
  uint split;  // entries i % block < split step at learning_rate, the others at tail_learning_rate
  float tail_learning_rate;
};
SLAIM_CHECK_PUSH(AdamPush, (count, learning_rate, beta1, beta2, epsilon, l2, bias_correction1,
                            bias_correction2, skip_zero_gradients, block, split, tail_learning_rate))

SLAIM_SHADER_NAMESPACE_END

#endif
