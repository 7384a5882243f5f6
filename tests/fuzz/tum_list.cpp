// TUM RGB-D image lists (rgb.txt, depth.txt): "timestamp file" lines.
#include "dataset_sequence.hpp"
#include "fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::filesystem::path path = slaim::fuzz::write_input(data, size, "rgb.txt");
  slaim::fuzz::expect_parsed_or_rejected(path.string(), [&] { (void)slaim::io::detail::read_tum_file_list(path); });
  return 0;
}
