#pragma once
/// A small plotting library that writes PNG files with no outside dependency: line and scatter plots
/// with axes, ticks, labels and a legend, drawn by its own anti-aliased rasteriser and saved by a
/// minimal PNG encoder (stored deflate blocks, CRC-32, Adler-32).
///
/// Use:
///   rhpos::plot::Figure fig;
///   fig.title = "Rings on the target";  fig.x_label = "distance (m)";  fig.y_label = "rings";
///   fig.add_line("closed form", xs, ys);
///   fig.add_scatter("left unit", xs2, ys2);
///   std::string error;
///   if (!rhpos::plot::save_png(fig, "rings.png", error)) { ... }
/// Several panels side by side or stacked: save_png_grid({fig_a, fig_b}, 2, "fig5.png", error).
/// Text is a 5x7 bitmap font (ASCII; lower case is drawn as small capitals).

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace rhpos::plot {

struct Color {
  uint8_t r = 0, g = 0, b = 0;
};

/// A colour-blind-safe cycle (Okabe-Ito), used when a series gives no colour.
Color palette(size_t index);

enum class Style : uint8_t { kLine, kScatter, kLineAndMarkers };

struct Series {
  std::string label;             ///< shown in the legend; empty: not listed
  std::vector<double> x, y;      ///< same length; non-finite values break a line
  Style style = Style::kLine;
  std::optional<Color> color;    ///< default: palette(index)
  double line_width_px = 2.0;
  double marker_radius_px = 3.0;
  bool dashed = false;
};

struct Figure {
  int width_px = 900, height_px = 560;
  std::string title, x_label, y_label;
  std::vector<Series> series;
  std::optional<std::pair<double, double>> x_range, y_range;  ///< default: the data, padded
  bool equal_aspect = false;     ///< one metre is as long on both axes (trajectories)
  bool legend = true;
  bool grid = true;

  Series& add_line(const std::string& label, std::vector<double> x, std::vector<double> y);
  Series& add_scatter(const std::string& label, std::vector<double> x, std::vector<double> y);
};

/// An RGB image, rows top to bottom.
struct Image {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;  ///< width * height * 3
  Image() = default;
  Image(int w, int h, Color fill = {255, 255, 255});
  /// Alpha-blends `c` over pixel (x, y) with coverage `alpha` in [0, 1]; outside pixels are ignored.
  void blend(int x, int y, Color c, double alpha);
  Color at(int x, int y) const;
  /// Copies `src` with its top-left corner at (x, y).
  void paste(const Image& src, int x, int y);
};

/// Draws the figure.
Image render(const Figure& figure);
/// Panels in a grid of `columns`, each panel at its own figure size (the largest sets the cell).
Image render_grid(const std::vector<Figure>& figures, int columns);

/// The PNG file bytes of an image (8-bit RGB, no interlace, stored deflate blocks).
std::vector<uint8_t> encode_png(const Image& image);
bool write_png(const Image& image, const std::string& path, std::string& error);
bool save_png(const Figure& figure, const std::string& path, std::string& error);
bool save_png_grid(const std::vector<Figure>& figures, int columns, const std::string& path, std::string& error);

/// Checksums of the PNG format: CRC-32 (ISO 3309, polynomial 0xEDB88320) and zlib's Adler-32.
uint32_t crc32(const uint8_t* data, size_t size, uint32_t crc = 0);
uint32_t adler32(const uint8_t* data, size_t size, uint32_t adler = 1);

/// "Nice" tick positions (1, 2, 5 x 10^k steps) covering [lo, hi], about `target` of them.
std::vector<double> nice_ticks(double lo, double hi, int target = 6);

/// Draws text with the 5x7 font at integer `scale`; (x, y) is the top-left corner. Returns the width.
int draw_text(Image& image, int x, int y, const std::string& text, Color color, int scale = 1);
int text_width(const std::string& text, int scale = 1);

}  // namespace rhpos::plot
