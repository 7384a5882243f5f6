#include "slaim/slam/options.hpp"

#include <stdexcept>
#include <string>

namespace slaim::slam {

const char* to_string(CoarseToFine mode) {
  switch (mode) {
    case CoarseToFine::pyramid: return "pyramid";
    case CoarseToFine::max_grid: return "max_grid";
    case CoarseToFine::none: return "none";
  }
  return "?";
}

void SlamOptions::validate() const {
  auto fail = [](const std::string& what) { throw std::invalid_argument(what); };
  if (scene.box_min.has_value() != scene.box_max.has_value())
    fail("scene.box_min and scene.box_max must be given together");
  if (scene.box_min && ((*scene.box_max - *scene.box_min).array() <= 0).any())
    fail("scene.box_max must exceed scene.box_min on every axis");
  if (render.z_far <= render.z_near) fail("render.z_far must exceed render.z_near");
  const auto side = [](uint32_t level) { return (4u << level) - 3u; };
  if (tracking.rays < side(tracking.pyramid_level) * side(tracking.pyramid_level))
    fail("tracking.rays (" + std::to_string(tracking.rays) + ") is smaller than one patch at tracking.pyramid_level");
  if (mapping.rays < side(mapping.pyramid_level) * side(mapping.pyramid_level))
    fail("mapping.rays (" + std::to_string(mapping.rays) + ") is smaller than one patch at mapping.pyramid_level");
  if (render.guided_samples > render.max_samples_per_ray)
    fail("render.guided_samples (" + std::to_string(render.guided_samples) + ") exceeds render.max_samples_per_ray (" +
         std::to_string(render.max_samples_per_ray) + ")");
  if (mapping.max_keyframes < 2) fail("mapping.max_keyframes must be at least 2");
  field::validate(field);
}

SlamOptions paper_default_options() {
  SlamOptions options;
  options.tracking.iterations = 12;
  options.tracking.rays = 1024;
  options.mapping.rays = 2048;
  options.mapping.local_iterations = 15;
  options.mapping.global_iterations = 15;
  return options;
}

}  // namespace slaim::slam
