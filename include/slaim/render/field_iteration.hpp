#pragma once
// One gradient iteration through the neural field, recorded into a caller's recorder: rays and
// marching, field forward, losses and their backward, field backward, pose gradients.
#include <optional>

#include "slaim/field/neural_field.hpp"
#include "slaim/render/renderer.hpp"

namespace slaim::render {

class FieldIteration {
 public:
  // A rendering iteration (field::NeuralField::WorkspaceUse::rendering) records only views.
  FieldIteration(Renderer& renderer, field::NeuralField& field,
                 field::NeuralField::WorkspaceUse use = field::NeuralField::WorkspaceUse::training);

  Renderer& renderer() { return renderer_; }
  field::NeuralField& field() { return field_; }

  // The field's parameter gradients are added as parameter_gradients says; with
  // pose_offset_gradients the field also yields position gradients and dL/d(pose offset) of
  // every slot of the batch is added there (6 floats per slot). The losses go to the
  // renderer's `loss_slot`.
  void record(gpu::Recorder& recorder, gpu::BufferRange pose_offsets, const OccupancyGrid& occupancy,
              field::ParameterGradients parameter_gradients, std::optional<gpu::BufferRange> pose_offset_gradients,
              uint32_t loss_slot = 0);

  // A rendering that no gradients follow (views): rays, marching, the field's colour and
  // density with nothing kept, compositing; no losses.
  void record_view(gpu::Recorder& recorder, gpu::BufferRange pose_offsets, const OccupancyGrid& occupancy);

 private:
  Renderer& renderer_;
  field::NeuralField& field_;
  field::NeuralField::Workspace workspace_;
};

}  // namespace slaim::render
