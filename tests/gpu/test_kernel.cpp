#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

#include "slaim/gpu/buffer.hpp"
#include "slaim/gpu/error.hpp"
#include "slaim/gpu/kernel.hpp"
#include "slaim/gpu/primitives.hpp"
#include "slaim/gpu/recorder.hpp"
#include "slaim/shaders/field.h"
#include "slaim/shaders/primitives.h"
#include "slaim/shaders/render.h"
#include "support/gpu_test.hpp"

namespace slaim::gpu {
namespace {

using test::GpuTest;
using B = BindingType;

ShaderInterface reflect(const std::string& shader) { return reflect_shader(embedded_spirv(shader), shader); }

TEST(Reflection, BindingTypesComeFromTheSpirv) {
  // field_encode binds all four kinds: the level table as a uniform buffer, the hash table
  // and positions as uniform texel buffers, the count as storage, the features as a storage
  // texel buffer.
  ShaderInterface encode = reflect("field_encode");
  EXPECT_EQ(encode.bindings, (std::vector<BindingType>{B::Uniform, B::UniformTexel, B::Storage, B::UniformTexel,
                                                       B::StorageTexel}));
  EXPECT_EQ(encode.push_constant_bytes, sizeof(shaders::FieldEncodePush));
  EXPECT_EQ(encode.specialization_ids,
            (std::vector<uint32_t>{SLAIM_SPEC_LOCAL_SIZE_X, SLAIM_FIELD_SPEC_LEVELS, SLAIM_FIELD_SPEC_FEATURES}));

  ShaderInterface backward = reflect("composite_backward");
  EXPECT_EQ(backward.bindings, std::vector<BindingType>(14, B::Storage));
  EXPECT_EQ(backward.push_constant_bytes, sizeof(shaders::CompositeBackwardPush));

  // The backward kernels end with the sample index of a compacted pass (a texel buffer).
  ShaderInterface mlp = reflect("field_mlp_backward");
  ASSERT_EQ(mlp.bindings.size(), 13u);
  EXPECT_EQ(mlp.bindings[0], B::Uniform);
  EXPECT_EQ(mlp.bindings[2], B::Storage);
  EXPECT_EQ(mlp.bindings[3], B::UniformTexel);
  EXPECT_EQ(mlp.bindings[11], B::StorageTexel);
  EXPECT_EQ(mlp.bindings[12], B::UniformTexel);
  // Its input gradients come after it, from the hidden-layer gradients it stored: dense items,
  // no sample index.
  ShaderInterface inputs = reflect("field_mlp_backward_inputs");
  EXPECT_EQ(inputs.bindings, (std::vector<BindingType>{B::Uniform, B::Uniform, B::Storage, B::UniformTexel, B::StorageTexel}));
  EXPECT_EQ(std::find(inputs.specialization_ids.begin(), inputs.specialization_ids.end(), uint32_t(SLAIM_MLP_SPEC_INDEXED)),
            inputs.specialization_ids.end());
  // For a network held fixed the backward pass goes on through the encoding: it writes the
  // position gradients (a storage buffer) and reads the grid's levels, table and positions.
  ShaderInterface frozen = reflect("field_mlp_backward_masks");
  EXPECT_EQ(frozen.bindings,
            (std::vector<BindingType>{B::Uniform, B::Uniform, B::Storage, B::UniformTexel, B::UniformTexel,
                                      B::UniformTexel, B::UniformTexel, B::Storage, B::UniformTexel, B::Uniform,
                                      B::UniformTexel, B::UniformTexel}));
  std::vector<uint32_t> encoding_ids = mlp.specialization_ids;
  encoding_ids.push_back(SLAIM_MLP_SPEC_GRID_FEATURES);
  EXPECT_EQ(frozen.specialization_ids, encoding_ids);
  EXPECT_NE(std::find(mlp.specialization_ids.begin(), mlp.specialization_ids.end(), uint32_t(SLAIM_MLP_SPEC_INDEXED)),
            mlp.specialization_ids.end());
  // The forward kernels encode their inputs: positions at binding 3, the levels and the table last.
  ShaderInterface forward = reflect("field_mlp_forward_masks");
  EXPECT_EQ(forward.bindings,
            (std::vector<BindingType>{B::Uniform, B::Uniform, B::Storage, B::UniformTexel, B::Storage, B::Storage,
                                      B::StorageTexel, B::StorageTexel, B::Uniform, B::UniformTexel}));
  EXPECT_NE(std::find(forward.specialization_ids.begin(), forward.specialization_ids.end(),
                      uint32_t(SLAIM_MLP_SPEC_GRID_FEATURES)),
            forward.specialization_ids.end());
}

TEST(Reflection, EveryPushBlockIsWholeWordsInOrder) {
  // The shared headers assert that member i of every push struct sits at byte 4 i; this holds
  // the shaders to the same layout, so host and device read the same bytes.
  for (const std::string& name : embedded_shader_names()) {
    ShaderInterface shader = reflect(name);
    ASSERT_GT(shader.push_constant_bytes, 0u) << name;
    ASSERT_EQ(shader.push_constant_offsets.size() * 4, shader.push_constant_bytes) << name;
    for (size_t i = 0; i < shader.push_constant_offsets.size(); ++i)
      EXPECT_EQ(shader.push_constant_offsets[i], 4 * i) << name << " member " << i;
    EXPECT_FALSE(shader.bindings.empty()) << name;
  }
}

TEST(Reflection, RejectsWhatIsNotSpirv) {
  std::vector<uint32_t> words{0x12345678u, 0, 0, 0, 0};
  EXPECT_THROW(reflect_shader(words, "junk"), std::logic_error);
}

TEST_F(GpuTest, KernelRejectsAPushStructOfAnotherSize) {
  try {
    ctx().kernel<shaders::ScanPush>({"reduce_sum", Primitives::kReduceGroupSize});
    FAIL() << "expected an error";
  } catch (const std::logic_error& e) {
    std::string text = e.what();
    EXPECT_NE(text.find("reduce_sum"), std::string::npos) << text;
    EXPECT_NE(text.find(std::to_string(sizeof(shaders::ReduceSumPush))), std::string::npos) << text;
  }
  EXPECT_THROW(ctx().kernel<shaders::ReduceSumPush>({"reduce_sum", 64, {{SLAIM_MLP_SPEC_COLOUR_VEC4, 1}}}),
               std::logic_error);
  EXPECT_THROW(ctx().kernel<shaders::ReduceSumPush>({"no_such_shader", 64}), std::invalid_argument);
}

TEST_F(GpuTest, DispatchChecksTheBindingCountAgainstTheShader) {
  KernelRef<shaders::ReduceSumPush> reduce =
      ctx().kernel<shaders::ReduceSumPush>({"reduce_sum", Primitives::kReduceGroupSize});
  EXPECT_EQ((*reduce).shader_interface().bindings.size(), 2u);
  Buffer values(ctx(), 64, "values");
  Recorder recorder(ctx());
  recorder.begin();
  EXPECT_THROW(recorder.dispatch(reduce, {values}, shaders::ReduceSumPush{16, 4096}, 1), std::invalid_argument);
}

bool validation_available() {
  const char* off = std::getenv("SLAIM_TEST_NO_VALIDATION");
  return !(off && std::string(off) == "1");
}

// A private context whose validation messages, including those printed while it is
// destroyed, land in `messages`.
ContextOptions recording_options(std::vector<std::string>& messages) {
  ContextOptions options;
  options.validation = true;
  options.on_validation_message = [&messages](const ValidationMessage& m) { messages.push_back(m.text); };
  return options;
}

TEST(OwnedHandles, AKernelThatThrowsHalfWayLeavesNoObjectBehind) {
  if (!validation_available()) GTEST_SKIP() << "needs the validation layer";
  std::vector<std::string> messages;
  {
    // The layer names every object left alive when the device goes: a fence leaked on
    // purpose shows that it does, so silence below means nothing leaked.
    Context context(recording_options(messages));
    VkFenceCreateInfo info{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
    VkFence fence = VK_NULL_HANDLE;
    ASSERT_EQ(context.vk().vkCreateFence(context.device(), &info, nullptr, &fence), VK_SUCCESS);
  }
  ASSERT_TRUE(std::any_of(messages.begin(), messages.end(),
                          [](const std::string& m) { return m.find("VkFence") != std::string::npos; }))
      << "the validation layer did not report a leaked fence";

  messages.clear();
  {
    Context context(recording_options(messages));
    // The shader module exists when the push-constant size is found wrong.
    EXPECT_THROW(context.kernel<shaders::ScanPush>({"reduce_sum", Primitives::kReduceGroupSize}), std::logic_error);
    EXPECT_THROW(context.kernel<shaders::ReduceSumPush>({"reduce_sum", 64, {{SLAIM_MLP_SPEC_COLOUR_VEC4, 1}}}),
                 std::logic_error);
    Buffer buffer(context, 256, "texels");
    buffer.texel_view(VK_FORMAT_R32_SFLOAT, 0, 256);
  }
  for (const std::string& m : messages) ADD_FAILURE() << "Vulkan validation: " << m;
}

TEST(OwnedHandles, AContextWhoseDeviceCannotBeCreatedReleasesItsInstance) {
  if (!validation_available()) GTEST_SKIP() << "needs the validation layer";
  std::vector<std::string> messages;
  ContextOptions options = recording_options(messages);
  options.device = "no-such-device-xyz";
  EXPECT_THROW(Context context(options), UnsupportedError);
  for (const std::string& m : messages) ADD_FAILURE() << "Vulkan validation: " << m;
}

}  // namespace
}  // namespace slaim::gpu
