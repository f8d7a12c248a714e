#pragma once
/// Line and scatter plots with axes, exact tick labels, axis titles, a legend beside the data and
/// filled bands (e.g. a +-3 sigma envelope), drawn by cairo as PNG (deflate-compressed) or SVG.
///
/// Use:
///   rhpos::plot::Figure fig;
///   fig.title = "Rings on the target";  fig.x_label = "distance (m)";  fig.y_label = "rings";
///   fig.add_line("closed form", xs, ys);
///   fig.add_scatter("left unit", xs2, ys2);
///   std::string error;
///   if (!rhpos::plot::save(fig, "rings.png", error)) { ... }
/// Several panels stacked or side by side: save_grid({fig_a, fig_b}, 1, "fig5.svg", error).
///
/// The format is the file's extension: ".png" or ".svg" (any case); anything else is refused with
/// an error naming both. Text is set in the "sans-serif" face that fontconfig resolves (DejaVu Sans
/// with the package's fonts-dejavu-core). Both formats are the same drawing on two cairo surfaces;
/// cairo's SVG surface writes the text as the font's glyph outlines, so it looks the same in any
/// viewer, with or without that font.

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

/// The area between two curves over the same x, filled translucent under the series.
struct Band {
  std::string label;                 ///< shown in the legend; empty: not listed
  std::vector<double> x, lo, hi;     ///< same length; a non-finite value splits the band
  Color color{120, 120, 120};
  double opacity = 0.3;
};

struct Figure {
  int width_px = 900, height_px = 560;
  std::string title, x_label, y_label;  ///< axis titles carry their unit: "distance (m)"
  std::vector<Series> series;
  std::vector<Band> bands;
  std::optional<std::pair<double, double>> x_range, y_range;  ///< default: the data, padded
  bool equal_aspect = false;     ///< one metre is as long on both axes (trajectories)
  bool legend = true;            ///< to the right of the data area, never over it
  bool grid = true;

  Series& add_line(const std::string& label, std::vector<double> x, std::vector<double> y);
  Series& add_scatter(const std::string& label, std::vector<double> x, std::vector<double> y);
  Band& add_band(const std::string& label, std::vector<double> x, std::vector<double> lo, std::vector<double> hi);
};

/// One axis tick: its value and the label printed for it, which is that value exactly.
struct Tick {
  double value = 0;
  std::string label;
};

/// Ticks at the multiples of a step of 1, 2 or 5 x 10^k inside [lo, hi], about `target` of them
/// (the smallest such step giving at most `target` intervals). Each label has exactly the decimals
/// the step needs (step 0.1: "0.3"; step 20: "40"; step 2e-5: "0.00004"), made from the integer
/// multiple, so it is the tick's value and never a rounding of it; zero is "0", "0.0", ..., never
/// "-0". Empty when the range is empty, not finite, or too large for its step (|value| / step
/// beyond 1e15, where doubles stop being exact).
std::vector<Tick> nice_ticks(double lo, double hi, int target = 6);

/// Width in pixels of `text` at `size_px` in the plot face (cairo's measurement).
double text_width_px(const std::string& text, double size_px);

/// Writes one figure, or panels in a grid of `columns` (each column as wide as its widest figure,
/// each row as high as its highest),
/// to `path` as PNG or SVG by its extension. False with `error` naming the file and the problem.
bool save(const Figure& figure, const std::string& path, std::string& error);
bool save_grid(const std::vector<Figure>& figures, int columns, const std::string& path, std::string& error);

}  // namespace rhpos::plot
