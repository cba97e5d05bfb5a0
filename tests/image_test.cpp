// EXR and PNG writers: channels and layers, metadata, determinism, tone map, atomicity.
#include "image/image.h"

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include "core/error.h"
#include "tool_runner.h"

using namespace icheat;
using icheat::test::TempDir;

TEST(Image, ExrKeepsLayeredChannelsValuesAndMetadata) {
  TempDir dir;
  std::vector<std::string> names = {"beauty.R", "beauty.G", "beauty.B", "direct.R", "direct.G", "direct.B"};
  std::vector<float> pixels(2 * 3 * names.size());
  for (std::size_t i = 0; i < pixels.size(); ++i) pixels[i] = 0.25f * float(i) - 1.f;
  write_exr(dir / "a.exr", 3, 2, names, pixels, {{"icheat:scene", "box.gltf"}, {"icheat:frame", 7}});

  auto in = OIIO::ImageInput::open(dir / "a.exr");
  ASSERT_TRUE(in) << OIIO::geterror();
  const OIIO::ImageSpec& spec = in->spec();
  EXPECT_EQ(spec.width, 3);
  EXPECT_EQ(spec.height, 2);
  ASSERT_EQ(spec.nchannels, 6);
  EXPECT_EQ(spec.format, OIIO::TypeDesc::FLOAT);
  EXPECT_EQ(spec.get_string_attribute("icheat:scene"), "box.gltf");
  EXPECT_EQ(spec.get_int_attribute("icheat:frame"), 7);
  EXPECT_EQ(spec.get_string_attribute("DateTime"), "");
  std::vector<float> back(pixels.size());
  ASSERT_TRUE(in->read_image(0, 0, 0, 6, OIIO::TypeDesc::FLOAT, back.data()));
  // OpenEXR stores channels sorted by name; compare by name.
  for (int c = 0; c < 6; ++c) {
    auto it = std::find(names.begin(), names.end(), spec.channelnames[c]);
    ASSERT_NE(it, names.end()) << spec.channelnames[c];
    std::size_t source = it - names.begin();
    for (int p = 0; p < 6; ++p) EXPECT_EQ(back[p * 6 + c], pixels[p * 6 + source]) << spec.channelnames[c];
  }
}

TEST(Image, ExrBytesAreDeterministic) {
  TempDir dir;
  std::vector<float> pixels = {0.f, 1.f, 2.f, 3.f};
  write_exr(dir / "a.exr", 2, 2, {"Y"}, pixels);
  write_exr(dir / "b.exr", 2, 2, {"Y"}, pixels);
  EXPECT_EQ(icheat::test::read_text(dir / "a.exr"), icheat::test::read_text(dir / "b.exr"));
}

TEST(Image, PngToneMapsLinearToSrgb) {
  EXPECT_EQ(linear_to_srgb8(0.f), 0);
  EXPECT_EQ(linear_to_srgb8(-1.f), 0);
  EXPECT_EQ(linear_to_srgb8(std::nanf("")), 0);
  EXPECT_EQ(linear_to_srgb8(1.f), 255);
  EXPECT_EQ(linear_to_srgb8(7.f), 255);
  EXPECT_EQ(linear_to_srgb8(0.5f), 188);  // 1.055 * 0.5^(1/2.4) - 0.055 = 0.7354
  EXPECT_EQ(linear_to_srgb8(0.002f), 7);  // linear toe: 12.92 * 0.002 * 255 = 6.6

  TempDir dir;
  // RGBA: one stop of exposure doubles colour, alpha is left linear.
  std::vector<float> pixels = {0.25f, 0.5f, 1.f, 0.5f};
  write_png(dir / "a.png", 1, 1, 4, pixels, 1.f);
  OIIO::ImageSpec straight;
  straight.attribute("oiio:UnassociatedAlpha", 1);  // read the stored bytes, not premultiplied ones
  auto in = OIIO::ImageInput::open(dir / "a.png", &straight);
  ASSERT_TRUE(in) << OIIO::geterror();
  ASSERT_EQ(in->spec().nchannels, 4);
  unsigned char rgba[4];
  ASSERT_TRUE(in->read_image(0, 0, 0, 4, OIIO::TypeDesc::UINT8, rgba));
  EXPECT_EQ(rgba[0], 188);
  EXPECT_EQ(rgba[1], 255);
  EXPECT_EQ(rgba[2], 255);
  EXPECT_EQ(rgba[3], 128);
}

TEST(Image, DefaultChannelNames) {
  EXPECT_EQ(default_channel_names(1), (std::vector<std::string>{"Y"}));
  EXPECT_EQ(default_channel_names(3), (std::vector<std::string>{"R", "G", "B"}));
  EXPECT_EQ(default_channel_names(4, "beauty"),
            (std::vector<std::string>{"beauty.R", "beauty.G", "beauty.B", "beauty.A"}));
  EXPECT_THROW(default_channel_names(5), std::logic_error);
}

TEST(Image, BadArgumentsAndUnwritablePathsLeaveNothing) {
  TempDir dir;
  std::vector<float> pixels(5);
  EXPECT_THROW(write_exr(dir / "a.exr", 2, 2, {"Y"}, pixels), std::logic_error);
  EXPECT_THROW(write_exr(dir / "a.exr", 1, 1, {"R", "R"}, std::span(pixels).first(2)), std::logic_error);
  EXPECT_THROW(write_exr(dir / "missing/a.exr", 5, 1, {"Y"}, pixels), RuntimeError);
  EXPECT_THROW(write_exr(dir / "a.unknownext", 5, 1, {"Y"}, pixels), RuntimeError);
  EXPECT_TRUE(dir.entries().empty());
}
