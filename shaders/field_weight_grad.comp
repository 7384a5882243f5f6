#version 450
#extension GL_GOOGLE_include_directive : require
// Weight gradient of one bias-free layer, dW[r][c] = sum_s out_grad[s][r] * input[s][c],
// reduced over the SLAIM_FIELD_WEIGHT_GRAD_CHUNK samples of one workgroup: each invocation
// accumulates a tile in registers over a slice of the samples, the slices are summed in
// shared memory in a fixed order, and the workgroup writes its partial sums once.
// INDEXED: out_grad is dense over the items and item s's input is that of sample
// sample_index[s] (the forward pass's activations stay where it wrote them). Each slice walks
// a contiguous run of the chunk, so one texel fetch gives it the indices of four items.
#include "common.glsl"
#include "field.h"

layout(push_constant) uniform Push { FieldWeightGradPush p; };
layout(std430, binding = 0) readonly buffer Count { uint count; };
// Four floats a texel: every stride is a multiple of 4, so a tile's rows are whole aligned
// texels and its columns are too, shifted by input_offset.
layout(binding = 1) uniform samplerBuffer out_grad;  // RGBA32F
layout(binding = 2) uniform samplerBuffer inputs;    // RGBA32F
layout(std430, binding = 3) writeonly buffer Partials { float partials[]; };
layout(binding = 4) uniform usamplerBuffer sample_index;  // RGBA32UI: four items' samples a texel
layout(constant_id = SLAIM_WEIGHT_GRAD_SPEC_INDEXED) const bool INDEXED = false;

// A tile is ROW_TEXELS x COL_TEXELS texels of four. Measured on lavapipe (a mapping iteration's
// weight gradients): 4x4 58 ms, 4x8 48 ms, 8x4 52 ms, 8x8 53 ms, 4x12 and 4x16 53-54 ms.
const uint ROW_TEXELS = 1, COL_TEXELS = 2;
const uint TILE_ROWS = 4 * ROW_TEXELS, TILE_COLS = 4 * COL_TEXELS;
shared float slice_sums[gl_WorkGroupSize.x * TILE_ROWS * TILE_COLS];

void main() {
  uint local = gl_LocalInvocationID.x;
  uint group = slaim_group_index();
  uint n = min(count, p.max_samples);
  uint chunk_begin = group * SLAIM_FIELD_WEIGHT_GRAD_CHUNK;
  if (chunk_begin >= n) return;  // uniform across the workgroup
  uint chunk_end = min(chunk_begin + SLAIM_FIELD_WEIGHT_GRAD_CHUNK, n);
  uint tile_rows = (p.rows + TILE_ROWS - 1) / TILE_ROWS, tile_cols = (p.cols + TILE_COLS - 1) / TILE_COLS;
  uint tiles = tile_rows * tile_cols;
  uint slices = max(1u, gl_WorkGroupSize.x / tiles);
  // Items per slice, a multiple of 4 (chunks start at multiples of 4).
  uint slice_length = ((SLAIM_FIELD_WEIGHT_GRAD_CHUNK + slices - 1) / slices + 3) & ~3u;
  for (uint tile_block = 0; tile_block < tiles; tile_block += gl_WorkGroupSize.x) {
    uint tile = tile_block + local % min(tiles, gl_WorkGroupSize.x);
    uint slice = local / min(tiles, gl_WorkGroupSize.x);
    bool working = tile < tiles && slice < slices;
    uint r0 = (tile / tile_cols) * TILE_ROWS, c0 = (tile % tile_cols) * TILE_COLS;
    vec4 acc[TILE_ROWS][COL_TEXELS];
    for (uint a = 0; a < TILE_ROWS; ++a)
      for (uint t = 0; t < COL_TEXELS; ++t) acc[a][t] = vec4(0.0);
    if (working) {
      // Columns beyond cols (and rows beyond rows) accumulate values that are never written;
      // their fetches are clamped to the sample's own texels.
      const uint shift = p.input_offset % 4;
      uint run_begin = chunk_begin + slice * slice_length;
      uint run_end = min(run_begin + slice_length, chunk_end);
      for (uint s4 = run_begin; s4 < run_end; s4 += 4) {
        uvec4 samples4 = INDEXED ? texelFetch(sample_index, int(s4 / 4)) : uvec4(s4, s4 + 1, s4 + 2, s4 + 3);
        for (uint q = 0; q < 4; ++q) {
          uint s = s4 + q;
          if (s >= run_end) break;
          uint first_grad = (s * p.out_stride + r0) / 4, last_grad = (s + 1) * (p.out_stride / 4) - 1;
          float g[TILE_ROWS];
          for (uint t = 0; t < ROW_TEXELS; ++t) {
            vec4 texel = texelFetch(out_grad, int(min(first_grad + t, last_grad)));
            for (uint c = 0; c < 4; ++c) g[4 * t + c] = texel[c];
          }
          uint input_sample = samples4[q];
          uint first_input = (input_sample * p.input_stride + p.input_offset + c0) / 4;
          uint last_texel = (input_sample + 1) * (p.input_stride / 4) - 1;
          // The texel past the tile's is needed only to shift the columns.
          vec4 fetched[COL_TEXELS + 1];
          for (uint t = 0; t < COL_TEXELS; ++t) fetched[t] = texelFetch(inputs, int(min(first_input + t, last_texel)));
          fetched[COL_TEXELS] = shift == 0 ? vec4(0.0) : texelFetch(inputs, int(min(first_input + COL_TEXELS, last_texel)));
          vec4 v[COL_TEXELS];
          for (uint t = 0; t < COL_TEXELS; ++t) {
            vec4 low = fetched[t], high = fetched[t + 1];
            v[t] = shift == 0 ? low : shift == 1 ? vec4(low.yzw, high.x) : shift == 2 ? vec4(low.zw, high.xy) : vec4(low.w, high.xyz);
          }
          for (uint a = 0; a < TILE_ROWS; ++a)
            for (uint t = 0; t < COL_TEXELS; ++t) acc[a][t] += g[a] * v[t];
        }
      }
    }
    for (uint a = 0; a < TILE_ROWS; ++a)
      for (uint b = 0; b < TILE_COLS; ++b) slice_sums[(local * TILE_ROWS + a) * TILE_COLS + b] = acc[a][b / 4][b % 4];
    barrier();
    uint tiles_here = min(tiles - tile_block, gl_WorkGroupSize.x);
    for (uint e = local; e < tiles_here * TILE_ROWS * TILE_COLS; e += gl_WorkGroupSize.x) {
      uint t = e / (TILE_ROWS * TILE_COLS), a = (e / TILE_COLS) % TILE_ROWS, b = e % TILE_COLS;
      float sum = 0.0;
      for (uint sl = 0; sl < slices; ++sl)
        sum += slice_sums[((sl * min(tiles, gl_WorkGroupSize.x) + t) * TILE_ROWS + a) * TILE_COLS + b];
      uint tt = tile_block + t;
      uint r = (tt / tile_cols) * TILE_ROWS + a, c = (tt % tile_cols) * TILE_COLS + b;
      if (r < p.rows && c < p.cols) partials[group * p.group_stride + p.partial_offset + r * p.cols + c] = sum;
    }
    barrier();
  }
}
