// The checkpoint's files that are parsed before the device is used: map.yaml, keyframes.txt and
// occupancy.bin (for a grid of resolution 4). The same bytes go through all three.
#include "checkpoint_files.hpp"
#include "fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace slaim;
  const std::filesystem::path map = fuzz::write_input(data, size, "map.yaml");
  fuzz::expect_parsed_or_rejected(map.string(), [&] { (void)io::detail::read_checkpoint_map(map); });
  const std::filesystem::path keyframes = fuzz::write_input(data, size, "keyframes.txt");
  fuzz::expect_parsed_or_rejected(keyframes.string(), [&] { (void)io::detail::read_checkpoint_keyframes(keyframes); });
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  constexpr uint32_t kResolution = 4, kWords = 2, kCells = 64;  // 64 cells, one bit each in 32-bit words
  fuzz::expect_parsed_or_rejected("occupancy.bin", [&] {
    const io::detail::OccupancyFile file = io::detail::parse_occupancy_file(bytes, "occupancy.bin", kResolution, kWords, kCells);
    if (file.forced.size() != kWords || file.seen.size() != kWords || file.thickness.size() != kCells)
      fuzz::fail("occupancy.bin parsed into arrays of the wrong size");
  });
  return 0;
}
