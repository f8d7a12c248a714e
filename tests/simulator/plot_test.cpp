// The PNG encoder and the plot rasteriser.
#include <gtest/gtest.h>

#include <cstring>
#include <string>

#include "tools/plot/plot.hpp"

namespace rhpos::plot {
namespace {

uint32_t be32(const uint8_t* p) { return (uint32_t(p[0]) << 24) | (uint32_t(p[1]) << 16) | (uint32_t(p[2]) << 8) | p[3]; }

TEST(Png, ChecksumsMatchTheirReferenceValues) {
  const char* s = "123456789";
  EXPECT_EQ(crc32(reinterpret_cast<const uint8_t*>(s), 9), 0xCBF43926u);  // the CRC-32 check value
  const char* w = "Wikipedia";
  EXPECT_EQ(adler32(reinterpret_cast<const uint8_t*>(w), 9), 0x11E60398u);
}

TEST(Png, StoredBlocksHoldTheExactPixels) {
  // Large enough for several 65535-byte stored blocks.
  Image img(160, 200);
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) img.blend(x, y, {uint8_t(x), uint8_t(y), uint8_t(x ^ y)}, 1.0);
  const std::vector<uint8_t> png = encode_png(img);
  const uint8_t sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  ASSERT_EQ(std::memcmp(png.data(), sig, 8), 0);
  size_t pos = 8;
  std::vector<uint8_t> idat;
  std::vector<std::string> types;
  while (pos < png.size()) {
    const uint32_t len = be32(&png[pos]);
    const std::string type(reinterpret_cast<const char*>(&png[pos + 4]), 4);
    types.push_back(type);
    EXPECT_EQ(crc32(&png[pos + 4], len + 4), be32(&png[pos + 8 + len])) << type;
    if (type == "IHDR") {
      EXPECT_EQ(be32(&png[pos + 8]), 160u);
      EXPECT_EQ(be32(&png[pos + 12]), 200u);
    }
    if (type == "IDAT") idat.insert(idat.end(), &png[pos + 8], &png[pos + 8 + len]);
    pos += 12 + len;
  }
  EXPECT_EQ(types, (std::vector<std::string>{"IHDR", "IDAT", "IEND"}));
  ASSERT_GT(idat.size(), 6u);
  EXPECT_EQ(((idat[0] << 8) | idat[1]) % 31, 0);
  std::vector<uint8_t> raw;
  size_t p = 2;
  bool last = false;
  int blocks = 0;
  while (!last) {
    last = idat[p] & 1;
    ASSERT_EQ(idat[p] & 6, 0);  // stored
    const uint16_t n = idat[p + 1] | (idat[p + 2] << 8);
    const uint16_t nn = idat[p + 3] | (idat[p + 4] << 8);
    ASSERT_EQ(uint16_t(~n), nn);
    raw.insert(raw.end(), &idat[p + 5], &idat[p + 5 + n]);
    p += 5 + n;
    ++blocks;
  }
  EXPECT_GT(blocks, 1);
  EXPECT_EQ(be32(&idat[p]), adler32(raw.data(), raw.size()));
  ASSERT_EQ(raw.size(), size_t(200 * (1 + 160 * 3)));
  for (int y = 0; y < 200; y += 37)
    for (int x = 0; x < 160; x += 23) {
      const uint8_t* px = &raw[y * (1 + 480) + 1 + x * 3];
      EXPECT_EQ(px[0], uint8_t(x));
      EXPECT_EQ(px[1], uint8_t(y));
      EXPECT_EQ(px[2], uint8_t(x ^ y));
    }
}

TEST(Plot, DrawsSeriesInsideTheAxesInTheirColours) {
  Figure f;
  f.width_px = 400;
  f.height_px = 300;
  f.title = "t";
  f.legend = false;
  f.grid = false;
  f.x_range = std::make_pair(0.0, 10.0);
  f.y_range = std::make_pair(0.0, 10.0);
  f.add_line("red", {0, 10}, {5, 5}).color = Color{255, 0, 0};
  f.add_scatter("blue", {2.0}, {8.0}).color = Color{0, 0, 255};
  const Image img = render(f);
  ASSERT_EQ(img.width, 400);
  int red_rows_min = 1000, red_rows_max = -1, blue = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      const Color c = img.at(x, y);
      if (c.r > 200 && c.g < 60 && c.b < 60) {
        red_rows_min = std::min(red_rows_min, y);
        red_rows_max = std::max(red_rows_max, y);
      }
      if (c.b > 200 && c.r < 60 && c.g < 60) ++blue;
    }
  // A 2 px horizontal line at y = 5: a narrow band of rows in the middle of the plot area.
  EXPECT_LE(red_rows_max - red_rows_min, 3);
  EXPECT_GT(red_rows_min, 60);
  EXPECT_LT(red_rows_max, 240);
  EXPECT_GT(blue, 10);  // a marker of radius 3
  EXPECT_LT(blue, 60);
}

TEST(Plot, NiceTicks) {
  EXPECT_EQ(nice_ticks(0, 10, 5), (std::vector<double>{0, 2, 4, 6, 8, 10}));
  const auto t = nice_ticks(3.37, 7.96, 6);
  ASSERT_FALSE(t.empty());
  EXPECT_GE(t.front(), 3.37);
  EXPECT_LE(t.back(), 7.96);
  EXPECT_TRUE(nice_ticks(1, 1).empty());
}

TEST(Plot, TextIsDrawn) {
  Image img(100, 20);
  const int w = draw_text(img, 2, 2, "Ab-1.5", {0, 0, 0}, 1);
  EXPECT_EQ(w, 36);
  int dark = 0;
  for (int y = 0; y < 20; ++y)
    for (int x = 0; x < 100; ++x) dark += img.at(x, y).r == 0;
  EXPECT_GT(dark, 30);
}

}  // namespace
}  // namespace rhpos::plot
