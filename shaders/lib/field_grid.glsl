#ifndef SLAIM_FIELD_GRID_GLSL
#define SLAIM_FIELD_GRID_GLSL
// Hash-grid cell lookup shared by the encode kernels (instant-ngp indexing).

// The fraction of x*s + 0.5 inside its cell, to float precision even at fine levels where
// x*s is in the hundreds: the product is formed exactly as a pair of floats (Dekker's
// two-product, s split on the host into scale_hi + scale_lo of 12 significant bits each), so
// the cell is floor of the exact value and the fraction loses nothing to x*s's rounding.
// `precise` keeps the compiler from contracting or reassociating these steps.
void field_cell(vec3 x, FieldLevel level, out uvec3 base, out vec3 frac) {
  precise vec3 split = x * 4097.0;
  precise vec3 x_hi = split - (split - x);
  precise vec3 x_lo = x - x_hi;
  precise vec3 product = x * level.scale;
  precise vec3 product_error =
      ((x_hi * level.scale_hi - product) + x_hi * level.scale_lo + x_lo * level.scale_hi) + x_lo * level.scale_lo;
  precise vec3 g = floor(product + 0.5);
  precise vec3 f = (product - (g - 0.5)) + product_error;
  // The rounded sum above can cross a face; the sign of f is exact, so step back into the cell.
  bvec3 below = lessThan(f, vec3(0.0));
  bvec3 above = greaterThanEqual(f, vec3(1.0));
  g = g - vec3(below) + vec3(above);
  f = f + vec3(below) - vec3(above);
  frac = f;
  base = uvec3(ivec3(g));
}

uint field_entry(FieldLevel level, uvec3 corner) {
  uint index = level.hashed != 0u
                   ? (corner.x ^ (corner.y * 2654435761u) ^ (corner.z * 805459861u))
                   : corner.x + level.resolution * (corner.y + level.resolution * corner.z);
  // Integer division runs lane by lane on llvmpipe, and a select evaluates both sides, so no
  // modulo at all: a hashed level holds exactly 2^T entries, and a dense index leaves its level
  // only past the far faces of the unit cube, by less than one level (corners are at most
  // `resolution` per axis and the level holds at least resolution^3 entries).
  if (level.hashed != 0u) return level.offset + (index & (level.size - 1u));
  return level.offset + (index < level.size ? index : index - level.size);
}

uvec3 corner_offset(uint c) { return uvec3(c & 1u, (c >> 1) & 1u, (c >> 2) & 1u); }

// The trilinear weight factors of corner c of a cell, at fraction f inside it.
vec3 corner_weights(vec3 f, uint c) { return mix(vec3(1.0) - f, f, bvec3(corner_offset(c))); }

// The features of one level at x: trilinear over the cell's eight corners, one texel of
// FEATURES floats an entry (a texel of fewer than four channels reads (r, g, 0, 1): callers
// use only the first FEATURES).
vec4 field_level_features(vec3 x, FieldLevel level, samplerBuffer table) {
  uvec3 base;
  vec3 f;
  field_cell(x, level, base, f);
  vec4 value = vec4(0.0);
  for (uint c = 0; c < 8; ++c) {
    vec3 w3 = corner_weights(f, c);
    value += (w3.x * w3.y * w3.z) * texelFetch(table, int(field_entry(level, base + corner_offset(c))));
  }
  return value;
}

// Adds dL/dx of one level's features into dx, given dL/d(features) `grad` (zero past
// FEATURES), the cell's fraction f and its corners' entries.
void field_add_position_gradient(vec3 f, uint entries[8], FieldLevel level, samplerBuffer table, vec4 grad,
                                 inout vec3 dx) {
  for (uint c = 0; c < 8; ++c) {
    vec3 w3 = corner_weights(f, c);
    float dot_grad = dot(texelFetch(table, int(entries[c])), grad);
    // d w / d f_d: the other two weights, signed by which side of the cell the corner is on.
    vec3 sign_d = mix(vec3(-1.0), vec3(1.0), bvec3(corner_offset(c)));
    dx += dot_grad * level.scale * sign_d * vec3(w3.y * w3.z, w3.x * w3.z, w3.x * w3.y);
  }
}

#endif
