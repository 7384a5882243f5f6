#include <gtest/gtest.h>

#include "support/gpu_test.hpp"

#include <cmath>
#include <fstream>

#include "slaim/io/config.hpp"

namespace slaim::io {
namespace {

namespace fs = std::filesystem;

// A fresh folder per test, so tests can run in parallel.
class ConfigFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    folder_ = slaim::test::scratch_directory("slaim_config");
  }
  void TearDown() override { fs::remove_all(folder_); }
  fs::path write(const std::string& name, const std::string& text) {
    fs::path path = folder_ / name;
    fs::create_directories(path.parent_path());
    std::ofstream(path) << text;
    return path;
  }
  fs::path folder_;
};

// Expects `action` to throw a ConfigError whose message contains every one of `parts`.
template <typename Action>
void expect_error(Action action, std::initializer_list<std::string> parts) {
  try {
    action();
    ADD_FAILURE() << "no error thrown";
  } catch (const ConfigError& e) {
    for (const std::string& part : parts)
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << "'" << part << "' not in: " << e.what();
  }
}

TEST_F(ConfigFiles, ChildOverridesParentKeyByKey) {
  write("base/base.yaml",
        "tracking:\n  iterations: 10\n  lr: 0.001\nmapping:\n  rays: 2048\nbounds: [0, 1, 2]\n");
  write("tum/fr1.yaml", "inherit_from: ../base/base.yaml\ntracking:\n  iterations: 15\nbounds: [5]\n");
  fs::path leaf = write("tum/fr1_desk.yaml", "inherit_from: fr1.yaml\nmapping:\n  keyframe_every: 5\n");
  Config config = Config::load(leaf);

  ConfigReader reader(config);
  int32_t iterations = 0, rays = 0, keyframe_every = 0;
  double lr = 0;
  std::vector<double> bounds;
  EXPECT_TRUE(reader.read("tracking.iterations", iterations, Range{1, 1000}));
  EXPECT_TRUE(reader.read("tracking.lr", lr, Range::positive()));
  EXPECT_TRUE(reader.read("mapping.rays", rays));
  EXPECT_TRUE(reader.read("mapping.keyframe_every", keyframe_every));
  EXPECT_TRUE(reader.read("bounds", bounds));
  EXPECT_EQ(iterations, 15);
  EXPECT_DOUBLE_EQ(lr, 0.001);
  EXPECT_EQ(rays, 2048);
  EXPECT_EQ(keyframe_every, 5);
  EXPECT_EQ(bounds, std::vector<double>{5});  // sequences replace, they do not merge
  EXPECT_NO_THROW(reader.reject_unknown_keys());

  ASSERT_EQ(config.files().size(), 3u);
  EXPECT_EQ(config.files().front().filename(), "base.yaml");
  EXPECT_NE(config.source_of("tracking.iterations").find("fr1.yaml"), std::string::npos);
  EXPECT_NE(config.source_of("tracking.lr").find("base.yaml"), std::string::npos);
  EXPECT_NE(config.source_of("mapping.keyframe_every").find("fr1_desk.yaml"), std::string::npos);
  EXPECT_FALSE(config.has("inherit_from"));
}

TEST_F(ConfigFiles, AbsentKeysKeepDefaults) {
  Config config = Config::parse("a: 1\n", folder_ / "x.yaml");
  ConfigReader reader(config);
  uint32_t missing = 7;
  EXPECT_FALSE(reader.read("b.c", missing));
  EXPECT_EQ(missing, 7u);
  expect_error([&] { reader.require("b.c"); }, {"x.yaml", "missing required key 'b.c'"});
}

TEST_F(ConfigFiles, RejectsUnknownKeysNamingFileAndKey) {
  write("base.yaml", "tracking:\n  iterations: 10\n");
  fs::path child = write("child.yaml", "inherit_from: base.yaml\ntracking:\n  iters: 12\n");
  Config config = Config::load(child);
  ConfigReader reader(config);
  int32_t iterations = 0;
  reader.read("tracking.iterations", iterations);
  expect_error([&] { reader.reject_unknown_keys(); },
               {"child.yaml", "unknown key 'tracking.iters'", "did you mean 'tracking.iterations'"});
}

TEST_F(ConfigFiles, SectionGivenAValueIsNamedAsASection) {
  fs::path file = write("scalar.yaml", "tracking: 5\n");
  Config config = Config::load(file);
  ConfigReader reader(config);
  int32_t iterations = 0;
  reader.read("tracking.iterations", iterations);
  expect_error([&] { reader.reject_unknown_keys(); },
               {"scalar.yaml", "key 'tracking' is a section", "tracking.iterations"});
}

TEST_F(ConfigFiles, UnknownKeyInParentNamesTheParent) {
  write("base.yaml", "typo_key: 1\n");
  Config config = Config::load(write("child.yaml", "inherit_from: base.yaml\nx: 2\n"));
  ConfigReader reader(config);
  int32_t x = 0;
  reader.read("x", x);
  expect_error([&] { reader.reject_unknown_keys(); }, {"base.yaml: unknown key 'typo_key'"});
}

TEST_F(ConfigFiles, AcceptedSubtreeIsNotUnknown) {
  Config config = Config::parse("camera:\n  fx: 1\n  fy: 2\nother: 3\n", folder_ / "x.yaml");
  ConfigReader reader(config);
  reader.accept_subtree("camera");
  expect_error([&] { reader.reject_unknown_keys(); }, {"unknown key 'other'"});
  int32_t other = 0;
  reader.read("other", other);
  EXPECT_NO_THROW(reader.reject_unknown_keys());
}

TEST_F(ConfigFiles, BadValuesNameFileKeyAndExpectation) {
  fs::path file = write("bad.yaml",
                        "tracking:\n  iterations: abc\n  big: 5000\n  frac: 2.5\n  neg: -1\n  flag: maybe\n"
                        "  list: [1, x]\n  pair: [1, 2, 3]\n  map:\n    a: 1\n  kind: tums\n  lr: 0\n");
  Config config = Config::load(file);
  ConfigReader reader(config);
  int32_t i32 = 0;
  uint32_t u32 = 0;
  bool flag = false;
  double number = 0;
  std::vector<double> list;
  std::string text;
  expect_error([&] { reader.read("tracking.iterations", i32, Range{1, 1000}); },
               {"bad.yaml: key 'tracking.iterations': expected an integer in [1, 1000], got 'abc'"});
  expect_error([&] { reader.read("tracking.big", i32, Range{1, 1000}); },
               {"key 'tracking.big'", "[1, 1000]", "got '5000'"});
  expect_error([&] { reader.read("tracking.frac", i32); }, {"key 'tracking.frac'", "an integer", "'2.5'"});
  expect_error([&] { reader.read("tracking.neg", u32); }, {"key 'tracking.neg'", "a non-negative integer", "'-1'"});
  expect_error([&] { reader.read("tracking.flag", flag); }, {"key 'tracking.flag'", "true or false", "'maybe'"});
  expect_error([&] { reader.read("tracking.list", list); }, {"key 'tracking.list[1]'", "a number", "'x'"});
  expect_error([&] { reader.read("tracking.pair", list, Range{}, 2); },
               {"key 'tracking.pair'", "a sequence of 2", "got 3 elements"});
  expect_error([&] { reader.read("tracking.map", number); }, {"key 'tracking.map'", "a number", "a map"});
  expect_error([&] { reader.read("tracking.map", text); }, {"key 'tracking.map'", "a string"});
  expect_error([&] { reader.read("tracking.lr", number, Range::positive()); },
               {"key 'tracking.lr'", "a number in (0, inf)", "got '0'"});
  enum class Kind { tum, replica };
  Kind kind = Kind::tum;
  expect_error([&] { reader.read_enum("tracking.kind", kind, {{"tum", Kind::tum}, {"replica", Kind::replica}}); },
               {"key 'tracking.kind'", "one of tum, replica", "got 'tums'"});
}

TEST_F(ConfigFiles, ReadsEveryType) {
  Config config = Config::parse(
      "b: yes\ni: -3\nu: 4000000000\nf: 1.5e-3\nd: .inf\ns: hello\nv: [1, 2.5]\nvi: [3, 4]\nvs: [a, b]\n"
      "o: ~\nkind: replica\nsub:\n  p: data/x\n",
      folder_ / "types.yaml");
  ConfigReader reader(config);
  bool b = false;
  int64_t i = 0;
  uint64_t u = 0;
  float f = 0;
  double d = 0;
  std::string s;
  std::vector<double> v;
  std::vector<int32_t> vi;
  std::vector<std::string> vs;
  std::optional<double> o = 3.0;
  fs::path p;
  enum class Kind { tum, replica } kind = Kind::tum;
  reader.read("b", b);
  reader.read("i", i);
  reader.read("u", u);
  reader.read("f", f);
  reader.read("d", d);
  reader.read("s", s);
  reader.read("v", v);
  reader.read("vi", vi);
  reader.read("vs", vs);
  reader.read("o", o);
  reader.read_enum("kind", kind, {{"tum", Kind::tum}, {"replica", Kind::replica}});
  reader.read_path("sub.p", p);
  EXPECT_TRUE(b);
  EXPECT_EQ(i, -3);
  EXPECT_EQ(u, 4000000000ull);
  EXPECT_FLOAT_EQ(f, 1.5e-3f);
  EXPECT_TRUE(std::isinf(d));
  EXPECT_EQ(s, "hello");
  EXPECT_EQ(v, (std::vector<double>{1, 2.5}));
  EXPECT_EQ(vi, (std::vector<int32_t>{3, 4}));
  EXPECT_EQ(vs, (std::vector<std::string>{"a", "b"}));
  EXPECT_FALSE(o.has_value());
  EXPECT_EQ(kind, Kind::replica);
  EXPECT_EQ(p, (folder_ / "data/x").lexically_normal());  // relative to the file that set it
  EXPECT_NO_THROW(reader.reject_unknown_keys());
}

TEST_F(ConfigFiles, RejectsCyclesAndMissingParents) {
  write("a.yaml", "inherit_from: b.yaml\nx: 1\n");
  write("b.yaml", "inherit_from: a.yaml\ny: 1\n");
  expect_error([&] { Config::load(folder_ / "a.yaml"); }, {"b.yaml", "inherit_from", "cycle"});
  write("self.yaml", "inherit_from: self.yaml\n");
  expect_error([&] { Config::load(folder_ / "self.yaml"); }, {"self.yaml", "cycle"});
  write("orphan.yaml", "inherit_from: nowhere.yaml\n");
  expect_error([&] { Config::load(folder_ / "orphan.yaml"); }, {"orphan.yaml", "nowhere.yaml", "does not exist"});
  expect_error([&] { Config::load(folder_ / "absent.yaml"); }, {"absent.yaml", "does not exist"});
}

TEST_F(ConfigFiles, RejectsMalformedYaml) {
  write("broken.yaml", "a: 1\nb: [1, 2\n");
  expect_error([&] { Config::load(folder_ / "broken.yaml"); }, {"broken.yaml:", "invalid YAML"});
  write("list.yaml", "- 1\n- 2\n");
  expect_error([&] { Config::load(folder_ / "list.yaml"); }, {"list.yaml", "a map of keys"});
  write("dotted.yaml", "a.b: 1\n");
  expect_error([&] { Config::load(folder_ / "dotted.yaml"); }, {"dotted.yaml", "'a.b'", "'.'"});
}

TEST_F(ConfigFiles, SetOverridesFromCommandLine) {
  Config config = Config::parse("dataset:\n  stride: 1\n  path: x\n", folder_ / "c.yaml");
  config.set("dataset.stride", "3");
  config.set("tracking.iterations", "20");
  ConfigReader reader(config);
  uint32_t stride = 0, iterations = 0;
  reader.read("dataset.stride", stride);
  reader.read("tracking.iterations", iterations);
  EXPECT_EQ(stride, 3u);
  EXPECT_EQ(iterations, 20u);
  EXPECT_EQ(config.source_of("dataset.stride"), "command line");
  expect_error([&] { config.set("dataset.path.deeper", "1"); }, {"command line", "'dataset.path'", "not a map"});
  config.set("dataset.stride", "x");
  ConfigReader second(config);
  expect_error([&] { second.read("dataset.stride", stride); }, {"command line: key 'dataset.stride'"});
}

TEST_F(ConfigFiles, ResolvedYamlRoundTripsAndIsWrittenAtomically) {
  write("base.yaml", "a:\n  b: 1\n  c: [1, 2]\nname: base\n");
  Config config = Config::load(write("child.yaml", "inherit_from: base.yaml\na:\n  b: 2\n"));
  std::string yaml = config.resolved_yaml();
  EXPECT_EQ(yaml.find("inherit_from"), std::string::npos);
  EXPECT_NE(yaml.find("base.yaml"), std::string::npos);  // the header names the chain
  Config reloaded = Config::parse(yaml, folder_ / "resolved.yaml");
  EXPECT_EQ(reloaded.leaf_keys(), config.leaf_keys());
  ConfigReader reader(reloaded);
  int32_t b = 0;
  std::vector<int32_t> c;
  std::string name;
  reader.read("a.b", b);
  reader.read("a.c", c);
  reader.read("name", name);
  EXPECT_EQ(b, 2);
  EXPECT_EQ(c, (std::vector<int32_t>{1, 2}));
  EXPECT_EQ(name, "base");

  fs::path out = folder_ / "run" / "config.yaml";
  fs::create_directories(out.parent_path());
  config.write_resolved(out);
  EXPECT_TRUE(fs::exists(out));
  EXPECT_FALSE(fs::exists(out.string() + ".tmp"));
  EXPECT_EQ(Config::load(out).leaf_keys(), config.leaf_keys());
}

TEST_F(ConfigFiles, CopiesAreIndependent) {
  Config original = Config::parse("a: 1\n", folder_ / "x.yaml");
  Config copy = original;
  copy.set("a", "2");
  ConfigReader reader(original);
  int32_t a = 0;
  reader.read("a", a);
  EXPECT_EQ(a, 1);
}

}  // namespace
}  // namespace slaim::io
