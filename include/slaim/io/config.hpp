#pragma once
// YAML configuration with `inherit_from` chains, read into typed option structs.
//
//   Config config = Config::load("configs/tum/fr1_desk.yaml");
//   ConfigReader reader(config);
//   reader.read("tracking.iterations", options.iterations, Range{1, 1000});
//   ...every option struct reads its keys...
//   reader.reject_unknown_keys();   // "configs/x.yaml: unknown key 'tracking.iters'"
//
// yaml-cpp stays an implementation detail, so this header needs only the standard library (and
// io/file.hpp).
#include <cstdint>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "slaim/io/file.hpp"

namespace slaim::io {

// Thrown for every configuration problem; what() names the file and the key, on one line (the
// file's own characters it quotes escaped, see one_line).
class ConfigError : public std::runtime_error {
 public:
  explicit ConfigError(std::string_view message) : std::runtime_error(one_line(message)) {}
};

// A merged configuration: a tree of maps whose leaves are scalars or sequences.
class Config {
 public:
  Config();
  ~Config();
  Config(const Config& other);
  Config& operator=(const Config& other);
  Config(Config&&) noexcept;
  Config& operator=(Config&&) noexcept;

  // Loads `path` and, recursively, the files its `inherit_from` names (a path relative to the
  // file that names it). The child overrides its parent key by key: maps merge recursively,
  // scalars and sequences replace. Cycles are rejected.
  static Config load(const std::filesystem::path& path);
  // Parses `yaml` as if it were the file `source_name` (whose folder anchors `inherit_from`).
  static Config parse(std::string_view yaml, const std::filesystem::path& source_name);

  // Sets one key from text parsed as YAML ("0.5", "[1, 2]", "tum"), as a command line's
  // `--set dataset.stride=2` does; `source` is named in later error messages.
  void set(std::string_view dotted_key, std::string_view yaml_value, std::string_view source = "command line");

  bool has(std::string_view dotted_key) const;
  // The file (or other source) that set a key; for a map, the one that set it last.
  std::string source_of(std::string_view dotted_key) const;
  // Every leaf key ("a.b.c"), sorted.
  std::vector<std::string> leaf_keys() const;
  // Files of the inheritance chain, the root ancestor first.
  const std::vector<std::filesystem::path>& files() const;
  // The top-level file (or source name) this config was loaded from.
  std::string name() const;

  // The merged configuration as YAML, with a comment naming the chain of files.
  std::string resolved_yaml() const;
  // Writes resolved_yaml() to `path` atomically (to keep beside a run's outputs).
  void write_resolved(const std::filesystem::path& path) const;

  struct Impl;  // public only so that the reader in config.cpp can reach the tree

 private:
  std::unique_ptr<Impl> impl_;
  friend class ConfigReader;
};

// Allowed values of a number, inclusive unless marked exclusive.
struct Range {
  double min = -std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
  bool min_exclusive = false;
  bool max_exclusive = false;

  static Range at_least(double low) { return Range{low}; }
  static Range greater_than(double low) { return Range{low, std::numeric_limits<double>::infinity(), true}; }
  static Range positive() { return greater_than(0.0); }
  static Range non_negative() { return at_least(0.0); }
  static Range unit_interval() { return Range{0.0, 1.0}; }
  static Range any() { return Range{}; }

  bool contains(double value) const;
  std::string describe() const;  // "[1, 1000]", "(0, inf)"
};

// Reads typed values out of a Config and remembers every key asked for, so that a key no
// option struct reads (usually a misspelling) is reported instead of silently ignored.
// Every read leaves `value` unchanged when the key is absent and returns whether it was present.
class ConfigReader {
 public:
  explicit ConfigReader(const Config& config);

  bool read(std::string_view key, bool& value);
  bool read(std::string_view key, int32_t& value, Range range = {});
  bool read(std::string_view key, int64_t& value, Range range = {});
  bool read(std::string_view key, uint32_t& value, Range range = {});
  bool read(std::string_view key, uint64_t& value, Range range = {});
  bool read(std::string_view key, float& value, Range range = {});
  bool read(std::string_view key, double& value, Range range = {});
  bool read(std::string_view key, std::string& value);
  // A path relative to the file that set the key becomes relative to the working directory.
  bool read_path(std::string_view key, std::filesystem::path& value);
  // Sequences; `length` 0 accepts any length. The range applies to every element.
  bool read(std::string_view key, std::vector<double>& value, Range range = {}, size_t length = 0);
  bool read(std::string_view key, std::vector<float>& value, Range range = {}, size_t length = 0);
  bool read(std::string_view key, std::vector<int32_t>& value, Range range = {}, size_t length = 0);
  bool read(std::string_view key, std::vector<std::string>& value, size_t length = 0);
  // `null` (or `~`) in the file resets the value to nullopt.
  bool read(std::string_view key, std::optional<double>& value, Range range = {});

  // An enumeration by name: `names` maps each accepted spelling to its value.
  template <typename Enum>
  bool read_enum(std::string_view key, Enum& value, const std::vector<std::pair<std::string, Enum>>& names) {
    std::string text;
    std::vector<std::string> spellings;
    for (const auto& [name, _] : names) spellings.push_back(name);
    if (!read_choice(key, text, spellings)) return false;
    for (const auto& [name, v] : names)
      if (name == text) value = v;
    return true;
  }

  // A value is required: throws naming the key when it is absent.
  void require(std::string_view key) const;

  // Throws naming the first key of the config that no read asked for.
  void reject_unknown_keys() const;
  // Marks a whole subtree as read (for a section another component parses on its own).
  void accept_subtree(std::string_view prefix);

  const Config& config() const { return config_; }
  const std::set<std::string, std::less<>>& keys_read() const { return keys_read_; }

 private:
  bool read_choice(std::string_view key, std::string& value, const std::vector<std::string>& choices);
  const Config& config_;
  std::set<std::string, std::less<>> keys_read_;
  std::set<std::string, std::less<>> subtrees_read_;
};

}  // namespace slaim::io
