#pragma once
// Reading and writing whole files, shared by every reader and writer of slaim's files.
#include <filesystem>
#include <functional>
#include <sstream>
#include <string>
#include <string_view>

namespace slaim::io {

// Calls `parse` for each data line of a TUM-style text file (blank lines and '#' comments
// skipped) with its fields and 1-based line number; throws naming the file if it cannot open.
void for_each_data_line(const std::filesystem::path& path,
                        const std::function<void(std::istringstream& fields, size_t line_number)>& parse);

// The whole file as bytes; throws std::runtime_error "<path>: cannot open <what>" when it
// cannot be opened and "<path>: read failed" when reading fails.
std::string read_file(const std::filesystem::path& path, const std::string& what);

// `message` with its control characters written as \n, \r, \t or \xNN, so that an error quoting
// bytes of a damaged file stays one line.
std::string one_line(std::string_view message);

// Writes `contents` to `path` atomically (temporary file in the same folder, then rename).
void write_file_atomically(const std::filesystem::path& path, const std::string& contents);

}  // namespace slaim::io
