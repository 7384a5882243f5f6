#pragma once
// What every fuzz target shares: the input written to a file (the parsers read files), and the
// rule that a parser given bad bytes throws its documented exception with a message naming the
// file, and nothing else: any other exception, or a message that does not say where, aborts,
// which libFuzzer and the corpus runner (corpus_main.cpp) report as a failure.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <string_view>

namespace slaim::fuzz {

// The folder of this process's input files, removed when the process ends normally.
struct InputFolder {
  std::filesystem::path path =
      std::filesystem::temp_directory_path() / ("slaim_fuzz_" + std::to_string(static_cast<long>(getpid())));
  ~InputFolder() {
    std::error_code ignored;
    std::filesystem::remove_all(path, ignored);
  }
};
inline const InputFolder input_folder;

// A file of this process's own, rewritten for every input; its name is `name` ("rgb.txt",
// "map.yaml") for parsers that care.
inline std::filesystem::path write_input(const uint8_t* data, size_t size, const std::string& name) {
  std::filesystem::create_directories(input_folder.path);
  const std::filesystem::path path = input_folder.path / name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  if (!out.flush()) {
    std::fprintf(stderr, "fuzz: cannot write %s\n", path.string().c_str());
    std::abort();
  }
  return path;
}

[[noreturn]] inline void fail(const std::string& what) {
  std::fprintf(stderr, "fuzz: %s\n", what.c_str());
  std::abort();
}

// Runs `parse`; an exception of type Documented is accepted when its message is one line that
// contains `where` (the file's name), anything else aborts.
template <typename Documented = std::runtime_error, typename Parse>
void expect_parsed_or_rejected(std::string_view where, Parse&& parse) {
  try {
    parse();
  } catch (const Documented& e) {
    const std::string_view message = e.what();
    if (message.find(where) == std::string_view::npos)
      fail("the error does not name '" + std::string(where) + "': " + std::string(message));
    if (message.find('\n') != std::string_view::npos) fail("the error is not one line: " + std::string(message));
  } catch (const std::exception& e) {
    fail(std::string("undocumented exception: ") + e.what());
  }
}

}  // namespace slaim::fuzz
