#include "support/gpu_test.hpp"

#include <cstdlib>
#include <memory>

namespace slaim::test {
namespace {

// SLAIM_TEST_NO_VALIDATION=1 runs on machines without the layer (a GPU host, say); the
// suite as CI runs it always has validation on.
bool validation_wanted() {
  const char* off = std::getenv("SLAIM_TEST_NO_VALIDATION");
  return !(off && std::string(off) == "1");
}

std::unique_ptr<gpu::Context>& cas_slot() {
  static std::unique_ptr<gpu::Context> slot;
  return slot;
}

}  // namespace

gpu::Context& context() {
  static gpu::Context shared([] {
    gpu::ContextOptions options;
    options.validation = validation_wanted();
    return options;
  }());
  return shared;
}

gpu::Context& cas_context() {
  auto& slot = cas_slot();
  if (!slot) {
    gpu::ContextOptions options;
    options.validation = validation_wanted();
    options.force_cas_atomics = true;
    slot = std::make_unique<gpu::Context>(options);
  }
  return *slot;
}

gpu::Context& GpuTest::cas_context_if_created() { return cas_slot() ? *cas_slot() : context(); }

void expect_no_validation_messages(gpu::Context& context) {
  for (const auto& message : context.take_validation_messages()) ADD_FAILURE() << "Vulkan validation: " << message.text;
}

std::filesystem::path shared_data() {
  const char* dir = std::getenv("SLAIM_SHARED_DATA");
  return dir ? std::filesystem::path(dir) : std::filesystem::path("../shared/data");
}

}  // namespace slaim::test
