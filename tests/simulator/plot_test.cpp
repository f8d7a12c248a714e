// The plots: exact tick labels, PNG and SVG through cairo (the PNG decoded back with cairo).
#include <gtest/gtest.h>

#include <cairo.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "tools/plot/plot.hpp"

namespace rhpos::plot {
namespace {

namespace fs = std::filesystem;

std::vector<std::string> labels(const std::vector<Tick>& ticks) {
  std::vector<std::string> out;
  for (const auto& t : ticks) out.push_back(t.label);
  return out;
}

std::vector<double> values(const std::vector<Tick>& ticks) {
  std::vector<double> out;
  for (const auto& t : ticks) out.push_back(t.value);
  return out;
}

size_t decimals(const std::string& label) {
  const auto dot = label.find('.');
  return dot == std::string::npos ? 0 : label.size() - dot - 1;
}

TEST(Ticks, StepsOfOneTwoFiveWithTheDecimalsTheStepNeeds) {
  EXPECT_EQ(labels(nice_ticks(0, 0.37)), (std::vector<std::string>{"0.0", "0.1", "0.2", "0.3"}));
  EXPECT_EQ(values(nice_ticks(0, 0.37)), (std::vector<double>{0.0, 0.1, 0.2, 0.3}));
  EXPECT_EQ(labels(nice_ticks(0, 10, 5)), (std::vector<std::string>{"0", "2", "4", "6", "8", "10"}));
  EXPECT_EQ(labels(nice_ticks(1200, 5600)), (std::vector<std::string>{"2000", "3000", "4000", "5000"}));
  EXPECT_EQ(labels(nice_ticks(0, 1e-4, 5)),
            (std::vector<std::string>{"0.00000", "0.00002", "0.00004", "0.00006", "0.00008", "0.00010"}));
  EXPECT_EQ(labels(nice_ticks(1.00001, 1.000052, 5)),
            (std::vector<std::string>{"1.00001", "1.00002", "1.00003", "1.00004", "1.00005"}));
  // A step of 5: one decimal for 0.5, none for 50.
  EXPECT_EQ(labels(nice_ticks(0, 2.4, 5)), (std::vector<std::string>{"0.0", "0.5", "1.0", "1.5", "2.0"}));
  EXPECT_EQ(labels(nice_ticks(0, 240, 5)), (std::vector<std::string>{"0", "50", "100", "150", "200"}));
}

TEST(Ticks, NegativeRangesAndZeroWithoutASign) {
  EXPECT_EQ(labels(nice_ticks(-0.37, -0.02)), (std::vector<std::string>{"-0.3", "-0.2", "-0.1"}));
  EXPECT_EQ(labels(nice_ticks(-1.3, 2.1)), (std::vector<std::string>{"-1", "0", "1", "2"}));
  EXPECT_EQ(labels(nice_ticks(-0.5, 0.5)), (std::vector<std::string>{"-0.4", "-0.2", "0.0", "0.2", "0.4"}));
  EXPECT_EQ(labels(nice_ticks(-0.5, 0.5, 4)), (std::vector<std::string>{"-0.5", "0.0", "0.5"}));
  EXPECT_EQ(labels(nice_ticks(-3e-5, 1e-5, 4)),
            (std::vector<std::string>{"-0.00003", "-0.00002", "-0.00001", "0.00000", "0.00001"}));
}

TEST(Ticks, EveryLabelIsExactlyItsTicksValue) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> exponent(-7, 7), unit(-1, 1);
  int checked = 0;
  for (int i = 0; i < 3000; ++i) {
    const double scale = std::pow(10.0, exponent(rng));
    double lo = unit(rng) * scale * 10, hi = unit(rng) * scale * 10;
    if (lo > hi) std::swap(lo, hi);
    const auto ticks = nice_ticks(lo, hi);
    if (hi - lo < 1e-300) continue;
    ASSERT_GE(ticks.size(), 2u) << lo << " .. " << hi;
    ASSERT_LE(ticks.size(), 7u) << lo << " .. " << hi;
    const double step = ticks[1].value - ticks[0].value;
    const double mantissa = step / std::pow(10.0, std::floor(std::log10(step) + 1e-9));
    EXPECT_TRUE(std::abs(mantissa - 1) < 1e-6 || std::abs(mantissa - 2) < 1e-6 || std::abs(mantissa - 5) < 1e-6)
        << "step " << step;
    for (const auto& t : ticks) {
      // strtod gives the double nearest the decimal: the label is that value, not a rounding of it.
      EXPECT_EQ(std::strtod(t.label.c_str(), nullptr), t.value) << t.label;
      EXPECT_EQ(decimals(t.label), decimals(ticks[0].label)) << t.label;
      EXPECT_NE(t.label.rfind("-0", 0) == 0 && t.value == 0, true) << t.label;
      EXPECT_GE(t.value, lo - 1e-9 * step);
      EXPECT_LE(t.value, hi + 1e-9 * step);
      ++checked;
    }
    // The step needs exactly these decimals: one fewer could not print it.
    const size_t d = decimals(ticks[0].label);
    if (d > 0) {
      EXPECT_GT(std::abs(std::round(step * std::pow(10.0, d - 1)) - step * std::pow(10.0, d - 1)), 1e-6);
    }
  }
  EXPECT_GT(checked, 8000);
}

TEST(Ticks, NothingForAnEmptyOrNonFiniteRange) {
  EXPECT_TRUE(nice_ticks(1, 1).empty());
  EXPECT_TRUE(nice_ticks(2, 1).empty());
  EXPECT_TRUE(nice_ticks(0, INFINITY).empty());
  EXPECT_TRUE(nice_ticks(NAN, 1).empty());
  EXPECT_TRUE(nice_ticks(1e17, 1e17 + 64).empty());  // doubles are not exact at that step
}

TEST(Text, IsSetInAProportionalFont) {
  // A bitmap or monospaced fallback would give equal widths; a sans face makes W far wider than i.
  const double w = text_width_px("WWWWWWWW", 12), i = text_width_px("iiiiiiii", 12);
  EXPECT_GT(w, 2 * i);
  // Unhinted metrics: the layout scales with the size, as the SVG's text does in a viewer.
  EXPECT_NEAR(text_width_px("distance (m)", 24), 2 * text_width_px("distance (m)", 12), 0.01);
  EXPECT_GT(text_width_px("distance (m)", 12), 40);
  EXPECT_LT(text_width_px("distance (m)", 12), 120);
}

class Files : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("rhpos_plot_test_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

Figure sample() {
  Figure f;
  f.width_px = 640;
  f.height_px = 400;
  f.title = "Fused error & bound <cm>";
  f.x_label = "time (s)";
  f.y_label = "X error (cm)";
  f.grid = false;
  f.x_range = std::make_pair(0.0, 10.0);
  f.y_range = std::make_pair(0.0, 10.0);
  f.add_line("red line", {0, 10}, {5, 5}).color = Color{255, 0, 0};
  f.add_scatter("blue dot", {2.0}, {8.0}).color = Color{0, 0, 255};
  f.add_band("±3σ band", {0, 10}, {1, 1}, {2, 2}).color = Color{0, 160, 0};
  return f;
}

struct Decoded {
  int width = 0, height = 0;
  std::vector<uint32_t> rgb;  ///< 0x00RRGGBB
  uint8_t r(int x, int y) const { return (rgb[y * width + x] >> 16) & 0xFF; }
  uint8_t g(int x, int y) const { return (rgb[y * width + x] >> 8) & 0xFF; }
  uint8_t b(int x, int y) const { return rgb[y * width + x] & 0xFF; }
};

bool decode(const std::string& file, Decoded& out) {
  cairo_surface_t* s = cairo_image_surface_create_from_png(file.c_str());
  const bool ok = cairo_surface_status(s) == CAIRO_STATUS_SUCCESS;
  if (ok) {
    cairo_surface_flush(s);
    out.width = cairo_image_surface_get_width(s);
    out.height = cairo_image_surface_get_height(s);
    const int stride = cairo_image_surface_get_stride(s);
    const unsigned char* data = cairo_image_surface_get_data(s);
    out.rgb.resize(static_cast<size_t>(out.width) * out.height);
    for (int y = 0; y < out.height; ++y)
      for (int x = 0; x < out.width; ++x)
        out.rgb[y * out.width + x] = *reinterpret_cast<const uint32_t*>(data + y * stride + 4 * x) & 0xFFFFFF;
  }
  cairo_surface_destroy(s);
  return ok;
}

TEST_F(Files, PngDecodesWithCairoAtItsSizeAndIsCompressed) {
  std::string error;
  ASSERT_TRUE(save(sample(), path("one.png"), error)) << error;
  Decoded img;
  ASSERT_TRUE(decode(path("one.png"), img));
  EXPECT_EQ(img.width, 640);
  EXPECT_EQ(img.height, 400);
  // Uncompressed this is 640 * 400 * 4 bytes; a plot of lines and text deflates to a few per cent.
  EXPECT_LT(fs::file_size(path("one.png")), 640u * 400u * 4u / 20u);

  int red_min = 1000, red_max = -1, red_x_min = 1000, blue = 0, green = 0;
  std::vector<std::pair<int, int>> red;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      if (img.r(x, y) > 200 && img.g(x, y) < 60 && img.b(x, y) < 60) {
        // the legend's swatch is red too: only the data area's left half counts for the line
        if (x < 300) {
          red_min = std::min(red_min, y);
          red_max = std::max(red_max, y);
        }
        red_x_min = std::min(red_x_min, x);
        red.push_back({x, y});
      }
      if (img.b(x, y) > 200 && img.r(x, y) < 60 && img.g(x, y) < 60) ++blue;
      // the band: green at 30 % over white
      const bool pale = img.r(x, y) > 150 && img.r(x, y) < 200 && img.b(x, y) > 150 && img.b(x, y) < 200;
      if (img.g(x, y) > 200 && pale) ++green;
    }
  // A 2 px horizontal line at y = 5: a narrow band of rows in the middle of the data area.
  EXPECT_LE(red_max - red_min, 3);
  EXPECT_GT(red_min, 100);
  EXPECT_LT(red_max, 300);
  EXPECT_LT(red_x_min, 120);  // the line starts at the left edge of the data area
  EXPECT_GT(blue, 10);         // a marker of radius 3, and its legend entry
  EXPECT_LT(blue, 120);
  EXPECT_GT(green, 5000);      // a band one tenth of the data area high
  // The legend is beside the data, not over it: its red swatch (the red pixels off the line's rows)
  // lies right of the line's last pixel, which is the data area's right edge.
  int line_right = -1, swatch_left = 1000;
  for (const auto& [x, y] : red) {
    if (y >= red_min && y <= red_max) line_right = std::max(line_right, x);
    else swatch_left = std::min(swatch_left, x);
  }
  ASSERT_LT(swatch_left, 1000) << "no legend swatch found";
  EXPECT_GT(swatch_left, line_right);
  EXPECT_GT(line_right, 400);  // the line spans the data area
}

TEST_F(Files, GridOfPanelsIsAsLargeAsItsCells) {
  std::string error;
  Figure small = sample();
  small.height_px = 300;
  ASSERT_TRUE(save_grid({sample(), small, sample()}, 2, path("grid.png"), error)) << error;
  Decoded img;
  ASSERT_TRUE(decode(path("grid.png"), img));
  EXPECT_EQ(img.width, 1280);
  EXPECT_EQ(img.height, 800);
  // Stacked: the short panel takes only its own height.
  ASSERT_TRUE(save_grid({sample(), small}, 1, path("stack.png"), error)) << error;
  ASSERT_TRUE(decode(path("stack.png"), img));
  EXPECT_EQ(img.width, 640);
  EXPECT_EQ(img.height, 700);
  Figure huge = sample();
  huge.height_px = 20000;
  EXPECT_FALSE(save_grid({huge, huge}, 1, path("huge.png"), error));
  EXPECT_NE(error.find("at most 32767"), std::string::npos) << error;
  huge.width_px = 0;
  EXPECT_FALSE(save(huge, path("zero.svg"), error));
  EXPECT_NE(error.find("expected both sizes positive"), std::string::npos) << error;
}

/// XML well-formedness, as much as an SVG of ours needs: every tag closed in order, attributes quoted,
/// no raw '<' or stray '&' in text or attribute values.
bool well_formed(const std::string& xml, std::string& why) {
  std::vector<std::string> open;
  size_t i = 0;
  auto check_entities = [&](const std::string& text) {
    static const std::regex entity("&(amp|lt|gt|quot|apos|#[0-9]+|#x[0-9a-fA-F]+);");
    for (size_t k = text.find('&'); k != std::string::npos; k = text.find('&', k + 1)) {
      std::smatch m;
      const std::string rest = text.substr(k, 12);
      if (!std::regex_search(rest, m, entity) || m.position(0) != 0) return false;
    }
    return text.find('<') == std::string::npos;
  };
  bool root_seen = false;
  while (i < xml.size()) {
    const size_t lt = xml.find('<', i);
    const std::string text = xml.substr(i, lt == std::string::npos ? std::string::npos : lt - i);
    if (!check_entities(text)) return why = "bad text: " + text.substr(0, 60), false;
    if (open.empty() && root_seen && text.find_first_not_of(" \n\r\t") != std::string::npos)
      return why = "text after the root", false;
    if (lt == std::string::npos) break;
    const size_t gt = xml.find('>', lt);
    if (gt == std::string::npos) return why = "unterminated tag", false;
    std::string tag = xml.substr(lt + 1, gt - lt - 1);
    i = gt + 1;
    if (tag.rfind("?xml", 0) == 0) {
      if (lt != 0) return why = "XML declaration not first", false;
      continue;
    }
    if (!tag.empty() && tag[0] == '/') {
      if (open.empty() || open.back() != tag.substr(1)) return why = "mismatched </" + tag.substr(1) + ">", false;
      open.pop_back();
      continue;
    }
    const bool self_closing = !tag.empty() && tag.back() == '/';
    if (self_closing) tag.pop_back();
    static const std::regex element(R"re(^([A-Za-z][A-Za-z0-9:_-]*)((\s+[A-Za-z:_-]+="[^"<]*")*)\s*$)re");
    std::smatch m;
    if (!std::regex_match(tag, m, element)) return why = "bad tag <" + tag.substr(0, 80) + ">", false;
    if (!check_entities(m[2].str())) return why = "bad attribute in <" + m[1].str() + ">", false;
    if (open.empty() && root_seen) return why = "second root <" + m[1].str() + ">", false;
    root_seen = true;
    if (!self_closing) open.push_back(m[1].str());
  }
  if (!open.empty()) return why = "<" + open.back() + "> not closed", false;
  return root_seen ? true : (why = "no root element", false);
}

std::string read(const std::string& file) {
  std::ifstream in(file);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

TEST_F(Files, SvgIsWellFormedAtItsSizeWithTheTextDrawn) {
  std::string error;
  ASSERT_TRUE(save(sample(), path("one.svg"), error)) << error;
  const std::string svg = read(path("one.svg"));
  std::string why;
  EXPECT_TRUE(well_formed(svg, why)) << why;
  EXPECT_NE(svg.find("width=\"640px\" height=\"400px\""), std::string::npos) << svg.substr(0, 300);
  // The text is drawn as the font's glyphs: one symbol per distinct glyph, used once per character.
  // "time (s)", "X error (cm)", "red line", "blue dot", "+-3 sigma band", the title and the ticks
  // need well over 20 distinct glyphs.
  size_t glyphs = 0, uses = 0;
  for (size_t k = svg.find("<symbol"); k != std::string::npos; k = svg.find("<symbol", k + 1)) ++glyphs;
  for (size_t k = svg.find("<use"); k != std::string::npos; k = svg.find("<use", k + 1)) ++uses;
  EXPECT_GT(glyphs, 20u);
  EXPECT_GT(uses, 80u);
  // The same drawing as the PNG, so it is as small: no raster image inside.
  EXPECT_EQ(svg.find("<image"), std::string::npos);
}

TEST(WellFormed, TheCheckerRefusesBrokenXml) {
  std::string why;
  EXPECT_TRUE(well_formed("<svg a=\"1\"><g><text>a &amp; b</text></g></svg>", why)) << why;
  EXPECT_FALSE(well_formed("<svg><g></svg>", why));
  EXPECT_FALSE(well_formed("<svg><text>a & b</text></svg>", why));
  EXPECT_FALSE(well_formed("<svg a=1/>", why));
  EXPECT_FALSE(well_formed("<svg/><svg/>", why));
}

TEST_F(Files, TheFormatIsTheExtensionAndAnythingElseIsRefused) {
  std::string error;
  ASSERT_TRUE(save(sample(), path("upper.SVG"), error)) << error;
  EXPECT_EQ(read(path("upper.SVG")).rfind("<?xml", 0), 0u);
  EXPECT_FALSE(save(sample(), path("plot.jpg"), error));
  EXPECT_NE(error.find("'.jpg'"), std::string::npos) << error;
  EXPECT_NE(error.find(".png or .svg"), std::string::npos) << error;
  EXPECT_FALSE(fs::exists(path("plot.jpg")));
  EXPECT_FALSE(save(sample(), path("noextension"), error));
  EXPECT_NE(error.find("no extension"), std::string::npos) << error;
  for (const char* name : {"missing/dir/plot.png", "missing/dir/plot.svg"}) {
    error.clear();
    EXPECT_FALSE(save(sample(), path(name), error));
    EXPECT_NE(error.find(path(name)), std::string::npos) << error;
  }
  // Nothing to scale by (an empty given range, no data, a NaN): still a plot, not an error or a crash.
  Figure odd = sample();
  odd.x_range = std::make_pair(3.0, 3.0);
  odd.y_range = std::make_pair(NAN, 1.0);
  odd.add_line("nan", {NAN, 1, 2}, {1, NAN, 3});
  Figure none;
  ASSERT_TRUE(save_grid({odd, none}, 2, path("odd.png"), error)) << error;
  Decoded img;
  EXPECT_TRUE(decode(path("odd.png"), img));
  EXPECT_FALSE(save_grid({}, 1, path("empty.png"), error));
  EXPECT_NE(error.find("no figure"), std::string::npos) << error;
}

}  // namespace
}  // namespace rhpos::plot
