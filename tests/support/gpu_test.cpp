#include "support/gpu_test.hpp"

#include <cstdio>
#include <cstdlib>
#include <unistd.h>
#include <memory>
#include <vector>

namespace slaim::test {
namespace {

// SLAIM_TEST_NO_VALIDATION=1 runs on machines without the layer (a GPU host, say); the
// suite as CI runs it always has validation on.
bool validation_wanted() {
  const char* off = std::getenv("SLAIM_TEST_NO_VALIDATION");
  return !(off && std::string(off) == "1");
}

// Before any Vulkan call of the tests that use the shared contexts.
const bool kDriverSelected = [] {
  select_test_driver();
  return true;
}();

std::unique_ptr<gpu::Context>& cas_slot() {
  static std::unique_ptr<gpu::Context> slot;
  return slot;
}

}  // namespace

void select_test_driver() {
  const std::string icd = SLAIM_TEST_ICD;
  if (!icd.empty() && !std::getenv("VK_DRIVER_FILES") && !std::getenv("VK_ICD_FILENAMES")) {
    setenv("VK_DRIVER_FILES", icd.c_str(), 0);
    setenv("VK_ICD_FILENAMES", icd.c_str(), 0);
  }
}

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

namespace {
// Removes the scratch folders of a test that passed, so that runs of the suite do not fill the
// temporary folder; a failed test's are kept, and named, for a look at what it wrote.
class ScratchCleanup : public ::testing::EmptyTestEventListener {
 public:
  void add(const std::filesystem::path& folder) { folders_.push_back(folder); }
  void OnTestEnd(const ::testing::TestInfo& info) override {
    for (const auto& folder : folders_) {
      if (info.result()->Passed()) {
        std::error_code ignored;
        std::filesystem::remove_all(folder, ignored);
      } else {
        std::printf("kept the failed test's scratch folder %s\n", folder.string().c_str());
      }
    }
    folders_.clear();
  }

 private:
  std::vector<std::filesystem::path> folders_;
};

ScratchCleanup& scratch_cleanup() {
  // The listener list owns it once appended; tests run one at a time within a process.
  static ScratchCleanup* cleanup = [] {
    auto* listener = new ScratchCleanup;
    ::testing::UnitTest::GetInstance()->listeners().Append(listener);
    return listener;
  }();
  return *cleanup;
}
}  // namespace

std::filesystem::path scratch_directory(const std::string& prefix) {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string name = prefix + "_" + (info ? std::string(info->test_suite_name()) + "_" + info->name() : "global") +
                     "_" + std::to_string(getpid());
  for (char& c : name)
    if (c == '/') c = '_';
  auto path = std::filesystem::temp_directory_path() / name;
  std::filesystem::remove_all(path);
  std::filesystem::create_directories(path);
  scratch_cleanup().add(path);
  return path;
}

std::filesystem::path shared_data() {
  const char* dir = std::getenv("SLAIM_SHARED_DATA");
  return dir ? std::filesystem::path(dir) : std::filesystem::path(SLAIM_TEST_SHARED_DATA);
}

std::filesystem::path shared_dataset_or_skip(const std::string& name, const std::string& marker) {
  const std::filesystem::path folder = shared_data() / name;
  if (std::filesystem::exists(folder / marker)) return folder;
  const char* required = std::getenv("SLAIM_REQUIRE_SHARED_DATA");
  const std::string message = "shared data set " + name + " not found at " + folder.string() +
                              " (set SLAIM_SHARED_DATA to the folder holding it)";
  if (required && std::string(required) == "1") {
    ADD_FAILURE() << message << "; SLAIM_REQUIRE_SHARED_DATA=1 requires it";
  } else {
    // GTEST_SKIP returns from the function it is written in; the lambda keeps this one's return.
    [&] { GTEST_SKIP() << message; }();
  }
  return {};
}

}  // namespace slaim::test
