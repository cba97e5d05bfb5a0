// relight --serve: one process, many frames; every reply line answers one request, a failed request leaves no
// output, and served frames are the one-shot runs' bytes.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <map>
#include <fstream>
#include <nlohmann/json.hpp>

#include "shot_fixture.h"
#include "tool_runner.h"

namespace fs = std::filesystem;
using icheat::test::scene_file;

namespace {

std::string ok(const icheat::test::RunResult& r) { return r.exit_code == 0 ? std::string() : r.err; }

std::vector<std::string> names_in(const std::string& folder) {
  std::vector<std::string> names;
  for (auto& e : fs::directory_iterator(folder)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

}  // namespace

TEST(RelightServe, AnswersEveryLineAndMatchesOneShotRunsByteForByte) {
  icheat::test::TempDir dir;
  std::string scene = scene_file("room");
  ASSERT_EQ(ok(icheat::test::run_tool("precompute-transport", {"--make-gather", scene, "--gather", "512", "-o",
                                                               dir / "shot.gather", "--quiet"})),
            "");
  ASSERT_EQ(ok(icheat::test::run_tool("precompute-transport", {scene, dir / "shot.gather", "--res", "24x18", "--keep",
                                                               "64", "-o", dir / "f.transport", "--quiet"})),
            "");
  std::string spec = std::string(ICHEAT_SOURCE_DIR) + "/scenes/room/edits/fig1_character.json";
  ASSERT_EQ(ok(icheat::test::run_tool("apply-edit", {scene, dir / "shot.gather", dir / "f.transport", spec, "-o",
                                                     dir / "k.edit", "--quiet"})),
            "");
  ASSERT_EQ(ok(icheat::test::run_tool("compress-edits", {dir / "k.edit", "-o", dir / "k.cedit", "--quiet"})), "");
  fs::create_directory(dir / "out");
  std::vector<std::string> base = {scene, dir / "shot.gather", dir / "f.transport", "--quiet"};
  auto with = [&](std::vector<std::string> extra) {
    auto args = base;
    args.insert(args.end(), extra.begin(), extra.end());
    return args;
  };

  std::string out = dir / "out";
  std::vector<std::string> requests = {
      R"({"id": 1, "output": ")" + out + R"(/a.exr", "light": ["sun:intensity=4"]})",
      R"({"id": "two", "output": ")" + out + R"(/b.exr", "png": ")" + out + R"(/b.png", "light": ["sun:intensity=0.5"], "edit": ")" +
          (dir / "k.cedit") + R"("})",
      R"({"id": 3, "output")",
      R"({"id": 4, "output": ")" + out + R"(/c.exr", "light": ["moon:intensity=2"]})",
      R"({"id": 5, "output": ")" + out + R"(/d.exr", "edit": ")" + (dir / "missing.cedit") + R"("})",
      R"({"id": 6, "output": ")" + out + R"(/e.exr", "edit": ")" + (dir / "k.cedit") + R"("})",
      R"({"id": 7, "output": ")" + out + R"(/f.exr", "colour": 1})",
      R"({"id": 8, "output": ")" + out + R"(/no/such/dir/g.exr"})",
      "",
      R"({"id": 9, "output": ")" + out + R"(/h.exr", "edit": null})",
  };
  {
    std::ofstream f(dir / "requests.jsonl");
    for (const auto& r : requests) f << r << "\n";
  }
  auto served = icheat::test::run_tool_with_stdin("relight", with({"--serve"}), dir / "requests.jsonl");
  ASSERT_EQ(served.exit_code, 0) << served.err;
  auto lines = icheat::test::lines_of(served.out);
  ASSERT_EQ(lines.size(), 9u) << served.out;  // one reply per request; the blank line is none
  std::vector<nlohmann::json> replies;
  for (const auto& l : lines) replies.push_back(nlohmann::json::parse(l));
  auto expect_ok = [&](std::size_t k, const nlohmann::json& id) {
    EXPECT_EQ(replies[k]["id"], id);
    EXPECT_EQ(replies[k]["ok"], true) << lines[k];
    EXPECT_TRUE(replies[k]["seconds"].is_number()) << lines[k];
    EXPECT_LE(replies[k]["relight_seconds"].get<double>(), replies[k]["seconds"].get<double>()) << lines[k];
  };
  auto expect_error = [&](std::size_t k, const nlohmann::json& id, int code, const std::string& fact) {
    EXPECT_EQ(replies[k]["id"], id) << lines[k];
    EXPECT_EQ(replies[k]["ok"], false) << lines[k];
    EXPECT_EQ(replies[k]["code"], code) << lines[k];
    EXPECT_NE(replies[k]["error"].get<std::string>().find(fact), std::string::npos) << lines[k];
  };
  expect_ok(0, 1);
  expect_ok(1, "two");
  EXPECT_TRUE(replies[1]["matrix_update_seconds"].is_number()) << lines[1];  // the edit is loaded here
  expect_error(2, nullptr, 2, "stdin line 3: not JSON");
  expect_error(3, 4, 3, "no punctual light 'moon'");
  expect_error(4, 5, 3, "missing.cedit: no such file");
  expect_ok(5, 6);
  EXPECT_FALSE(replies[5].contains("matrix_update_seconds")) << lines[5];  // still loaded: no second update
  expect_error(6, 7, 2, "unknown request field \"colour\"");
  expect_error(7, 8, 1, "does not exist");
  expect_ok(8, 9);
  // Failed requests left nothing; the rest wrote their files and nothing else.
  std::vector<std::string> written = {"a.exr", "b.exr", "b.png", "e.exr", "h.exr"};
  EXPECT_EQ(names_in(out), written);

  // Each served frame is the one-shot run with the same --edit, --light, -o and --png, byte for byte.
  std::map<std::string, std::string> bytes;
  for (const auto& name : written) bytes[name] = icheat::test::read_text(out + "/" + name);
  ASSERT_EQ(ok(icheat::test::run_tool("relight", with({"--light", "sun:intensity=4", "-o", out + "/a.exr"}))), "");
  ASSERT_EQ(ok(icheat::test::run_tool("relight", with({"--edit", dir / "k.cedit", "--light", "sun:intensity=0.5", "-o",
                                                       out + "/b.exr", "--png", out + "/b.png"}))),
            "");
  ASSERT_EQ(ok(icheat::test::run_tool("relight", with({"--edit", dir / "k.cedit", "-o", out + "/e.exr"}))), "");
  ASSERT_EQ(ok(icheat::test::run_tool("relight", with({"-o", out + "/h.exr"}))), "");
  for (const auto& name : written) {
    EXPECT_FALSE(bytes[name].empty()) << name;
    EXPECT_TRUE(bytes[name] == icheat::test::read_text(out + "/" + name)) << name << " differs from the one-shot run";
  }
  // Different lights and edits give different frames (the comparison above is not vacuous).
  EXPECT_NE(bytes["a.exr"], bytes["h.exr"]);
  EXPECT_NE(bytes["e.exr"], bytes["h.exr"]);
}

TEST(RelightServe, EndOfInputExitsZeroAndOneShotOptionsAreRefused) {
  icheat::test::TempDir dir;
  std::string scene = scene_file("cornell");
  ASSERT_EQ(ok(icheat::test::run_tool("precompute-transport", {"--make-gather", scene, "--gather", "256", "-o",
                                                               dir / "shot.gather", "--quiet"})),
            "");
  ASSERT_EQ(ok(icheat::test::run_tool("precompute-transport", {scene, dir / "shot.gather", "--res", "16x12", "--keep",
                                                               "32", "-o", dir / "f.transport", "--quiet"})),
            "");
  std::vector<std::string> inputs = {scene, dir / "shot.gather", dir / "f.transport"};
  auto eof = icheat::test::run_tool("relight", {inputs[0], inputs[1], inputs[2], "--serve", "--quiet"});
  EXPECT_EQ(eof.exit_code, 0) << eof.err;
  EXPECT_EQ(eof.out, "");
  auto both = icheat::test::run_tool("relight", {inputs[0], inputs[1], inputs[2], "--serve", "-o", dir / "x.exr"});
  EXPECT_EQ(both.exit_code, 2);
  EXPECT_NE(both.err.find("--serve takes -o"), std::string::npos) << both.err;
  EXPECT_FALSE(fs::exists(dir / "x.exr"));
}
