#ifndef SLAIM_FIELD_GRID_GLSL
#define SLAIM_FIELD_GRID_GLSL
// Hash-grid cell lookup shared by the encode kernels (instant-ngp indexing).

// The cell is chosen by rounding x*s + 0.5 to float once (one fused multiply-add), and the
// fraction inside it is computed with a second fused multiply-add, so that the fraction
// keeps full precision even at fine levels where x*s is in the hundreds.
void field_cell(vec3 x, float scale, out uvec3 base, out vec3 frac) {
  precise vec3 p = fma(x, vec3(scale), vec3(0.5));
  precise vec3 g = floor(p);
  precise vec3 f = fma(x, vec3(scale), vec3(0.5) - g);
  frac = f;
  base = uvec3(ivec3(g));
}

uint field_entry(FieldLevel level, uvec3 corner) {
  uint index = level.hashed != 0u
                   ? (corner.x ^ (corner.y * 2654435761u) ^ (corner.z * 805459861u))
                   : corner.x + level.resolution * (corner.y + level.resolution * corner.z);
  return level.offset + index % level.size;
}

#endif
