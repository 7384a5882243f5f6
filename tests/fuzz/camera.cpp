// Camera files: camera.yaml of a folder dataset and the one slaim run and slaim synth write
// (slaim eval mesh --camera); the same bytes go through both readers.
#include "dataset_sequence.hpp"
#include "fuzz_input.hpp"
#include "slaim/io/synthetic.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace slaim;
  const std::filesystem::path path = fuzz::write_input(data, size, "camera.yaml");
  fuzz::expect_parsed_or_rejected(path.string(), [&] { (void)io::read_camera_file(path); });
  fuzz::expect_parsed_or_rejected(path.string(), [&] { (void)io::detail::read_folder_camera(path); });
  return 0;
}
