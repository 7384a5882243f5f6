#include "slaim/io/config.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <sstream>

#include "slaim/io/file.hpp"

namespace slaim::io {

namespace fs = std::filesystem;

struct Config::Impl {
  YAML::Node root = YAML::Node(YAML::NodeType::Map);
  std::map<std::string, std::string, std::less<>> sources;  // dotted key -> file that set it
  std::vector<fs::path> files;                               // inheritance chain, root first
  std::string name;
};

namespace {

constexpr std::string_view kInheritKey = "inherit_from";

std::vector<std::string> split_key(std::string_view dotted_key) {
  std::vector<std::string> parts;
  size_t start = 0;
  while (true) {
    size_t dot = dotted_key.find('.', start);
    parts.emplace_back(dotted_key.substr(start, dot == std::string_view::npos ? std::string_view::npos : dot - start));
    if (parts.back().empty()) throw ConfigError("invalid key '" + std::string(dotted_key) + "': empty component");
    if (dot == std::string_view::npos) break;
    start = dot + 1;
  }
  return parts;
}

std::string join_key(const std::string& prefix, const std::string& name) {
  return prefix.empty() ? name : prefix + "." + name;
}

// A const lookup never inserts (operator[] on a non-const node would).
YAML::Node find_node(const YAML::Node& root, std::string_view dotted_key) {
  // reset() rebinds; plain assignment between yaml-cpp nodes would overwrite the tree.
  YAML::Node current;
  current.reset(root);
  for (const std::string& part : split_key(dotted_key)) {
    if (!current.IsMap()) return YAML::Node(YAML::NodeType::Undefined);
    const YAML::Node& map = current;
    YAML::Node child = map[part];
    if (!child.IsDefined()) return YAML::Node(YAML::NodeType::Undefined);
    current.reset(child);
  }
  return current;
}

std::string describe_kind(const YAML::Node& node) {
  switch (node.Type()) {
    case YAML::NodeType::Map: return "a map";
    case YAML::NodeType::Sequence: return "a sequence";
    case YAML::NodeType::Null: return "null";
    case YAML::NodeType::Scalar: return "'" + node.Scalar() + "'";
    default: return "nothing";
  }
}

void erase_sources_under(std::map<std::string, std::string, std::less<>>& sources, const std::string& key) {
  sources.erase(key);
  const std::string prefix = key + ".";
  for (auto it = sources.lower_bound(prefix); it != sources.end() && it->first.compare(0, prefix.size(), prefix) == 0;)
    it = sources.erase(it);
}

void record_sources(const YAML::Node& node, const std::string& key, const std::string& source,
                    std::map<std::string, std::string, std::less<>>& sources) {
  sources[key] = source;
  if (node.IsMap())
    for (const auto& entry : node) record_sources(entry.second, join_key(key, entry.first.Scalar()), source, sources);
}

void check_keys(const YAML::Node& node, const std::string& prefix, const std::string& file) {
  if (!node.IsMap()) return;
  for (const auto& entry : node) {
    if (!entry.first.IsScalar())
      throw ConfigError(file + ": a key under '" + prefix + "' is not a plain name");
    const std::string& name = entry.first.Scalar();
    if (name.empty() || name.find('.') != std::string::npos)
      throw ConfigError(file + ": key '" + join_key(prefix, name) + "': names may not be empty or contain '.'");
    check_keys(entry.second, join_key(prefix, name), file);
  }
}

// Child overrides parent key by key; maps merge recursively, everything else replaces.
void merge_into(YAML::Node target, const YAML::Node& overlay, const std::string& prefix, const std::string& source,
                std::map<std::string, std::string, std::less<>>& sources) {
  for (const auto& entry : overlay) {
    const std::string name = entry.first.Scalar();
    const std::string key = join_key(prefix, name);
    const YAML::Node& existing_view = target;
    YAML::Node existing = existing_view[name];
    if (existing.IsDefined() && existing.IsMap() && entry.second.IsMap()) {
      sources[key] = source;
      merge_into(existing, entry.second, key, source, sources);
    } else {
      erase_sources_under(sources, key);
      target[name] = YAML::Clone(entry.second);
      record_sources(entry.second, key, source, sources);
    }
  }
}

YAML::Node parse_document(std::string_view text, const std::string& source) {
  YAML::Node document;
  try {
    document = YAML::Load(std::string(text));
  } catch (const YAML::Exception& e) {
    throw ConfigError(source + ":" + std::to_string(e.mark.line + 1) + ": invalid YAML: " + e.msg);
  }
  if (document.IsNull() || !document.IsDefined()) return YAML::Node(YAML::NodeType::Map);
  if (!document.IsMap()) throw ConfigError(source + ": expected a map of keys at the top level, got " + describe_kind(document));
  check_keys(document, "", source);
  return document;
}

std::string read_text_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(path.string() + ": cannot open config file");
  std::ostringstream contents;
  contents << in.rdbuf();
  return contents.str();
}

void resolve(Config::Impl& impl, std::string_view text, const fs::path& source_path, std::vector<fs::path>& chain) {
  const std::string source = source_path.string();
  YAML::Node document = parse_document(text, source);
  const YAML::Node& document_view = document;
  YAML::Node parent_name = document_view[std::string(kInheritKey)];
  if (parent_name.IsDefined()) {
    if (!parent_name.IsScalar() || parent_name.Scalar().empty())
      throw ConfigError(source + ": key 'inherit_from': expected a file name, got " + describe_kind(parent_name));
    fs::path parent = source_path.parent_path() / parent_name.Scalar();
    if (!fs::exists(parent))
      throw ConfigError(source + ": key 'inherit_from': file '" + parent.string() + "' does not exist");
    fs::path canonical = fs::weakly_canonical(parent);
    for (const fs::path& seen : chain)
      if (seen == canonical) throw ConfigError(source + ": key 'inherit_from': cycle through '" + parent.string() + "'");
    chain.push_back(canonical);
    resolve(impl, read_text_file(parent), parent, chain);
    document.remove(std::string(kInheritKey));
  }
  impl.files.push_back(source_path);
  merge_into(impl.root, document, "", source, impl.sources);
}

void collect_leaves(const YAML::Node& node, const std::string& prefix, std::vector<std::string>& keys) {
  if (node.IsMap()) {
    for (const auto& entry : node) collect_leaves(entry.second, join_key(prefix, entry.first.Scalar()), keys);
  } else if (!prefix.empty()) {
    keys.push_back(prefix);
  }
}

size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<size_t> row(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diagonal = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      size_t above = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = above;
    }
  }
  return row[b.size()];
}

std::string format_number(double value) {
  if (std::isinf(value)) return value > 0 ? "inf" : "-inf";
  std::ostringstream out;
  out << std::setprecision(15) << value;
  return out.str();
}

}  // namespace

Config::Config() : impl_(std::make_unique<Impl>()) {}
Config::~Config() = default;
Config::Config(Config&&) noexcept = default;
Config& Config::operator=(Config&&) noexcept = default;
Config::Config(const Config& other) : impl_(std::make_unique<Impl>(*other.impl_)) {
  impl_->root.reset(YAML::Clone(other.impl_->root));  // a deep copy, not a shared tree
}
Config& Config::operator=(const Config& other) {
  if (this != &other) {
    *impl_ = *other.impl_;
    impl_->root.reset(YAML::Clone(other.impl_->root));  // a deep copy, not a shared tree
  }
  return *this;
}

Config Config::load(const fs::path& path) {
  if (!fs::exists(path)) throw ConfigError(path.string() + ": config file does not exist");
  Config config;
  std::vector<fs::path> chain{fs::weakly_canonical(path)};
  resolve(*config.impl_, read_text_file(path), path, chain);
  config.impl_->name = path.string();
  return config;
}

Config Config::parse(std::string_view yaml, const fs::path& source_name) {
  Config config;
  std::vector<fs::path> chain{fs::weakly_canonical(source_name)};
  resolve(*config.impl_, yaml, source_name, chain);
  config.impl_->name = source_name.string();
  return config;
}

void Config::set(std::string_view dotted_key, std::string_view yaml_value, std::string_view source) {
  const std::string source_name(source);
  std::vector<std::string> parts = split_key(dotted_key);
  YAML::Node value;
  try {
    value = YAML::Load(std::string(yaml_value));
  } catch (const YAML::Exception& e) {
    throw ConfigError(source_name + ": key '" + std::string(dotted_key) + "': invalid YAML value '" +
                      std::string(yaml_value) + "': " + e.msg);
  }
  check_keys(value, std::string(dotted_key), source_name);
  YAML::Node overlay(YAML::NodeType::Map);
  YAML::Node innermost = overlay;
  for (size_t i = 0; i + 1 < parts.size(); ++i) {
    innermost[parts[i]] = YAML::Node(YAML::NodeType::Map);
    innermost.reset(innermost[parts[i]]);
  }
  innermost[parts.back()] = value;
  // An intermediate key that holds a scalar would silently be replaced by a map: refuse.
  std::string prefix;
  for (size_t i = 0; i + 1 < parts.size(); ++i) {
    prefix = join_key(prefix, parts[i]);
    YAML::Node existing = find_node(impl_->root, prefix);
    if (existing.IsDefined() && !existing.IsMap())
      throw ConfigError(source_name + ": key '" + std::string(dotted_key) + "': '" + prefix + "' is " +
                        describe_kind(existing) + ", not a map");
  }
  merge_into(impl_->root, overlay, "", source_name, impl_->sources);
}

bool Config::has(std::string_view dotted_key) const { return find_node(impl_->root, dotted_key).IsDefined(); }

std::string Config::source_of(std::string_view dotted_key) const {
  auto it = impl_->sources.find(dotted_key);
  return it == impl_->sources.end() ? impl_->name : it->second;
}

std::vector<std::string> Config::leaf_keys() const {
  std::vector<std::string> keys;
  collect_leaves(impl_->root, "", keys);
  std::sort(keys.begin(), keys.end());
  return keys;
}

const std::vector<fs::path>& Config::files() const { return impl_->files; }
std::string Config::name() const { return impl_->name; }

std::string Config::resolved_yaml() const {
  YAML::Emitter out;
  out << impl_->root;
  std::string header = "# resolved configuration; files, the root ancestor first:\n";
  for (const fs::path& file : impl_->files) header += "#   " + file.string() + "\n";
  return header + out.c_str() + "\n";
}

void Config::write_resolved(const fs::path& path) const { write_file_atomically(path, resolved_yaml()); }

// ---- Range ----

bool Range::contains(double value) const {
  if (std::isnan(value)) return false;
  if (min_exclusive ? !(value > min) : !(value >= min)) return false;
  if (max_exclusive ? !(value < max) : !(value <= max)) return false;
  return true;
}

std::string Range::describe() const {
  return std::string(min_exclusive || std::isinf(min) ? "(" : "[") + format_number(min) + ", " + format_number(max) +
         (max_exclusive || std::isinf(max) ? ")" : "]");
}

// ---- ConfigReader ----

namespace {

struct Lookup {
  YAML::Node node;
  std::string source;
};

[[noreturn]] void fail(const Lookup& found, std::string_view key, const std::string& expected) {
  throw ConfigError(found.source + ": key '" + std::string(key) + "': expected " + expected + ", got " +
                    describe_kind(found.node));
}

std::string range_suffix(const Range& range) {
  if (std::isinf(range.min) && std::isinf(range.max)) return "";
  return " in " + range.describe();
}

bool parse_double(const std::string& text, double& value) {
  if (text.empty()) return false;
  std::string normalized = text;
  // YAML spells infinity .inf; strtod spells it inf.
  if (normalized == ".inf" || normalized == "+.inf" || normalized == ".Inf") normalized = "inf";
  if (normalized == "-.inf" || normalized == "-.Inf") normalized = "-inf";
  if (normalized == ".nan" || normalized == ".NaN") return false;
  const char* begin = normalized.c_str();
  char* end = nullptr;
  errno = 0;
  value = std::strtod(begin, &end);
  if (end == begin || *end != '\0' || errno == ERANGE) return false;
  return !std::isnan(value);
}

bool parse_integer(const std::string& text, long long& value) {
  if (text.empty()) return false;
  const char* begin = text.c_str();
  char* end = nullptr;
  errno = 0;
  value = std::strtoll(begin, &end, 10);
  return end != begin && *end == '\0' && errno != ERANGE;
}

double scalar_number(const Lookup& found, const YAML::Node& node, std::string_view key, const Range& range) {
  double value = 0;
  if (!node.IsScalar() || !parse_double(node.Scalar(), value) || !range.contains(value)) {
    Lookup element{node, found.source};
    fail(element, key, "a number" + range_suffix(range));
  }
  return value;
}

template <typename Int>
Int scalar_integer(const Lookup& found, const YAML::Node& node, std::string_view key, const Range& range) {
  long long value = 0;
  bool ok = node.IsScalar() && parse_integer(node.Scalar(), value) && range.contains(static_cast<double>(value));
  if constexpr (std::is_unsigned_v<Int>) {
    ok = ok && value >= 0 && static_cast<unsigned long long>(value) <= std::numeric_limits<Int>::max();
  } else {
    ok = ok && value >= std::numeric_limits<Int>::min() && value <= std::numeric_limits<Int>::max();
  }
  if (!ok) {
    const std::string kind = std::is_unsigned_v<Int> ? "a non-negative integer" : "an integer";
    fail(Lookup{node, found.source}, key, kind + range_suffix(range));
  }
  return static_cast<Int>(value);
}

template <typename T, typename Convert>
bool read_sequence(const Lookup& found, std::string_view key, std::vector<T>& value, size_t length,
                   const std::string& element_name, Convert convert) {
  const std::string expected = length ? "a sequence of " + std::to_string(length) + " " + element_name
                                      : "a sequence of " + element_name;
  if (!found.node.IsSequence()) fail(found, key, expected);
  if (length && found.node.size() != length)
    throw ConfigError(found.source + ": key '" + std::string(key) + "': expected " + expected + ", got " +
                      std::to_string(found.node.size()) + " elements");
  std::vector<T> result;
  for (size_t i = 0; i < found.node.size(); ++i) {
    const YAML::Node& sequence = found.node;
    result.push_back(convert(sequence[i], std::string(key) + "[" + std::to_string(i) + "]"));
  }
  value = std::move(result);
  return true;
}

}  // namespace

ConfigReader::ConfigReader(const Config& config) : config_(config) {}

#define SLAIM_LOOKUP_OR_RETURN(found, key)                                               \
  keys_read_.emplace(key);                                                               \
  Lookup found{find_node(config_.impl_->root, key), config_.source_of(key)};            \
  if (!found.node.IsDefined()) return false

bool ConfigReader::read(std::string_view key, bool& value) {
  SLAIM_LOOKUP_OR_RETURN(found, key);
  static const std::vector<std::string> truths{"true", "True", "TRUE", "yes", "Yes", "on", "On"};
  static const std::vector<std::string> falsehoods{"false", "False", "FALSE", "no", "No", "off", "Off"};
  if (found.node.IsScalar()) {
    const std::string& text = found.node.Scalar();
    if (std::find(truths.begin(), truths.end(), text) != truths.end()) return value = true, true;
    if (std::find(falsehoods.begin(), falsehoods.end(), text) != falsehoods.end()) return value = false, true;
  }
  fail(found, key, "true or false");
}

bool ConfigReader::read(std::string_view key, int32_t& value, Range range) {
  SLAIM_LOOKUP_OR_RETURN(found, key);
  value = scalar_integer<int32_t>(found, found.node, key, range);
  return true;
}
bool ConfigReader::read(std::string_view key, int64_t& value, Range range) {
  SLAIM_LOOKUP_OR_RETURN(found, key);
  value = scalar_integer<int64_t>(found, found.node, key, range);
  return true;
}
bool ConfigReader::read(std::string_view key, uint32_t& value, Range range) {
  SLAIM_LOOKUP_OR_RETURN(found, key);
  value = scalar_integer<uint32_t>(found, found.node, key, range);
  return true;
}
bool ConfigReader::read(std::string_view key, uint64_t& value, Range range) {
  SLAIM_LOOKUP_OR_RETURN(found, key);
  value = scalar_integer<uint64_t>(found, found.node, key, range);
  return true;
}
bool ConfigReader::read(std::string_view key, float& value, Range range) {
  SLAIM_LOOKUP_OR_RETURN(found, key);
  double wide = scalar_number(found, found.node, key, range);
  if (std::isfinite(wide) && std::abs(wide) > std::numeric_limits<float>::max())
    fail(found, key, "a number that fits a float");
  value = static_cast<float>(wide);
  return true;
}
bool ConfigReader::read(std::string_view key, double& value, Range range) {
  SLAIM_LOOKUP_OR_RETURN(found, key);
  value = scalar_number(found, found.node, key, range);
  return true;
}
bool ConfigReader::read(std::string_view key, std::optional<double>& value, Range range) {
  SLAIM_LOOKUP_OR_RETURN(found, key);
  if (found.node.IsNull()) {
    value.reset();
    return true;
  }
  value = scalar_number(found, found.node, key, range);
  return true;
}
bool ConfigReader::read(std::string_view key, std::string& value) {
  SLAIM_LOOKUP_OR_RETURN(found, key);
  if (!found.node.IsScalar()) fail(found, key, "a string");
  value = found.node.Scalar();
  return true;
}

bool ConfigReader::read_path(std::string_view key, fs::path& value) {
  std::string text;
  if (!read(key, text)) return false;
  fs::path path(text);
  if (path.is_relative()) {
    const std::string source = config_.source_of(key);
    const auto& files = config_.files();
    if (std::find(files.begin(), files.end(), fs::path(source)) != files.end())
      path = fs::path(source).parent_path() / path;
  }
  value = path.lexically_normal();
  return true;
}

bool ConfigReader::read(std::string_view key, std::vector<double>& value, Range range, size_t length) {
  SLAIM_LOOKUP_OR_RETURN(found, key);
  return read_sequence(found, key, value, length, "numbers" + range_suffix(range),
                       [&](const YAML::Node& node, const std::string& name) {
                         return scalar_number(found, node, name, range);
                       });
}
bool ConfigReader::read(std::string_view key, std::vector<float>& value, Range range, size_t length) {
  SLAIM_LOOKUP_OR_RETURN(found, key);
  return read_sequence(found, key, value, length, "numbers" + range_suffix(range),
                       [&](const YAML::Node& node, const std::string& name) {
                         return static_cast<float>(scalar_number(found, node, name, range));
                       });
}
bool ConfigReader::read(std::string_view key, std::vector<int32_t>& value, Range range, size_t length) {
  SLAIM_LOOKUP_OR_RETURN(found, key);
  return read_sequence(found, key, value, length, "integers" + range_suffix(range),
                       [&](const YAML::Node& node, const std::string& name) {
                         return scalar_integer<int32_t>(found, node, name, range);
                       });
}
bool ConfigReader::read(std::string_view key, std::vector<std::string>& value, size_t length) {
  SLAIM_LOOKUP_OR_RETURN(found, key);
  return read_sequence(found, key, value, length, "strings", [&](const YAML::Node& node, const std::string& name) {
    if (!node.IsScalar()) fail(Lookup{node, found.source}, name, "a string");
    return node.Scalar();
  });
}

bool ConfigReader::read_choice(std::string_view key, std::string& value, const std::vector<std::string>& choices) {
  SLAIM_LOOKUP_OR_RETURN(found, key);
  std::string expected = "one of";
  for (size_t i = 0; i < choices.size(); ++i) expected += (i ? ", " : " ") + choices[i];
  if (!found.node.IsScalar() || std::find(choices.begin(), choices.end(), found.node.Scalar()) == choices.end())
    fail(found, key, expected);
  value = found.node.Scalar();
  return true;
}

#undef SLAIM_LOOKUP_OR_RETURN

void ConfigReader::require(std::string_view key) const {
  if (!config_.has(key)) throw ConfigError(config_.name() + ": missing required key '" + std::string(key) + "'");
}

void ConfigReader::accept_subtree(std::string_view prefix) { subtrees_read_.emplace(prefix); }

void ConfigReader::reject_unknown_keys() const {
  for (const std::string& key : config_.leaf_keys()) {
    if (keys_read_.count(key)) continue;
    bool accepted = false;
    for (const std::string& prefix : subtrees_read_)
      if (key == prefix || (key.size() > prefix.size() && key.compare(0, prefix.size(), prefix) == 0 &&
                            key[prefix.size()] == '.'))
        accepted = true;
    if (accepted) continue;
    // A known section given a value instead of its keys ("tracking: 5").
    const std::string section = key + ".";
    for (const std::string& known : keys_read_)
      if (known.compare(0, section.size(), section) == 0)
        throw ConfigError(config_.source_of(key) + ": key '" + key + "' is a section: expected a map of its keys (" +
                          known + ", ...), got a single value");
    std::string message = config_.source_of(key) + ": unknown key '" + key + "'";
    std::string closest;
    size_t best = std::numeric_limits<size_t>::max();
    for (const std::string& known : keys_read_) {
      size_t distance = edit_distance(key, known);
      bool near_miss = distance <= std::max<size_t>(2, known.size() / 3);
      if (near_miss && distance < best) best = distance, closest = known;
    }
    if (!closest.empty()) message += " (did you mean '" + closest + "'?)";
    throw ConfigError(message);
  }
}

}  // namespace slaim::io
