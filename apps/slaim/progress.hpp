#pragma once
// The progress of a long step (frames, views, the mesh) as one line on stderr, rewritten in
// place, so that stdout keeps only results.
#include <cstddef>
#include <string>

namespace slaim::app {

class ProgressLine {
 public:
  ProgressLine() = default;
  ProgressLine(const ProgressLine&) = delete;
  ProgressLine& operator=(const ProgressLine&) = delete;
  ~ProgressLine() { finish(); }

  // Replaces the line with `text`, blanking what a longer earlier text left.
  void show(const std::string& text);
  // Ends the line (a newline once something was shown), so that later output starts below it.
  void finish();

 private:
  size_t shown_ = 0;  // characters on the line; 0: nothing shown since the last finish()
};

}  // namespace slaim::app
