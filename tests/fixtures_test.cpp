// The committed broken fixtures: each is rejected by `inspect --verify` with its own fact,
// and they are exactly what tests/fixtures/make_broken_fixtures writes today.
#include <gtest/gtest.h>

#include <filesystem>

#include "tool_runner.h"

using namespace icheat::test;

namespace {

struct BrokenFixture {
  std::string file;
  std::vector<std::string> options;  // before the file
  std::string fact;                  // must appear in the one error line
  friend void PrintTo(const BrokenFixture& f, std::ostream* os) { *os << f.file; }
};

const std::vector<BrokenFixture> kBroken = {
    {"truncated.gather", {}, "truncated: 448 bytes of 896"},
    {"bad_magic.gather", {}, "bad magic"},
    {"unknown_major.gather", {}, "unsupported format version: found 2.3, expected 1.x"},
    {"checksum_mismatch.gather", {}, "section 'irradiance': checksum mismatch"},
    {"wrong_kind.transport", {"--kind", "transport"}, "expected kind 'transport'"},
    {"section_out_of_bounds.gather", {}, "section 'ids': out of bounds"},
    {"not_a_container.txt", {}, "bad magic"},
};

class BrokenFixtureTest : public ::testing::TestWithParam<BrokenFixture> {};

std::string test_name(const ::testing::TestParamInfo<BrokenFixture>& info) {
  std::string name = info.param.file;
  for (char& c : name)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return name;
}

}  // namespace

TEST_P(BrokenFixtureTest, VerifyFailsWithOneLineNamingFileAndFact) {
  const BrokenFixture& f = GetParam();
  std::string path = fixture(f.file);
  auto args = f.options;
  args.insert(args.begin(), "--verify");
  args.push_back(path);
  RunResult r = run_tool("inspect", args);
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_EQ(r.out, "");
  auto lines = lines_of(r.err);
  ASSERT_EQ(lines.size(), 1u) << r.err;
  std::string prefix = "inspect: error: " + path + ": ";
  EXPECT_EQ(lines[0].rfind(prefix, 0), 0u) << lines[0];
  EXPECT_NE(lines[0].find(f.fact), std::string::npos) << lines[0];
}

INSTANTIATE_TEST_SUITE_P(Fixtures, BrokenFixtureTest, ::testing::ValuesIn(kBroken), test_name);

TEST(Fixtures, GoodFileVerifies) {
  std::string path = fixture("good.gather");
  RunResult r = run_tool("inspect", {"--verify", path});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out, path + ": ok\n");
  EXPECT_EQ(r.err, "");
  r = run_tool("inspect", {"--verify", "--kind", "gather", path});
  EXPECT_EQ(r.exit_code, 0) << r.err;
}

TEST(Fixtures, WrongKindIsValidWithoutKindOption) {
  RunResult r = run_tool("inspect", {"--verify", fixture("wrong_kind.transport")});
  EXPECT_EQ(r.exit_code, 0) << r.err;
}

TEST(Fixtures, VerifyReportsEveryBadFileAndGoesOn) {
  std::vector<std::string> args = {"--verify"};
  for (auto& f : kBroken)
    if (f.options.empty()) args.push_back(fixture(f.file));
  args.push_back(fixture("good.gather"));
  RunResult r = run_tool("inspect", args);
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_EQ(r.out, fixture("good.gather") + ": ok\n");
  auto lines = lines_of(r.err);
  ASSERT_EQ(lines.size(), args.size() - 2) << r.err;
  std::size_t i = 0;
  for (auto& f : kBroken) {
    if (!f.options.empty()) continue;
    EXPECT_EQ(lines[i].rfind("inspect: error: " + fixture(f.file) + ": ", 0), 0u) << lines[i];
    ++i;
  }
}

TEST(Fixtures, AreTinyAndWhatTheGeneratorWrites) {
  TempDir dir;
  RunResult r = run_program(ICHEAT_FIXTURE_GENERATOR, {"-o", dir.path()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::vector<std::string> committed;
  for (auto& entry : std::filesystem::directory_iterator(fixture("")))
    committed.push_back(entry.path().filename().string());
  std::sort(committed.begin(), committed.end());
  EXPECT_EQ(committed, dir.entries()) << "rerun make_broken_fixtures -o tests/fixtures/broken";
  for (auto& name : dir.entries()) {
    EXPECT_LT(std::filesystem::file_size(dir / name), 2048u) << name;
    EXPECT_TRUE(read_text(dir / name) == read_text(fixture(name)))
        << name << " differs from what make_broken_fixtures writes; rerun it and commit the result";
  }
}
