#version 450
#extension GL_GOOGLE_include_directive : require
// A frame's colour and depth, as the application or the loader laid them out, to the level-0
// pixels of its pyramid; counts the pixels with valid depth.
#include "common.glsl"
#include "frames.h"

layout(push_constant) uniform Push { FrameDecodePush p; };
layout(std430, binding = 0) readonly buffer Colour { uint colour_words[]; };
layout(std430, binding = 1) readonly buffer Depth { uint depth_words[]; };
layout(std430, binding = 2) writeonly buffer Level0 { vec4 pixels[]; };
layout(std430, binding = 3) buffer ValidDepth { uint valid_depth; };

uint colour_byte(uint at) { return (colour_words[at >> 2] >> ((at & 3u) * 8u)) & 0xffu; }

void main() {
  uint index = slaim_global_index();
  if (index >= p.width * p.height) return;
  uint x = index % p.width, y = index / p.width;
  uint bytes_per_pixel = p.colour_format == SLAIM_COLOUR_RGBA8 ? 4u : 3u;
  uint at = p.colour_offset + y * p.colour_row_pitch + x * bytes_per_pixel;
  vec3 rgb = vec3(colour_byte(at), colour_byte(at + 1u), colour_byte(at + 2u)) / 255.0;
  float depth;
  if (p.depth_format == SLAIM_DEPTH_UINT16) {
    uint byte_at = p.depth_offset + y * p.depth_row_pitch + x * 2u;
    uint units = (depth_words[byte_at >> 2] >> ((byte_at & 2u) * 8u)) & 0xffffu;
    depth = float(units) * p.depth_scale;
  } else {
    depth = uintBitsToFloat(depth_words[(p.depth_offset + y * p.depth_row_pitch + x * 4u) >> 2]);
  }
  // Not positive, NaN and infinity are all "no measurement".
  if (!(depth > 0.0) || isinf(depth)) depth = 0.0;
  pixels[index] = vec4(rgb, depth);
  if (depth > 0.0) atomicAdd(valid_depth, 1u);
}
