#include "slaim/render/reference.hpp"

#include <cmath>

namespace slaim::render::reference {
namespace {

struct Composited {
  std::vector<double> weights;
  Eigen::Vector3d colour = Eigen::Vector3d::Zero();
  double depth = 0;
  size_t used = 0;
};

Composited composite(const Ray& ray, double step, double floor) {
  Composited c;
  c.weights.assign(ray.z.size(), 0.0);
  double transmittance = 1.0;
  for (size_t k = 0; k < ray.z.size(); ++k) {
    if (transmittance < floor) break;
    double keep = std::exp(-ray.density[k] * step);
    double w = (1 - keep) * transmittance;
    c.weights[k] = w;
    c.colour += w * ray.rgb[k];
    c.depth += w * ray.z[k];
    transmittance *= keep;
    c.used = k + 1;
  }
  return c;
}

double target_weight(const LossOptions& options, const loss::Sech2Target& sech2, double z, double depth) {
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
                const LossOptions& options) {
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
  auto kernel = loss::composed_kernel(batch.level);
  std::vector<Eigen::Vector3d> grad_colour(n, Eigen::Vector3d::Zero());
  std::vector<double> grad_depth(n, 0.0);
  double rgb_scale = 1.0 / batch.patch_count();
  double depth_scale = batch.valid_depth_patches ? options.lambda_depth / batch.valid_depth_patches : 0.0;
  for (uint32_t p = 0; p < batch.patch_count(); ++p) {
    Eigen::Vector3d colour = Eigen::Vector3d::Zero();
    for (size_t k = 0; k < per_patch; ++k) colour += kernel[k / batch.side] * kernel[k % batch.side] * composited[p * per_patch + k].colour;
    Eigen::Vector3d target(batch.targets[4 * p], batch.targets[4 * p + 1], batch.targets[4 * p + 2]);
    Eigen::Vector3d diff = colour - target;
    result.loss.rgb += diff.squaredNorm() * rgb_scale;
    for (size_t k = 0; k < per_patch; ++k)
      grad_colour[p * per_patch + k] = 2 * rgb_scale * kernel[k / batch.side] * kernel[k % batch.side] * diff;

    // Median chain: level-0 cells of the patch, reduced level by level.
    std::vector<double> values(per_patch);
    std::vector<int> sources(per_patch), valid(per_patch);
    for (size_t k = 0; k < per_patch; ++k) {
      values[k] = composited[p * per_patch + k].depth;
      sources[k] = int(p * per_patch + k);
      valid[k] = batch.requests[4 * (p * per_patch + k) + 3] > 0;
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
        result.loss.kl -= kl_scale * t * std::log(c.weights[k] + options.log_epsilon);
        g[k] -= kl_scale * t / (c.weights[k] + options.log_epsilon);
      }
    }
    result.grad_density[r].assign(m, 0.0);
    result.grad_rgb[r].assign(m, Eigen::Vector3d::Zero());
    double transmittance = 1.0;
    for (size_t k = 0; k < c.used; ++k) {
      double suffix = 0;
      for (size_t j = k + 1; j < c.used; ++j) suffix += c.weights[j] * g[j];
      double next = transmittance * std::exp(-ray.density[k] * step);
      result.grad_density[r][k] = step * (next * g[k] - suffix);
      result.grad_rgb[r][k] = c.weights[k] * grad_colour[r];
      transmittance = next;
    }
  }
  return result;
}

}  // namespace slaim::render::reference
