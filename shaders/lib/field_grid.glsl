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

#endif
