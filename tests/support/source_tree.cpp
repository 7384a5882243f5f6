#include "support/source_tree.hpp"

namespace slaim::test {

std::filesystem::path source_tree() { return SLAIM_SOURCE_TREE; }

}  // namespace slaim::test
