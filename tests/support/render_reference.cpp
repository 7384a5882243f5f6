#include "support/render_reference.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace slaim::render::reference {
namespace {

struct Composited {
  std::vector<double> weights;
  Eigen::Vector3d colour = Eigen::Vector3d::Zero();
  double depth = 0;
  size_t used = 0;
};

double step_of(const Ray& ray, size_t k, double step) { return ray.dt.empty() ? step : ray.dt[k]; }

Composited composite(const Ray& ray, double step, double floor) {
  Composited c;
  c.weights.assign(ray.z.size(), 0.0);
  double transmittance = 1.0;
  for (size_t k = 0; k < ray.z.size(); ++k) {
    if (transmittance < floor) break;
    double keep = std::exp(-ray.density[k] * step_of(ray, k, step));
    double w = (1 - keep) * transmittance;
    c.weights[k] = w;
    c.colour += w * ray.rgb[k];
    c.depth += w * ray.z[k];
    transmittance *= keep;
    c.used = k + 1;
  }
  return c;
}

double target_weight(const loss::LossOptions& options, const loss::Sech2Target& sech2, double z, double depth) {
  switch (options.target) {
    case loss::TerminationTarget::Sech2: return sech2.weight(z, depth);
    case loss::TerminationTarget::Gaussian:
      return std::abs(z - depth) > loss::Sech2Target::kSupport * options.sigma
                 ? 0.0
                 : std::exp(-0.5 * std::pow((z - depth) / options.sigma, 2));
    case loss::TerminationTarget::None: return 0.0;
  }
  return 0.0;
}

}  // namespace

Result evaluate(const std::vector<Ray>& rays, const loss::PatchBatch& batch, const RenderOptions& render,
                const loss::LossOptions& options) {
  loss::Sech2Target sech2(options.sharpness, options.sigma);
  const double step = render.step;
  const size_t n = rays.size(), per_patch = size_t(batch.side) * batch.side;
  Result result;
  std::vector<Composited> composited;
  for (const Ray& ray : rays) {
    composited.push_back(composite(ray, step, render.transmittance_floor));
    result.ray_colour.push_back(composited.back().colour);
    result.ray_depth.push_back(composited.back().depth);
  }
  if (n != batch.ray_count())
    throw std::invalid_argument("reference::evaluate got " + std::to_string(n) + " rays for a batch of " +
                                std::to_string(batch.ray_count()));
  // Patch-major positions read their (possibly shared) ray; gradients of all positions of a
  // ray add up on it.
  const std::vector<uint32_t> multiplicity = loss::ray_multiplicities(batch);
  auto kernel = loss::composed_kernel(batch.level);
  std::vector<Eigen::Vector3d> grad_colour(n, Eigen::Vector3d::Zero());
  std::vector<double> grad_depth(n, 0.0);
  double rgb_scale = 1.0 / batch.patch_count();
  double depth_scale = batch.valid_depth_patches ? options.lambda_depth / batch.valid_depth_patches : 0.0;
  for (uint32_t p = 0; p < batch.patch_count(); ++p) {
    auto ray_at = [&](size_t k) { return batch.ray_of(uint32_t(p * per_patch + k)); };
    Eigen::Vector3d colour = Eigen::Vector3d::Zero();
    for (size_t k = 0; k < per_patch; ++k) colour += kernel[k / batch.side] * kernel[k % batch.side] * composited[ray_at(k)].colour;
    Eigen::Vector3d target(batch.targets[4 * p], batch.targets[4 * p + 1], batch.targets[4 * p + 2]);
    Eigen::Vector3d diff = colour - target;
    result.loss.rgb += diff.squaredNorm() * rgb_scale;
    for (size_t k = 0; k < per_patch; ++k)
      grad_colour[ray_at(k)] += 2 * rgb_scale * kernel[k / batch.side] * kernel[k % batch.side] * diff;

    if (options.depth_reduce == loss::DepthReduce::Gaussian && batch.level > 0) {
      // The colour's weights over the rays with a valid measured depth, renormalised, for the
      // rendered and the measured depth alike.
      double valid_weight = 0, rendered = 0, measured = 0;
      for (size_t k = 0; k < per_patch; ++k) {
        double depth = batch.requests[4 * ray_at(k) + 3];
        if (depth <= 0) continue;
        double w = kernel[k / batch.side] * kernel[k % batch.side];
        valid_weight += w;
        rendered += w * composited[ray_at(k)].depth;
        measured += w * depth;
      }
      if (valid_weight > 0) {
        double residual = (rendered - measured) / valid_weight;
        result.loss.depth += std::abs(residual) * depth_scale;
        if (residual != 0)
          for (size_t k = 0; k < per_patch; ++k)
            if (batch.requests[4 * ray_at(k) + 3] > 0)
              grad_depth[ray_at(k)] += (residual > 0 ? 1 : -1) * depth_scale * kernel[k / batch.side] *
                                       kernel[k % batch.side] / valid_weight;
      }
      continue;
    }
    // Median chain: level-0 cells of the patch, reduced level by level.
    std::vector<double> values(per_patch);
    std::vector<int> sources(per_patch), valid(per_patch);
    for (size_t k = 0; k < per_patch; ++k) {
      values[k] = composited[ray_at(k)].depth;
      sources[k] = int(ray_at(k));
      valid[k] = batch.requests[4 * ray_at(k) + 3] > 0;
    }
    uint32_t side = batch.side;
    for (uint32_t l = 0; l < batch.level; ++l) {
      uint32_t out_side = (side - 5) / 2 + 1;
      std::vector<double> v2(out_side * out_side);
      std::vector<int> s2(out_side * out_side), ok2(out_side * out_side);
      for (uint32_t r = 0; r < out_side; ++r)
        for (uint32_t c = 0; c < out_side; ++c) {
          std::vector<std::pair<double, int>> window;  // insertion order = window order; stable sort
          for (uint32_t i = 0; i < 5; ++i)
            for (uint32_t j = 0; j < 5; ++j) {
              size_t idx = (2 * r + i) * side + 2 * c + j;
              if (valid[idx]) window.emplace_back(values[idx], sources[idx]);
            }
          std::stable_sort(window.begin(), window.end(), [](auto& a, auto& b) { return a.first < b.first; });
          size_t o = r * out_side + c;
          ok2[o] = !window.empty();
          if (ok2[o]) {
            v2[o] = window[(window.size() - 1) / 2].first;
            s2[o] = window[(window.size() - 1) / 2].second;
          }
        }
      values = v2;
      sources = s2;
      valid = ok2;
      side = out_side;
    }
    double measured = batch.targets[4 * p + 3];
    if (valid[0] && measured > 0) {
      double residual = values[0] - measured;
      result.loss.depth += std::abs(residual) * depth_scale;
      if (residual != 0) grad_depth[sources[0]] += (residual > 0 ? 1 : -1) * depth_scale;
    }
  }

  double kl_scale = batch.valid_depth_rays ? options.lambda_kl / batch.valid_depth_rays : 0.0;
  result.grad_density.resize(n);
  result.grad_rgb.resize(n);
  for (size_t r = 0; r < n; ++r) {
    const Ray& ray = rays[r];
    const Composited& c = composited[r];
    const double ray_kl_scale = kl_scale * multiplicity[r];
    size_t m = ray.z.size();
    std::vector<double> g(m, 0.0);
    double target_sum = 0;
    bool use_kl = options.target != loss::TerminationTarget::None && ray.measured_depth > 0 && kl_scale > 0;
    if (use_kl)
      for (size_t k = 0; k < m; ++k) target_sum += target_weight(options, sech2, ray.z[k], ray.measured_depth);
    use_kl = use_kl && target_sum > 0;
    for (size_t k = 0; k < m; ++k) {
      g[k] = grad_colour[r].dot(ray.rgb[k]) + grad_depth[r] * ray.z[k];
      if (use_kl) {
        double t = target_weight(options, sech2, ray.z[k], ray.measured_depth) / target_sum;
        // A ray shared by m positions carries the KL of all m.
        result.loss.kl -= ray_kl_scale * t * std::log(c.weights[k] + options.log_epsilon);
        g[k] -= ray_kl_scale * t / (c.weights[k] + options.log_epsilon);
      }
    }
    result.grad_density[r].assign(m, 0.0);
    result.grad_rgb[r].assign(m, Eigen::Vector3d::Zero());
    double transmittance = 1.0;
    for (size_t k = 0; k < c.used; ++k) {
      double suffix = 0;
      for (size_t j = k + 1; j < c.used; ++j) suffix += c.weights[j] * g[j];
      const double dt = step_of(ray, k, step);
      double next = transmittance * std::exp(-ray.density[k] * dt);
      result.grad_density[r][k] = dt * (next * g[k] - suffix);
      result.grad_rgb[r][k] = c.weights[k] * grad_colour[r];
      transmittance = next;
    }
  }
  return result;
}

namespace {
bool bit(const std::vector<uint32_t>& bits, size_t cell) { return (bits[cell >> 5] >> (cell & 31)) & 1u; }
}  // namespace

std::vector<MarchSample> march(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double z0, double z1,
                               double measured_depth, const std::vector<uint32_t>& bits, const RenderOptions& render) {
  const int r = static_cast<int>(render.grid_resolution);
  const double d_length = d.norm();
  std::vector<MarchSample> out;
  auto keep_if_occupied = [&](double z, double dt) {
    const Eigen::Vector3d x = o + z * d;
    const Eigen::Vector3i c = (x * r).array().floor().cast<int>().cwiseMax(0).cwiseMin(r - 1);
    if (bit(bits, (size_t(c.z()) * r + c.y()) * r + c.x())) out.push_back({x, z, dt});
  };
  // Intervals [s, s + dz) with their sample in the middle, while the sample lies before `end`.
  auto walk = [&](double begin, double end, size_t budget) {
    if (!(end > begin)) return;
    if (render.cone_angle > 0) {
      const double max_step = render.max_cone_step();
      for (double s = begin; out.size() < budget;) {
        const double dt = std::clamp(s * d_length * render.cone_angle, double(render.step), max_step);
        const double dz = dt / d_length, z = s + 0.5 * dz;
        if (!(z < end)) break;
        keep_if_occupied(z, dt);
        s += dz;
      }
      return;
    }
    const double dz = render.step / d_length;
    for (int k = 0; begin + (k + 0.5) * dz < end && out.size() < budget; ++k)
      keep_if_occupied(begin + (k + 0.5) * dz, render.step);
  };
  const size_t max_samples = render.max_samples_per_ray;
  if (render.guided_samples > 0 && render.fine_band > 0 && measured_depth > 0 && z1 > z0) {
    const double f0 = measured_depth - render.fine_band, f1 = measured_depth + render.fine_band;
    const double dz = (f1 - f0) / render.guided_samples;
    std::vector<double> band;
    for (uint32_t k = 0; k < render.guided_samples; ++k)
      if (const double z = f0 + (k + 0.5) * dz; z >= z0 && z < z1) band.push_back(z);
    walk(z0, std::min(z1, f0), max_samples - std::min(band.size(), max_samples));
    for (double z : band)
      if (out.size() < max_samples) keep_if_occupied(z, dz * d_length);
    walk(std::max(z0, f1), z1, max_samples);
  } else {
    walk(z0, z1, max_samples);
  }
  return out;
}

void occupancy_seed(std::vector<float>& thickness, const std::vector<uint32_t>& newly_seen, float value) {
  for (size_t cell = 0; cell < thickness.size(); ++cell)
    if (bit(newly_seen, cell)) thickness[cell] = std::max(thickness[cell], value);
}

void occupancy_decay(std::vector<float>& thickness, float decay) {
  for (float& v : thickness) v *= decay;
}

void occupancy_scatter(std::vector<float>& thickness, const std::vector<float>& samples,
                       const std::vector<float>& density, const std::vector<float>& sample_dt, uint32_t resolution) {
  const int r = static_cast<int>(resolution);
  for (size_t k = 0; k < density.size(); ++k) {
    int c[3];
    for (int a = 0; a < 3; ++a) c[a] = std::clamp(int(std::floor(samples[4 * k + a] * float(r))), 0, r - 1);
    const float value = density[k] * sample_dt[k];
    if (!(value > 0)) continue;
    float& v = thickness[(size_t(c[2]) * r + c[1]) * r + c[0]];
    v = std::max(v, value);
  }
}

double occupancy_mean(const std::vector<float>& thickness) {
  double sum = 0;
  for (float v : thickness) sum += v;
  return thickness.empty() ? 0.0 : sum / double(thickness.size());
}

std::vector<uint32_t> occupancy_bits(const std::vector<float>& thickness, float threshold,
                                     const std::vector<uint32_t>& forced, const std::vector<uint32_t>& seen) {
  if (forced.size() * 32 < thickness.size() || seen.size() != forced.size())
    throw std::invalid_argument("occupancy bitfields do not cover the thickness grid");
  std::vector<uint32_t> bits(forced.size(), 0u);
  for (size_t cell = 0; cell < thickness.size(); ++cell)
    if (thickness[cell] > threshold) bits[cell >> 5] |= 1u << (cell & 31);
  for (size_t w = 0; w < bits.size(); ++w) bits[w] = (bits[w] & seen[w]) | forced[w];
  return bits;
}

}  // namespace slaim::render::reference
