#include "slaim/render/field_iteration.hpp"

namespace slaim::render {

FieldIteration::FieldIteration(Renderer& renderer, field::NeuralField& field, field::NeuralField::WorkspaceUse use)
    : renderer_(renderer), field_(field), workspace_(field.make_workspace(renderer.max_samples(), use)) {}

void FieldIteration::record_view(gpu::Recorder& recorder, gpu::BufferRange pose_offsets,
                                 const OccupancyGrid& occupancy) {
  renderer_.record_rays_and_samples(recorder, pose_offsets, occupancy);
  field_.record_colour(recorder, workspace_, renderer_.sample_positions(), renderer_.sample_count(), renderer_.density(),
                       renderer_.rgb());
  renderer_.record_composite(recorder);
}

void FieldIteration::record(gpu::Recorder& recorder, gpu::BufferRange pose_offsets, const OccupancyGrid& occupancy,
                            field::ParameterGradients parameter_gradients,
                            std::optional<gpu::BufferRange> pose_offset_gradients, uint32_t loss_slot) {
  renderer_.record_rays_and_samples(recorder, pose_offsets, occupancy);
  field_.record_forward(recorder, workspace_, renderer_.sample_positions(), renderer_.sample_count(),
                        renderer_.density(), renderer_.rgb(), parameter_gradients);
  renderer_.record_loss_and_backward(recorder, loss_slot);
  std::optional<gpu::BufferRange> position_gradients;
  if (pose_offset_gradients) position_gradients = renderer_.position_gradients();
  // Samples past a ray's early stop have zero gradients: the backward pass skips them.
  renderer_.record_live_samples(recorder);
  field_.record_backward(recorder, workspace_, renderer_.sample_positions(), renderer_.live_sample_count(),
                         renderer_.grad_density(), renderer_.grad_rgb(), parameter_gradients, position_gradients,
                         renderer_.live_sample_index());
  if (pose_offset_gradients) renderer_.record_pose_gradients(recorder, *pose_offset_gradients);
}

}  // namespace slaim::render
