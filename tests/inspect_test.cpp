// inspect's modes on the good fixture: summary, JSON, header, dumps, exports and their errors.
#include "io/inspect.h"

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include <cmath>
#include <sstream>
#include <nlohmann/json.hpp>

#include "image/image.h"
#include "image/image_compare.h"
#include "io/container.h"
#include "io/npy.h"
#include "tool_runner.h"

using namespace icheat::test;
using nlohmann::json;

namespace {
const std::string kGood = fixture("good.gather");
}

TEST(Inspect, SummaryShowsKindVersionHeaderAndSectionTable) {
  RunResult r = run_tool("inspect", {kGood});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("kind:     gather\n"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("version:  1.3\n"), std::string::npos);
  EXPECT_NE(r.out.find("size:     896 bytes\n"), std::string::npos);
  EXPECT_NE(r.out.find("\"gather_count\": 5"), std::string::npos);
  EXPECT_NE(r.out.find("sections: 3\n"), std::string::npos);
  for (const char* column :
       {"name", "dtype", "shape", "bytes", "checksum", "min", "max", "mean", "nan", "inf", "zeros"})
    EXPECT_NE(r.out.find(column), std::string::npos) << column;
  EXPECT_NE(r.out.find("4294967295"), std::string::npos) << "integer extremes are printed in full";
}

TEST(Inspect, JsonSummaryHasStatistics) {
  RunResult r = run_tool("inspect", {"--json", kGood});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  json all = json::parse(r.out);
  EXPECT_EQ(all["bad_files"], 0);
  json j = all["files"];
  ASSERT_TRUE(j.is_array());
  ASSERT_EQ(j.size(), 1u);
  EXPECT_EQ(j[0]["kind"], "gather");
  EXPECT_EQ(j[0]["version"], "1.3");
  EXPECT_EQ(j[0]["file_size"], 896);
  EXPECT_EQ(j[0]["header"]["gather_count"], 5);
  auto& sections = j[0]["sections"];
  ASSERT_EQ(sections.size(), 3u);
  auto& weights = sections[1];
  EXPECT_EQ(weights["name"], "weights");
  EXPECT_EQ(weights["dtype"], "f16");
  EXPECT_EQ(weights["shape"], json({2, 3}));
  EXPECT_EQ(weights["checksum"].get<std::string>().size(), 16u);
  auto& stats = weights["stats"];
  EXPECT_EQ(stats["count"], 6);
  EXPECT_EQ(stats["nan"], 1);
  EXPECT_EQ(stats["inf"], 1);
  EXPECT_EQ(stats["zeros"], 1);
  EXPECT_EQ(stats["min"], -2.0);
  EXPECT_EQ(stats["max"], 1.0);
  EXPECT_EQ(stats["mean"], -0.125);
  EXPECT_FALSE(sections[2]["stats"].contains("nan")) << "integer sections have no NaN count";
}

TEST(Inspect, HeaderPrintsOnlyTheJsonHeader) {
  RunResult r = run_tool("inspect", {"--header", kGood});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(json::parse(r.out), icheat::Container::open(kGood).header());
}

TEST(Inspect, SectionDumpsValuesRowsAndLimits) {
  RunResult r = run_tool("inspect", {"--section", "ids", kGood});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out, "7\n0\n3\n4294967295\n42\n");

  r = run_tool("inspect", {"--section", "weights", kGood});
  EXPECT_EQ(r.out, "[0] 1 0.5 0\n[1] -2 inf nan\n");

  r = run_tool("inspect", {"--section", "irradiance", "--row", "1", kGood});
  EXPECT_EQ(r.out, "[0] 0 0 3\n[1] 1 1 1\n[2] 0.5 0.5 0.5\n");

  r = run_tool("inspect", {"--section", "irradiance", "--limit", "4", kGood});
  EXPECT_EQ(r.out, "[0,0] 0 0.25 0.5\n[0,1] 1\n# 14 more values omitted (--limit 0 prints all)\n");

  r = run_tool("inspect", {"--section", "irradiance", "--limit", "0", kGood});
  EXPECT_EQ(lines_of(r.out).size(), 6u);

  r = run_tool("inspect", {"--section", "weights", "--json", "--limit", "5", kGood});
  json j = json::parse(r.out);
  EXPECT_EQ(j["values"], json::parse("[1.0, 0.5, 0.0, -2.0, null]"));
  EXPECT_EQ(j["omitted"], 1);
}

TEST(Inspect, UnknownSectionNamesFileAndSection) {
  RunResult r = run_tool("inspect", {"--section", "nope", kGood});
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_EQ(r.err, "inspect: error: " + kGood + ": missing section 'nope' in this 'gather' file\n");
}

TEST(Inspect, BadOptionCombinationsAreUsageErrors) {
  TempDir dir;
  std::vector<std::vector<std::string>> bad = {
      {"--verify", "--header", kGood},
      {"--verify", "--section", "ids", kGood},
      {"--header", "--section", "ids", kGood},
      {"--header", kGood, kGood},
      {"--section", "ids", kGood, kGood},
      {"--row", "0", kGood},
      {"--limit", "3", kGood},
      {"--section", "ids", "--row", "0", kGood},         // 1D section has no rows
      {"--section", "irradiance", "--row", "2", kGood},  // out of range
      {"--export", "csv", "--section", "ids", kGood},    // no -o
      {"-o", dir / "x.csv", kGood},                      // -o without --export
      {"--export", "csv", "-o", dir / "x.csv", kGood},   // no --section
      {"--export", "png", "--section", "ids", "-o", dir / "x.png", kGood},
      {"--export", "csv", "--limit", "3", "--section", "ids", "-o", dir / "x.csv", kGood},
      {"--export", "exr", "--section", "ids", "-o", dir / "x.exr", kGood},  // shape [5]
  };
  for (auto& args : bad) {
    RunResult r = run_tool("inspect", args);
    std::string line;
    for (auto& a : args) line += a + " ";
    EXPECT_EQ(r.exit_code, 2) << line << "\n" << r.err;
    EXPECT_EQ(r.err.rfind("inspect: error: ", 0), 0u) << r.err;
  }
  EXPECT_TRUE(dir.entries().empty()) << "a failed export left a file behind";
}

TEST(Inspect, ExrShapeErrorNamesTheShape) {
  TempDir dir;
  RunResult r = run_tool("inspect", {"--export", "exr", "--section", "ids", "-o", dir / "x.exr", kGood});
  EXPECT_NE(r.err.find("section 'ids' has shape [5]"), std::string::npos) << r.err;
}

TEST(Inspect, ExportCsv) {
  TempDir dir;
  RunResult r = run_tool("inspect", {"--export", "csv", "--section", "irradiance", "-o", dir / "i.csv", kGood});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out, "");
  EXPECT_EQ(read_text(dir / "i.csv"), "0,0.25,0.5,1,2,4,-1,0.125,8\n0,0,3,1,1,1,0.5,0.5,0.5\n");
  EXPECT_EQ(dir.entries(), std::vector<std::string>{"i.csv"});
}

TEST(Inspect, ExportNpyIsTheSectionBytes) {
  TempDir dir;
  RunResult r = run_tool("inspect", {"--export", "npy", "--section", "weights", "-o", dir / "w.npy", kGood});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto c = icheat::Container::open(kGood);
  auto& s = c.section("weights");
  auto expected = icheat::npy_bytes(s.dtype, s.shape, c.bytes(s));
  std::string file = read_text(dir / "w.npy");
  ASSERT_EQ(file.size(), expected.size());
  EXPECT_EQ(std::memcmp(file.data(), expected.data(), file.size()), 0);
  EXPECT_NE(file.find("'descr': '<f2'"), std::string::npos);
}

TEST(Inspect, ExportExrRgbAndRow) {
  TempDir dir;
  RunResult r = run_tool("inspect", {"--export", "exr", "--section", "irradiance", "-o", dir / "i.exr", kGood});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto in = OIIO::ImageInput::open(dir / "i.exr");
  ASSERT_TRUE(in);
  EXPECT_EQ(in->spec().width, 3);
  EXPECT_EQ(in->spec().height, 2);
  EXPECT_EQ(in->spec().channelnames, (std::vector<std::string>{"R", "G", "B"}));
  EXPECT_EQ(in->spec().get_string_attribute("icheat:section"), "irradiance");
  std::vector<float> pixels(18);
  ASSERT_TRUE(in->read_image(0, 0, 0, 3, OIIO::TypeDesc::FLOAT, pixels.data()));
  auto container = icheat::Container::open(kGood);  // the view borrows its mapping
  auto view = container.view<float>("irradiance");
  EXPECT_TRUE(std::equal(pixels.begin(), pixels.end(), view.begin()));

  // A row of [2,3,3] is [3,3]: a one-channel image.
  r = run_tool("inspect", {"--export", "exr", "--section", "irradiance", "--row", "1", "-o", dir / "r.exr", kGood});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  in = OIIO::ImageInput::open(dir / "r.exr");
  ASSERT_TRUE(in);
  EXPECT_EQ(in->spec().channelnames, std::vector<std::string>{"Y"});
}

TEST(Inspect, VerifyJsonListsEveryFile) {
  RunResult r = run_tool("inspect", {"--verify", "--json", kGood, fixture("bad_magic.gather")});
  EXPECT_EQ(r.exit_code, 3);
  json all = json::parse(r.out);
  EXPECT_EQ(all["bad_files"], 1);
  json j = all["files"];
  ASSERT_EQ(j.size(), 2u);
  EXPECT_EQ(j[0]["ok"], true);
  EXPECT_EQ(j[1]["ok"], false);
  EXPECT_NE(j[1]["error"].get<std::string>().find("bad magic"), std::string::npos);
}

TEST(Inspect, StatsOfAnF16View) {
  auto c = icheat::Container::open(kGood);
  auto stats = icheat::compute_stats(icheat::section_view(c, "weights", 1));
  EXPECT_EQ(stats.count, 3u);
  EXPECT_EQ(stats.finite, 1u);
  EXPECT_EQ(stats.nan, 1u);
  EXPECT_EQ(stats.inf, 1u);
  EXPECT_EQ(stats.min, -2.0);
}

// Found by fuzz/container_fuzzer: [2^40, 0] holds no bytes, so it verifies, and CSV used to
// write one empty line per first-axis index, forever.
TEST(Inspect, EmptySectionWithHugeExtentIsQuick) {
  icheat::ContainerWriter w("edit", {});
  w.add_bytes("empty", icheat::DType::F32, {std::uint64_t(1) << 40, 0}, {});
  auto c = icheat::Container::from_bytes(w.serialize(), "mem");
  auto view = icheat::section_view(c, "empty");
  std::ostringstream out;
  icheat::write_csv(out, view);
  icheat::print_values(out, view, 0);
  EXPECT_EQ(out.str(), "");
  EXPECT_EQ(icheat::compute_stats(view).count, 0u);
}

// --compare: A | B | |A − B| × 4 side by side, tone-mapped like --png; A and B of other sizes are invalid input.
TEST(InspectTool, CompareWritesThreePanelsSideBySide) {
  TempDir dir;
  const int w = 4, h = 2;
  std::vector<float> a(3 * w * h, 0.25f), b = a;
  b[0] = 0.125f;  // pixel 0, R
  icheat::write_exr(dir / "a.exr", w, h, {"R", "G", "B"}, a);
  icheat::write_exr(dir / "b.exr", w, h, {"R", "G", "B"}, b);
  RunResult r = run_tool("inspect", {"--compare", dir / "a.exr", dir / "b.exr", "-o", dir / "c.png", "--quiet"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  icheat::FloatImage png = icheat::read_image(dir / "c.png");
  ASSERT_EQ(png.width, 3 * w);
  ASSERT_EQ(png.height, h);
  auto at = [&](int x, int y, int c) { return png.pixels[std::size_t(png.channels) * std::size_t(y * png.width + x) + std::size_t(c)]; };
  EXPECT_NEAR(at(1, 0, 0), at(w + 1, 0, 0), 1e-6);      // A and B agree away from pixel 0
  EXPECT_LT(at(w, 0, 0), at(0, 0, 0));                  // B's pixel 0 is darker
  EXPECT_NEAR(at(2 * w, 0, 0), icheat::linear_to_srgb8(0.5f) / 255.0f, 1e-6);  // |0.25 − 0.125| × 4, sRGB
  EXPECT_EQ(at(2 * w + 1, 0, 0), 0.0f);                 // no difference elsewhere
  EXPECT_EQ(at(2 * w, 0, 1), 0.0f);

  icheat::write_exr(dir / "small.exr", 2, 2, {"R", "G", "B"}, std::vector<float>(12, 0.0f));
  r = run_tool("inspect", {"--compare", dir / "a.exr", dir / "small.exr", "-o", dir / "d.png"});
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("image sizes differ"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "d.png"));
}
