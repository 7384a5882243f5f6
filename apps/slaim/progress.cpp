#include "progress.hpp"

#include <cstdio>

namespace slaim::app {

void ProgressLine::show(const std::string& text) {
  const int padding = shown_ > text.size() ? static_cast<int>(shown_ - text.size()) : 0;
  std::fprintf(stderr, "\r%s%*s", text.c_str(), padding, "");
  std::fflush(stderr);
  shown_ = text.size() + static_cast<size_t>(padding);
  if (shown_ == 0) shown_ = 1;  // an empty text still leaves a line to end
}

void ProgressLine::finish() {
  if (shown_ == 0) return;
  std::fprintf(stderr, "\n");
  std::fflush(stderr);
  shown_ = 0;
}

}  // namespace slaim::app
