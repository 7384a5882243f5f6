#pragma once
// Reading a small YAML file (camera files, checkpoint descriptions) with errors that name it.
#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <string>

#include "slaim/io/file.hpp"

namespace slaim::io {

// Throws std::runtime_error "<path>: cannot open <what>" or "<path>: not valid YAML (...)".
inline YAML::Node load_yaml_file(const std::filesystem::path& path, const std::string& what) {
  const std::string text = read_file(path, what);
  try {
    return YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(path.string() + ": not valid YAML (" + one_line(e.msg) + ")");
  }
}

}  // namespace slaim::io
