#include "slaim/field/parameter_store.hpp"

#include <cmath>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <system_error>
#include <unistd.h>

#include "slaim/gpu/context.hpp"
#include "slaim/gpu/primitives.hpp"
#include "slaim/shaders/field.h"

namespace slaim::field {
namespace {

constexpr char kMagic[8] = {'S', 'L', 'A', 'I', 'M', 'P', 'R', 'M'};
constexpr uint32_t kFormatVersion = 1;
constexpr uint32_t kAdamGroupSize = 256;

uint64_t fnv1a(const uint8_t* data, size_t bytes) {
  uint64_t hash = 1469598103934665603ull;
  for (size_t i = 0; i < bytes; ++i) hash = (hash ^ data[i]) * 1099511628211ull;
  return hash;
}

class Writer {
 public:
  template <class T>
  void put(const T& value) {
    const auto* p = reinterpret_cast<const uint8_t*>(&value);
    bytes.insert(bytes.end(), p, p + sizeof(T));
  }
  void put_bytes(const void* data, size_t size) {
    const auto* p = static_cast<const uint8_t*>(data);
    bytes.insert(bytes.end(), p, p + size);
  }
  std::vector<uint8_t> bytes;
};

class Reader {
 public:
  Reader(const std::vector<uint8_t>& bytes, size_t end, const std::filesystem::path& path)
      : bytes_(bytes), end_(end), path_(path) {}
  template <class T>
  T get() {
    T value;
    get_bytes(&value, sizeof(T));
    return value;
  }
  void get_bytes(void* out, size_t size) {
    if (position_ + size > end_)
      throw std::runtime_error("parameter file '" + path_.string() + "' is damaged: it ends early");
    std::memcpy(out, bytes_.data() + position_, size);
    position_ += size;
  }
  size_t position() const { return position_; }

 private:
  const std::vector<uint8_t>& bytes_;
  size_t end_;
  size_t position_ = 0;
  const std::filesystem::path& path_;
};

}  // namespace

ParameterStore::ParameterStore(gpu::Context& context)
    : context_(context), adam_(context.kernel<shaders::AdamPush>({"adam", kAdamGroupSize})) {}

void ParameterStore::add_group(const std::string& name, const std::vector<float>& initial, AdamSettings adam) {
  if (name.empty()) throw std::invalid_argument("parameter group needs a name");
  if (index_.count(name)) throw std::invalid_argument("parameter group '" + name + "' exists already");
  if (initial.empty()) throw std::invalid_argument("parameter group '" + name + "' has no parameters");
  Group g;
  g.name = name;
  g.count = initial.size();
  g.adam = adam;
  g.stride = gpu::align_binding(g.count * sizeof(float));
  g.storage = gpu::Buffer(context_, 4 * g.stride, "parameters '" + name + "'");
  std::vector<float> zeros(g.count, 0.0f);
  g.storage.upload(initial.data(), g.count * sizeof(float), 0);
  for (int i = 1; i < 4; ++i) g.storage.upload(zeros.data(), g.count * sizeof(float), i * g.stride);
  index_[name] = groups_.size();
  groups_.push_back(std::move(g));
}

bool ParameterStore::has_group(const std::string& name) const { return index_.count(name) != 0; }

std::vector<std::string> ParameterStore::group_names() const {
  std::vector<std::string> names;
  for (const Group& g : groups_) names.push_back(g.name);
  return names;
}

ParameterStore::Group& ParameterStore::group(const std::string& name) {
  auto it = index_.find(name);
  if (it == index_.end()) throw std::invalid_argument("no parameter group named '" + name + "'");
  return groups_[it->second];
}
const ParameterStore::Group& ParameterStore::group(const std::string& name) const {
  return const_cast<ParameterStore*>(this)->group(name);
}

size_t ParameterStore::count(const std::string& name) const { return group(name).count; }

gpu::BufferRange ParameterStore::section(const Group& g, int index) const {
  return g.storage.range(index * g.stride, g.count * sizeof(float));
}
gpu::BufferRange ParameterStore::parameters(const std::string& name) const { return section(group(name), 0); }
gpu::BufferRange ParameterStore::gradients(const std::string& name) const { return section(group(name), 1); }
gpu::BufferRange ParameterStore::first_moments(const std::string& name) const { return section(group(name), 2); }
gpu::BufferRange ParameterStore::second_moments(const std::string& name) const { return section(group(name), 3); }

void ParameterStore::set_frozen(const std::string& name, bool frozen) { group(name).frozen = frozen; }
bool ParameterStore::frozen(const std::string& name) const { return group(name).frozen; }
void ParameterStore::set_learning_rate(const std::string& name, float learning_rate) {
  group(name).adam.learning_rate = learning_rate;
}
const ParameterStore::AdamSettings& ParameterStore::adam_settings(const std::string& name) const {
  return group(name).adam;
}
uint64_t ParameterStore::adam_steps(const std::string& name) const { return group(name).steps; }

void ParameterStore::record_zero_gradients(gpu::Recorder& recorder, const std::string& name) {
  for (const Group& g : groups_)
    if (name.empty() || g.name == name) recorder.fill(section(g, 1), 0u);
  if (!name.empty()) group(name);  // throws for an unknown name
}

void ParameterStore::record_adam_step(gpu::Recorder& recorder) {
  for (Group& g : groups_) {
    if (g.frozen) continue;
    ++g.steps;
    shaders::AdamPush push{};
    push.count = static_cast<uint32_t>(g.count);
    push.learning_rate = g.adam.learning_rate;
    push.beta1 = g.adam.beta1;
    push.beta2 = g.adam.beta2;
    push.epsilon = g.adam.epsilon;
    push.l2 = g.adam.l2;
    push.bias_correction1 = static_cast<float>(1.0 - std::pow(double(g.adam.beta1), double(g.steps)));
    push.bias_correction2 = static_cast<float>(1.0 - std::pow(double(g.adam.beta2), double(g.steps)));
    push.skip_zero_gradients = g.adam.skip_zero_gradients ? 1u : 0u;
    recorder.dispatch_items(adam_, {section(g, 0), section(g, 1), section(g, 2), section(g, 3)}, push, g.count);
  }
}

void ParameterStore::reset_adam(const std::string& name) {
  Group& g = group(name);
  std::vector<float> zeros(g.count, 0.0f);
  g.storage.upload(zeros.data(), g.count * sizeof(float), 2 * g.stride);
  g.storage.upload(zeros.data(), g.count * sizeof(float), 3 * g.stride);
  g.steps = 0;
}

std::vector<float> ParameterStore::download(const std::string& name) const {
  const Group& g = group(name);
  std::vector<float> out(g.count);
  g.storage.download(out.data(), g.count * sizeof(float), 0);
  return out;
}
std::vector<float> ParameterStore::download_gradients(const std::string& name) const {
  const Group& g = group(name);
  std::vector<float> out(g.count);
  g.storage.download(out.data(), g.count * sizeof(float), g.stride);
  return out;
}

void ParameterStore::upload(const std::string& name, const std::vector<float>& values) {
  Group& g = group(name);
  if (values.size() != g.count)
    throw std::invalid_argument("parameter group '" + name + "' holds " + std::to_string(g.count) + " floats, got " +
                                std::to_string(values.size()));
  g.storage.upload(values.data(), g.count * sizeof(float), 0);
}
void ParameterStore::upload_gradients(const std::string& name, const std::vector<float>& values) {
  Group& g = group(name);
  if (values.size() != g.count)
    throw std::invalid_argument("gradients of group '" + name + "' hold " + std::to_string(g.count) + " floats, got " +
                                std::to_string(values.size()));
  g.storage.upload(values.data(), g.count * sizeof(float), g.stride);
}

size_t ParameterStore::parameter_count() const {
  size_t total = 0;
  for (const Group& g : groups_) total += g.count;
  return total;
}

void ParameterStore::save(const std::filesystem::path& path) const {
  Writer w;
  w.put_bytes(kMagic, sizeof(kMagic));
  w.put(kFormatVersion);
  w.put(static_cast<uint32_t>(groups_.size()));
  std::vector<float> values;
  for (const Group& g : groups_) {
    w.put(static_cast<uint32_t>(g.name.size()));
    w.put_bytes(g.name.data(), g.name.size());
    w.put(static_cast<uint64_t>(g.count));
    w.put(g.steps);
    values.resize(g.count);
    for (int section_index : {0, 2, 3}) {
      g.storage.download(values.data(), g.count * sizeof(float), section_index * g.stride);
      w.put_bytes(values.data(), g.count * sizeof(float));
    }
  }
  w.put(fnv1a(w.bytes.data(), w.bytes.size()));

  std::filesystem::path temporary = path;
  temporary += ".tmp" + std::to_string(::getpid());
  {
    std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error("cannot write parameter file '" + temporary.string() + "'");
    out.write(reinterpret_cast<const char*>(w.bytes.data()), static_cast<std::streamsize>(w.bytes.size()));
    out.flush();
    if (!out) {
      std::error_code ignored;
      std::filesystem::remove(temporary, ignored);
      throw std::runtime_error("writing parameter file '" + temporary.string() + "' failed");
    }
  }
  std::error_code error;
  std::filesystem::rename(temporary, path, error);
  if (error) {
    std::error_code ignored;
    std::filesystem::remove(temporary, ignored);
    throw std::runtime_error("cannot move parameter file into place at '" + path.string() + "': " + error.message());
  }
}

void ParameterStore::load(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open parameter file '" + path.string() + "'");
  std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string file = "parameter file '" + path.string() + "'";
  if (bytes.size() < sizeof(kMagic) + 8 + sizeof(uint64_t) || std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0)
    throw std::runtime_error(file + " is not a slaim parameter file (bad magic)");
  uint32_t version;
  std::memcpy(&version, bytes.data() + sizeof(kMagic), sizeof(version));
  if (version != kFormatVersion)
    throw std::runtime_error(file + " has format version " + std::to_string(version) + "; this build reads version " +
                             std::to_string(kFormatVersion));
  size_t payload = bytes.size() - sizeof(uint64_t);
  uint64_t stored;
  std::memcpy(&stored, bytes.data() + payload, sizeof(stored));
  if (stored != fnv1a(bytes.data(), payload)) throw std::runtime_error(file + " is damaged (checksum mismatch)");

  Reader r(bytes, payload, path);
  char magic[sizeof(kMagic)];
  r.get_bytes(magic, sizeof(magic));
  r.get<uint32_t>();
  uint32_t group_count = r.get<uint32_t>();
  if (group_count != groups_.size())
    throw std::runtime_error(file + " holds " + std::to_string(group_count) + " parameter groups; this store has " +
                             std::to_string(groups_.size()));
  struct Loaded {
    Group* group;
    uint64_t steps;
    std::vector<float> sections[3];
  };
  std::vector<Loaded> loaded;
  for (uint32_t i = 0; i < group_count; ++i) {
    uint32_t name_size = r.get<uint32_t>();
    if (name_size > payload) throw std::runtime_error(file + " is damaged (bad group name length)");
    std::string name(name_size, '\0');
    r.get_bytes(name.data(), name_size);
    uint64_t count = r.get<uint64_t>();
    if (!has_group(name)) throw std::runtime_error(file + " holds group '" + name + "', which this store lacks");
    Group& g = group(name);
    if (count != g.count)
      throw std::runtime_error(file + " holds group '" + name + "' with " + std::to_string(count) +
                               " parameters; this store's has " + std::to_string(g.count) + " (another shape)");
    Loaded l{&g, r.get<uint64_t>(), {}};
    for (auto& values : l.sections) {
      values.resize(count);
      r.get_bytes(values.data(), count * sizeof(float));
    }
    loaded.push_back(std::move(l));
  }
  if (r.position() != payload) throw std::runtime_error(file + " is damaged (trailing bytes)");
  for (Loaded& l : loaded) {
    const int sections[3] = {0, 2, 3};
    for (int i = 0; i < 3; ++i)
      l.group->storage.upload(l.sections[i].data(), l.group->count * sizeof(float), sections[i] * l.group->stride);
    l.group->steps = l.steps;
  }
}

}  // namespace slaim::field
