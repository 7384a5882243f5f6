#include "support/field_reference.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace slaim::field {
namespace {

struct Cell {
  uint32_t base[3];
  double frac[3];
};

Cell find_cell(const std::array<double, 3>& x, double scale) {
  Cell cell;
  for (int d = 0; d < 3; ++d) {
    double p = x[d] * scale + 0.5;
    double g = std::floor(p);
    cell.base[d] = static_cast<uint32_t>(static_cast<int32_t>(g));
    cell.frac[d] = p - g;
  }
  return cell;
}

uint32_t entry_index(const GridLevel& level, uint32_t cx, uint32_t cy, uint32_t cz) {
  uint32_t index = level.hashed ? (cx ^ (cy * 2654435761u) ^ (cz * 805459861u))
                                : cx + level.resolution * (cy + level.resolution * cz);
  return level.offset + index % level.size;
}

std::vector<double> to_double(const std::vector<float>& v) { return {v.begin(), v.end()}; }

}  // namespace

FieldReference::FieldReference(const FieldConfig& c, const std::vector<float>& grid, const std::vector<float>& geometry,
                               const std::vector<float>& colour)
    : config(c), hash_grid(to_double(grid)), geometry_mlp(to_double(geometry)), colour_mlp(to_double(colour)),
      levels_(grid_levels(c.grid)) {
  validate(c);
  if (grid.size() != hash_grid_parameter_count(c.grid) || geometry.size() != geometry_parameter_count(c) ||
      colour.size() != colour_parameter_count(c))
    throw std::invalid_argument("field reference parameters do not match the configuration's sizes");
}

std::vector<double> FieldReference::encode(const std::array<double, 3>& x) const {
  const uint32_t F = config.grid.features_per_level;
  std::vector<double> out(levels_.size() * F, 0.0);
  for (uint32_t l = 0; l < levels_.size() && l < config.grid.max_active_level; ++l) {
    const GridLevel& level = levels_[l];
    Cell cell = find_cell(x, level.scale);
    for (uint32_t c = 0; c < 8; ++c) {
      uint32_t bit[3] = {c & 1u, (c >> 1) & 1u, (c >> 2) & 1u};
      double w = 1.0;
      for (int d = 0; d < 3; ++d) w *= bit[d] ? cell.frac[d] : 1.0 - cell.frac[d];
      uint32_t e = entry_index(level, cell.base[0] + bit[0], cell.base[1] + bit[1], cell.base[2] + bit[2]);
      for (uint32_t f = 0; f < F; ++f) out[l * F + f] += w * hash_grid[size_t(e) * F + f];
    }
  }
  return out;
}

FieldReference::Sample FieldReference::forward(const std::array<double, 3>& x) const {
  const uint32_t in = config.grid.levels * config.grid.features_per_level, gh = config.geometry_hidden,
                 go = config.geometry_outputs, ch = config.colour_hidden, ci = go - 1;
  Sample s;
  s.features = encode(x);
  s.min_preactivation = std::numeric_limits<double>::infinity();
  s.hidden1.assign(gh, 0.0);
  for (uint32_t j = 0; j < gh; ++j) {
    double acc = 0;
    for (uint32_t i = 0; i < in; ++i) acc += geometry_mlp[j * in + i] * s.features[i];
    s.min_preactivation = std::min(s.min_preactivation, std::abs(acc));
    s.hidden1[j] = std::max(acc, 0.0);
  }
  const double* w2 = geometry_mlp.data() + size_t(gh) * in;
  s.geometry_out.assign(go, 0.0);
  for (uint32_t m = 0; m < go; ++m)
    for (uint32_t j = 0; j < gh; ++j) s.geometry_out[m] += w2[m * gh + j] * s.hidden1[j];
  s.hidden2.assign(ch, 0.0);
  for (uint32_t j = 0; j < ch; ++j) {
    double acc = 0;
    for (uint32_t i = 0; i < ci; ++i) acc += colour_mlp[j * ci + i] * s.geometry_out[i + 1];
    s.min_preactivation = std::min(s.min_preactivation, std::abs(acc));
    s.hidden2[j] = std::max(acc, 0.0);
  }
  const double* w4 = colour_mlp.data() + size_t(ch) * ci;
  for (int c = 0; c < 3; ++c) {
    double z = 0;
    for (uint32_t j = 0; j < ch; ++j) z += w4[c * ch + j] * s.hidden2[j];
    s.rgb[c] = 1.0 / (1.0 + std::exp(-z));
  }
  s.density = std::exp(std::min(s.geometry_out[0], kDensityMaxLog));
  return s;
}

FieldReference::Gradients FieldReference::zero_gradients() const {
  Gradients g;
  g.hash_grid.assign(hash_grid.size(), 0.0);
  g.geometry_mlp.assign(geometry_mlp.size(), 0.0);
  g.colour_mlp.assign(colour_mlp.size(), 0.0);
  return g;
}

void FieldReference::backward(const std::array<double, 3>& x, double grad_density, const std::array<double, 3>& grad_rgb,
                              Gradients& out) const {
  const uint32_t in = config.grid.levels * config.grid.features_per_level, gh = config.geometry_hidden,
                 go = config.geometry_outputs, ch = config.colour_hidden, ci = go - 1;
  Sample s = forward(x);
  const double* w2 = geometry_mlp.data() + size_t(gh) * in;
  const double* w4 = colour_mlp.data() + size_t(ch) * ci;
  double* g_w2 = out.geometry_mlp.data() + size_t(gh) * in;
  double* g_w4 = out.colour_mlp.data() + size_t(ch) * ci;

  double dz[3];
  for (int c = 0; c < 3; ++c) dz[c] = grad_rgb[c] * s.rgb[c] * (1.0 - s.rgb[c]);
  std::vector<double> dh2(ch, 0.0);
  for (uint32_t j = 0; j < ch; ++j) {
    double d = 0;
    for (int c = 0; c < 3; ++c) {
      d += w4[c * ch + j] * dz[c];
      g_w4[c * ch + j] += dz[c] * s.hidden2[j];
    }
    dh2[j] = s.hidden2[j] > 0 ? d : 0.0;
  }
  std::vector<double> dout(go, 0.0);
  dout[0] = grad_density * std::exp(std::min(s.geometry_out[0], kDensityGradMaxLog));
  for (uint32_t i = 0; i < ci; ++i)
    for (uint32_t j = 0; j < ch; ++j) {
      dout[i + 1] += colour_mlp[j * ci + i] * dh2[j];
      out.colour_mlp[j * ci + i] += dh2[j] * s.geometry_out[i + 1];
    }
  std::vector<double> dh1(gh, 0.0);
  for (uint32_t j = 0; j < gh; ++j) {
    double d = 0;
    for (uint32_t m = 0; m < go; ++m) {
      d += w2[m * gh + j] * dout[m];
      g_w2[m * gh + j] += dout[m] * s.hidden1[j];
    }
    dh1[j] = s.hidden1[j] > 0 ? d : 0.0;
  }
  std::vector<double> dfeatures(in, 0.0);
  for (uint32_t j = 0; j < gh; ++j)
    for (uint32_t i = 0; i < in; ++i) {
      dfeatures[i] += geometry_mlp[j * in + i] * dh1[j];
      out.geometry_mlp[j * in + i] += dh1[j] * s.features[i];
    }
  encode_backward(x, dfeatures, &out.hash_grid, &out.position);
}

void FieldReference::encode_backward(const std::array<double, 3>& x, const std::vector<double>& grad_features,
                                     std::vector<double>* table_grad, std::array<double, 3>* position_grad) const {
  const uint32_t F = config.grid.features_per_level;
  if (position_grad) *position_grad = {0, 0, 0};
  for (uint32_t l = 0; l < levels_.size() && l < config.grid.max_active_level; ++l) {
    const GridLevel& level = levels_[l];
    Cell cell = find_cell(x, level.scale);
    for (uint32_t c = 0; c < 8; ++c) {
      uint32_t bit[3] = {c & 1u, (c >> 1) & 1u, (c >> 2) & 1u};
      double w3[3];
      for (int d = 0; d < 3; ++d) w3[d] = bit[d] ? cell.frac[d] : 1.0 - cell.frac[d];
      uint32_t e = entry_index(level, cell.base[0] + bit[0], cell.base[1] + bit[1], cell.base[2] + bit[2]);
      double dot = 0;
      for (uint32_t f = 0; f < F; ++f) {
        if (table_grad) (*table_grad)[size_t(e) * F + f] += w3[0] * w3[1] * w3[2] * grad_features[l * F + f];
        dot += hash_grid[size_t(e) * F + f] * grad_features[l * F + f];
      }
      if (position_grad) {
        for (int d = 0; d < 3; ++d) {
          double others = w3[(d + 1) % 3] * w3[(d + 2) % 3];
          (*position_grad)[d] += dot * double(level.scale) * (bit[d] ? 1.0 : -1.0) * others;
        }
      }
    }
  }
}

std::vector<double> FieldReference::encode_position_gradient(const std::array<double, 3>& x,
                                                             const std::vector<double>& grad_features,
                                                             std::vector<double>* table_grad) const {
  std::array<double, 3> position{};
  encode_backward(x, grad_features, table_grad, &position);
  return {position[0], position[1], position[2]};
}

double FieldReference::min_face_distance(const std::array<double, 3>& x) const {
  double best = std::numeric_limits<double>::infinity();
  for (uint32_t l = 0; l < levels_.size() && l < config.grid.max_active_level; ++l)
    for (int d = 0; d < 3; ++d) {
      double p = x[d] * double(levels_[l].scale) + 0.5;
      best = std::min(best, std::abs(p - std::round(p)));
    }
  return best;
}

}  // namespace slaim::field
