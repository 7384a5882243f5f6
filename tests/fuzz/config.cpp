// The configuration reader: YAML text -> Config -> every option struct slaim run reads.
#include "fuzz_input.hpp"
#include "slaim/io/config.hpp"
#include "slaim/io/dataset.hpp"
#include "slaim/io/slam_options.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace slaim;
  const std::string_view yaml(reinterpret_cast<const char*>(data), size);
  slam::SlamOptions options;
  bool read = false;
  fuzz::expect_parsed_or_rejected<io::ConfigError>("fuzz.yaml", [&] {
    io::Config config = io::Config::parse(yaml, "fuzz.yaml");
    io::ConfigReader reader(config);
    io::DatasetOptions dataset;
    dataset.read(reader);
    io::read_slam_options(reader, options);
    reader.reject_unknown_keys();
    (void)config.resolved_yaml();
    (void)config.leaf_keys();
    read = true;
  });
  // Consistency between keys is checked where the options are used; its errors name the keys.
  if (read) fuzz::expect_parsed_or_rejected<std::invalid_argument>("", [&] { options.validate(); });
  return 0;
}
