#include "slaim/slam/field_query.hpp"

#include <algorithm>
#include <cmath>

namespace slaim::slam {

FieldQuery::FieldQuery(Map& map, uint32_t batch_size)
    : map_(map),
      batch_size_(batch_size),
      workspace_(map.field().make_workspace(batch_size, field::NeuralField::WorkspaceUse::rendering)),
      positions_(map.context(), size_t(batch_size) * 16, "query positions"),
      count_(map.context(), 4, "query count"),
      density_(map.context(), size_t(batch_size) * 4, "query density"),
      rgb_(map.context(), size_t(batch_size) * 16, "query rgb") {}

float FieldQuery::surface_density() const { return std::log(2.0f) / map_.options().render.step; }

void FieldQuery::upload_positions(const std::vector<Eigen::Vector3f>& points, size_t first, size_t count) {
  std::vector<float> packed(count * 4);
  const auto& box = map_.box();
  for (size_t i = 0; i < count; ++i) {
    const Eigen::Vector3d unit = box.to_unit(points[first + i].cast<double>());
    for (int k = 0; k < 3; ++k) packed[4 * i + k] = static_cast<float>(std::clamp(unit[k], 0.0, 1.0));
    packed[4 * i + 3] = 0.0f;
  }
  positions_.upload(packed);
  const uint32_t n = static_cast<uint32_t>(count);
  count_.upload(&n, sizeof(n));
}

void FieldQuery::density(const std::vector<Eigen::Vector3f>& world_points, std::vector<float>& values) {
  values.resize(world_points.size());
  auto& recorder = map_.recorder();
  const auto& box = map_.box();
  for (size_t first = 0; first < world_points.size(); first += batch_size_) {
    const size_t count = std::min<size_t>(batch_size_, world_points.size() - first);
    upload_positions(world_points, first, count);
    recorder.set_profile_section("field queries");
    recorder.begin();
    map_.field().record_density(recorder, workspace_, positions_, count_, density_);
    recorder.submit_and_wait();
    const std::vector<float> d = density_.download<float>(0, count);
    for (size_t i = 0; i < count; ++i) {
      const Eigen::Vector3d unit = box.to_unit(world_points[first + i].cast<double>());
      const bool inside = (unit.array() >= 0.0).all() && (unit.array() <= 1.0).all();
      values[first + i] = inside ? d[i] : 0.0f;
    }
  }
}

void FieldQuery::colour(const std::vector<Eigen::Vector3f>& world_points, std::vector<Eigen::Vector3f>& colours) {
  colours.resize(world_points.size());
  auto& recorder = map_.recorder();
  for (size_t first = 0; first < world_points.size(); first += batch_size_) {
    const size_t count = std::min<size_t>(batch_size_, world_points.size() - first);
    upload_positions(world_points, first, count);
    recorder.set_profile_section("field queries");
    recorder.begin();
    map_.field().record_colour(recorder, workspace_, positions_, count_, density_, rgb_);
    recorder.submit_and_wait();
    const std::vector<float> c = rgb_.download<float>(0, count * 4);
    for (size_t i = 0; i < count; ++i) colours[first + i] = Eigen::Vector3f(c[4 * i], c[4 * i + 1], c[4 * i + 2]);
  }
}

}  // namespace slaim::slam
