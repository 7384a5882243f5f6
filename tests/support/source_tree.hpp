#pragma once
#include <filesystem>

namespace slaim::test {

// The repository's root, as CMake gave it: __FILE__ may be relative to the build folder (a
// compiler launcher such as ccache with CCACHE_BASEDIR rewrites it), so tests do not use it.
std::filesystem::path source_tree();

}  // namespace slaim::test
