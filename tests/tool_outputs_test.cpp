// What every tool's outputs promise (DESIGN §6, §7): equal inputs give equal bytes, a value
// out of range is a usage error, and no non-finite value is ever written.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "edit/edit_file.h"
#include "io/container.h"
#include "tool_runner.h"

namespace fs = std::filesystem;
using icheat::test::run_tool;

namespace {

std::string room_scene() { return std::string(ICHEAT_SOURCE_DIR) + "/scenes/room/room.gltf"; }

// A tiny room shot (gather set, transport), made once for the tests below.
struct TinyShot {
  icheat::test::TempDir dir;
  std::vector<std::string> inputs;
  TinyShot() {
    auto ok = [](const icheat::test::RunResult& r) { return r.exit_code == 0 ? std::string() : r.err; };
    EXPECT_EQ(ok(run_tool("precompute-transport",
                          {"--make-gather", room_scene(), "--gather", "256", "-o", dir / "shot.gather", "--quiet"})),
              "");
    EXPECT_EQ(ok(run_tool("precompute-transport", {room_scene(), dir / "shot.gather", "--res", "24x18", "--keep", "64",
                                                   "-o", dir / "f0000.transport", "--quiet"})),
              "");
    inputs = {room_scene(), dir / "shot.gather", dir / "f0000.transport"};
  }
  std::vector<std::string> relight(std::vector<std::string> extra) const {
    auto args = inputs;
    args.insert(args.end(), extra.begin(), extra.end());
    return args;
  }
};

const TinyShot& tiny_shot() {
  static TinyShot shot;
  return shot;
}

}  // namespace

// A light value that no light can have is a usage error (exit 2); a valid one whose light
// overflows single precision is a runtime failure naming the output (exit 1). Neither writes.
TEST(ToolOutputs, RelightLightValuesOutOfRangeWriteNothing) {
  const TinyShot& shot = tiny_shot();
  icheat::test::TempDir out;
  for (const char* value : {"-1", "nan", "inf", "-inf", "1e39"}) {
    auto r = run_tool("relight", shot.relight({"--light", std::string("sun:intensity=") + value, "-o", out / "p.exr"}));
    EXPECT_EQ(r.exit_code, 2) << value << ": " << r.err;
    EXPECT_NE(r.err.find("sun:intensity="), std::string::npos) << r.err;
  }
  // Each value is in range; their product (the light's radiance) is not.
  auto r = run_tool("relight", shot.relight({"--light", "sun:intensity=3e38", "--light", "sun:color=100,100,100", "-o",
                                             out / "p.exr", "--json"}));
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find(out / "p.exr"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("not finite"), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
  EXPECT_TRUE(out.entries().empty());
}

// apply-edit and compress-edits give the same bytes on every run and for any thread count:
// nothing that depends on timing goes into a file.
TEST(ToolOutputs, EditFilesAreTheSameBytesOnEveryRun) {
  const TinyShot& shot = tiny_shot();
  icheat::test::TempDir out;
  std::string spec = std::string(ICHEAT_SOURCE_DIR) + "/scenes/room/edits/fig1_character.json";
  ASSERT_TRUE(fs::exists(spec)) << spec;
  auto args = shot.inputs;
  args.insert(args.end(), {spec, "-o", out / "k.edit", "--quiet"});
  auto r = run_tool("apply-edit", args);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::string raw = icheat::test::read_text(out / "k.edit");
  for (const char* threads : {"1", "2"}) {
    auto again = args;
    again.insert(again.end(), {"--threads", threads});
    r = run_tool("apply-edit", again);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_EQ(raw, icheat::test::read_text(out / "k.edit")) << "apply-edit --threads " << threads;
  }
  r = run_tool("compress-edits", {out / "k.edit", "-o", out / "k.cedit", "--quiet", "--threads", "1"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::string compressed = icheat::test::read_text(out / "k.cedit");
  ASSERT_FALSE(compressed.empty());
  r = run_tool("compress-edits", {out / "k.edit", "-o", out / "k.cedit", "--quiet", "--threads", "2"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(compressed, icheat::test::read_text(out / "k.cedit"));
}

// One F per frame (Makefile.shots' --bounce-cache): apply-edit deriving an hsv edit writes F's
// file, relight reads it instead of computing F, and an edit derived on the cached F is the one
// derived on a computed F, entry for entry (their headers differ only in the command line).
TEST(ToolOutputs, ApplyEditAndRelightShareOneGatherTransfer) {
  const TinyShot& shot = tiny_shot();
  icheat::test::TempDir out;
  std::ofstream(out / "hue.json") << R"({"version": 1, "edits": [{"name": "warmer", "view": "all", "gather": "all",)"
                                     R"( "op": {"type": "hsv", "hue": 20, "saturation": 1.2}}]})";
  auto apply = [&](const std::string& edit, std::vector<std::string> extra) {
    auto args = shot.inputs;
    args.insert(args.end(), {out / "hue.json", "-o", out / edit, "--quiet"});
    args.insert(args.end(), extra.begin(), extra.end());
    auto r = run_tool("apply-edit", args);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return icheat::read_edit_file(icheat::Container::open(out / edit, "edit"));
  };
  icheat::EditData computed = apply("computed.edit", {});
  ASSERT_FALSE(fs::exists(out / "f.bounce"));
  icheat::EditData writer = apply("writer.edit", {"--bounce-cache", out / "f.bounce"});
  ASSERT_TRUE(fs::exists(out / "f.bounce"));
  auto r = run_tool("relight", shot.relight({"--bounce-cache", out / "f.bounce", "-o", out / "p.exr", "--json"}));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  nlohmann::json summary = nlohmann::json::parse(r.out);
  EXPECT_EQ(summary["gather_transfer"]["seconds"].get<double>(), 0.0) << "relight computed F instead of reading it";
  icheat::EditData reader = apply("reader.edit", {"--bounce-cache", out / "f.bounce"});
  ASSERT_GT(computed.header.value("bounces_run", 0), 1);
  for (const icheat::EditData* e : {&writer, &reader}) {
    EXPECT_EQ(e->header.value("bounces_run", 0), computed.header.value("bounces_run", 0));
    EXPECT_EQ(e->rows, computed.rows);
    EXPECT_EQ(e->d.offset, computed.d.offset);
    EXPECT_EQ(e->d.index, computed.d.index);
    EXPECT_EQ(e->d.value, computed.d.value);
    EXPECT_EQ(e->o.value, computed.o.value);
  }
}
