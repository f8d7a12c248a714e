#include "tools/plot/plot.hpp"

#include <cairo-svg.h>
#include <cairo.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <numbers>

namespace rhpos::plot {

namespace {

/// fontconfig resolves this generic family to an installed sans face (DejaVu Sans on Debian 12
/// with fonts-dejavu-core, which fontconfig-config itself depends on or on an alternative).
constexpr const char* kFontFamily = "sans-serif";
constexpr double kTickFont_px = 12, kAxisFont_px = 13, kTitleFont_px = 15, kLegendFont_px = 12;
constexpr double kDashOn_px = 9, kDashOff_px = 6;
/// Baseline below a line's centre that centres digits and capitals on it (DejaVu cap height ~0.73 em).
constexpr double kCentreToBaseline_em = 0.36;

enum class Anchor : uint8_t { kStart, kMiddle, kEnd };

struct Point {
  double x, y;
};

void set_source(cairo_t* cr, Color c, double opacity = 1.0) {
  cairo_set_source_rgba(cr, c.r / 255.0, c.g / 255.0, c.b / 255.0, opacity);
}

/// Advances unrounded to whole pixels: the layout then scales with the size, and both surfaces set
/// the text where the layout measured it.
void use_unhinted_metrics(cairo_t* cr) {
  cairo_font_options_t* options = cairo_font_options_create();
  cairo_font_options_set_hint_metrics(options, CAIRO_HINT_METRICS_OFF);
  cairo_set_font_options(cr, options);
  cairo_font_options_destroy(options);
}

void set_font(cairo_t* cr, double size_px, bool bold) {
  cairo_select_font_face(cr, kFontFamily, CAIRO_FONT_SLANT_NORMAL,
                         bold ? CAIRO_FONT_WEIGHT_BOLD : CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, size_px);
}

double advance_px(cairo_t* cr, const std::string& s, double size_px, bool bold) {
  set_font(cr, size_px, bold);
  cairo_text_extents_t ext;
  cairo_text_extents(cr, s.c_str(), &ext);
  return ext.x_advance;
}

/// What a figure is drawn on: a cairo context, of an image surface (PNG) or an SVG surface.
class Canvas {
 public:
  explicit Canvas(cairo_t* cr) : cr_(cr) {}
  void begin_group(double dx, double dy) {
    cairo_save(cr_);
    cairo_translate(cr_, dx, dy);
  }
  void end_group() { cairo_restore(cr_); }
  void begin_clip(double x, double y, double w, double h) {
    cairo_save(cr_);
    cairo_rectangle(cr_, x, y, w, h);
    cairo_clip(cr_);
  }
  void end_clip() { cairo_restore(cr_); }
  void polyline(const std::vector<Point>& pts, Color c, double width_px, bool dashed) {
    if (pts.size() < 2) return;
    cairo_new_path(cr_);
    cairo_move_to(cr_, pts[0].x, pts[0].y);
    for (size_t i = 1; i < pts.size(); ++i) cairo_line_to(cr_, pts[i].x, pts[i].y);
    const double dash[2] = {kDashOn_px, kDashOff_px};
    cairo_set_dash(cr_, dash, dashed ? 2 : 0, 0);
    cairo_set_line_width(cr_, width_px);
    cairo_set_line_join(cr_, CAIRO_LINE_JOIN_ROUND);
    cairo_set_line_cap(cr_, CAIRO_LINE_CAP_BUTT);
    set_source(cr_, c);
    cairo_stroke(cr_);
    cairo_set_dash(cr_, nullptr, 0, 0);
  }
  void fill_polygon(const std::vector<Point>& pts, Color c, double opacity) {
    if (pts.size() < 3) return;
    cairo_new_path(cr_);
    cairo_move_to(cr_, pts[0].x, pts[0].y);
    for (size_t i = 1; i < pts.size(); ++i) cairo_line_to(cr_, pts[i].x, pts[i].y);
    cairo_close_path(cr_);
    set_source(cr_, c, opacity);
    cairo_fill(cr_);
  }
  void fill_rect(double x, double y, double w, double h, Color c, double opacity) {
    cairo_rectangle(cr_, x, y, w, h);
    set_source(cr_, c, opacity);
    cairo_fill(cr_);
  }
  void stroke_rect(double x, double y, double w, double h, Color c, double width_px) {
    cairo_rectangle(cr_, x, y, w, h);
    cairo_set_line_width(cr_, width_px);
    set_source(cr_, c);
    cairo_stroke(cr_);
  }
  void disc(double cx, double cy, double r, Color c) {
    cairo_new_path(cr_);
    cairo_arc(cr_, cx, cy, r, 0, 2 * std::numbers::pi);
    set_source(cr_, c);
    cairo_fill(cr_);
  }
  void text(double x, double y, const std::string& s, double size_px, Anchor anchor, bool bold, bool upright,
            Color c) {
    const double w = advance_px(cr_, s, size_px, bold);
    const double shift = anchor == Anchor::kStart ? 0 : anchor == Anchor::kMiddle ? -0.5 * w : -w;
    cairo_save(cr_);
    cairo_translate(cr_, x, y);
    if (upright) cairo_rotate(cr_, -std::numbers::pi / 2);
    cairo_move_to(cr_, shift, 0);
    set_source(cr_, c);
    cairo_show_text(cr_, s.c_str());
    cairo_restore(cr_);
  }

 private:
  cairo_t* cr_;
};

/// One cairo context for measuring text, per thread (sweeps may plot from several).
cairo_t* measuring_context() {
  struct Holder {
    cairo_surface_t* surface = cairo_image_surface_create(CAIRO_FORMAT_ARGB32, 1, 1);
    cairo_t* cr = [this] {
      cairo_t* c = cairo_create(surface);
      use_unhinted_metrics(c);
      return c;
    }();
    ~Holder() {
      cairo_destroy(cr);
      cairo_surface_destroy(surface);
    }
  };
  thread_local Holder holder;
  return holder.cr;
}

double measure(const std::string& s, double size_px, bool bold = false) {
  return advance_px(measuring_context(), s, size_px, bold);
}

std::pair<double, double> data_range(const Figure& f, bool x_axis) {
  double lo = INFINITY, hi = -INFINITY;
  auto take = [&](const std::vector<double>& values) {
    for (double v : values)
      if (std::isfinite(v)) {
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
  };
  for (const auto& s : f.series) take(x_axis ? s.x : s.y);
  for (const auto& b : f.bands) {
    if (x_axis) {
      take(b.x);
    } else {
      take(b.lo);
      take(b.hi);
    }
  }
  if (!std::isfinite(lo)) return {0, 1};
  if (hi - lo < 1e-12) {
    const double pad = std::max(1e-3, std::abs(lo) * 0.1);
    return {lo - pad, hi + pad};
  }
  const double pad = 0.05 * (hi - lo);
  return {lo - pad, hi + pad};
}

struct LegendEntry {
  std::string label;
  Color color;
  const Series* series = nullptr;  ///< null: a band
  double opacity = 1;
};

constexpr Color kInk{40, 40, 40}, kGridColor{225, 225, 225};
constexpr double kSwatch_px = 28, kLegendGap_px = 14;

void draw_figure(Canvas& cv, const Figure& f) {
  std::vector<LegendEntry> legend;
  if (f.legend) {
    for (size_t i = 0; i < f.series.size(); ++i)
      if (!f.series[i].label.empty())
        legend.push_back({f.series[i].label, f.series[i].color ? *f.series[i].color : palette(i), &f.series[i], 1});
    for (const auto& b : f.bands)
      if (!b.label.empty()) legend.push_back({b.label, b.color, nullptr, b.opacity});
  }
  double legend_w = 0;
  for (const auto& e : legend) legend_w = std::max(legend_w, measure(e.label, kLegendFont_px));
  if (!legend.empty()) legend_w += kSwatch_px + 8;

  // A given range that is empty or not finite would put every point at infinity: the data's instead.
  auto usable = [](const std::optional<std::pair<double, double>>& r) {
    return r && std::isfinite(r->first) && std::isfinite(r->second) && r->second > r->first;
  };
  const auto [x0_lo, x0_hi] = usable(f.x_range) ? *f.x_range : data_range(f, true);
  const auto [y0_lo, y0_hi] = usable(f.y_range) ? *f.y_range : data_range(f, false);
  const double top = f.title.empty() ? 12 : 14 + kTitleFont_px + 10;
  const double bottom = 5 + 4 + kTickFont_px + 6 + (f.x_label.empty() ? 0 : kAxisFont_px + 8) + 4;
  const double right = legend.empty() ? 16 : kLegendGap_px + legend_w + 10;
  const double ph = std::max(10.0, f.height_px - top - bottom);

  // The left margin depends on the y tick labels, which (equal aspect) depend on the plot width:
  // two passes settle it.
  double left = 60, xlo = x0_lo, xhi = x0_hi, ylo = y0_lo, yhi = y0_hi, pw = 10;
  std::vector<Tick> yt;
  for (int pass = 0; pass < 2; ++pass) {
    xlo = x0_lo, xhi = x0_hi, ylo = y0_lo, yhi = y0_hi;
    pw = std::max(10.0, f.width_px - left - right);
    if (f.equal_aspect && xhi > xlo && yhi > ylo) {
      // Widen whichever axis has fewer pixels per unit, about its centre.
      const double sx = pw / (xhi - xlo), sy = ph / (yhi - ylo);
      if (sx > sy) {
        const double c = 0.5 * (xlo + xhi), half = 0.5 * pw / sy;
        xlo = c - half;
        xhi = c + half;
      } else {
        const double c = 0.5 * (ylo + yhi), half = 0.5 * ph / sx;
        ylo = c - half;
        yhi = c + half;
      }
    }
    yt = nice_ticks(ylo, yhi);
    double ytick_w = 0;
    for (const auto& t : yt) ytick_w = std::max(ytick_w, measure(t.label, kTickFont_px));
    left = std::ceil(10 + (f.y_label.empty() ? 0 : kAxisFont_px + 8) + ytick_w + 5 + 4);
  }
  const std::vector<Tick> xt = nice_ticks(xlo, xhi);
  auto px = [&](double x) { return left + (x - xlo) / (xhi - xlo) * pw; };
  auto py = [&](double y) { return top + ph - (y - ylo) / (yhi - ylo) * ph; };

  if (f.grid) {
    for (const auto& t : xt) cv.polyline({{px(t.value), top}, {px(t.value), top + ph}}, kGridColor, 1.0, false);
    for (const auto& t : yt) cv.polyline({{left, py(t.value)}, {left + pw, py(t.value)}}, kGridColor, 1.0, false);
  }
  cv.begin_clip(left, top, pw, ph);
  for (const auto& b : f.bands) {
    const size_t n = std::min({b.x.size(), b.lo.size(), b.hi.size()});
    std::vector<Point> upper, lower;
    auto flush = [&] {
      if (upper.size() >= 2) {
        std::vector<Point> poly = upper;
        poly.insert(poly.end(), lower.rbegin(), lower.rend());
        cv.fill_polygon(poly, b.color, b.opacity);
      }
      upper.clear();
      lower.clear();
    };
    for (size_t k = 0; k < n; ++k) {
      if (!std::isfinite(b.x[k]) || !std::isfinite(b.lo[k]) || !std::isfinite(b.hi[k])) {
        flush();
        continue;
      }
      upper.push_back({px(b.x[k]), py(b.hi[k])});
      lower.push_back({px(b.x[k]), py(b.lo[k])});
    }
    flush();
  }
  for (size_t i = 0; i < f.series.size(); ++i) {
    const Series& s = f.series[i];
    const Color c = s.color ? *s.color : palette(i);
    const size_t n = std::min(s.x.size(), s.y.size());
    std::vector<Point> run;
    for (size_t k = 0; k <= n; ++k) {
      const bool ok = k < n && std::isfinite(s.x[k]) && std::isfinite(s.y[k]);
      if (ok) run.push_back({px(s.x[k]), py(s.y[k])});
      if (!ok || k == n) {
        if (s.style != Style::kScatter) cv.polyline(run, c, s.line_width_px, s.dashed);
        if (s.style != Style::kLine)
          for (const auto& p : run) cv.disc(p.x, p.y, s.marker_radius_px, c);
        run.clear();
      }
    }
  }
  cv.end_clip();

  // Frame, ticks and their labels, titles.
  cv.stroke_rect(left, top, pw, ph, kInk, 1.0);
  for (const auto& t : xt) {
    cv.polyline({{px(t.value), top + ph}, {px(t.value), top + ph + 5}}, kInk, 1.0, false);
    cv.text(px(t.value), top + ph + 9 + kTickFont_px * 0.8, t.label, kTickFont_px, Anchor::kMiddle, false, false,
            kInk);
  }
  for (const auto& t : yt) {
    cv.polyline({{left - 5, py(t.value)}, {left, py(t.value)}}, kInk, 1.0, false);
    cv.text(left - 9, py(t.value) + kCentreToBaseline_em * kTickFont_px, t.label, kTickFont_px, Anchor::kEnd, false,
            false, kInk);
  }
  if (!f.title.empty())
    cv.text(left + pw / 2, 14 + kTitleFont_px * 0.8, f.title, kTitleFont_px, Anchor::kMiddle, true, false, kInk);
  if (!f.x_label.empty())
    cv.text(left + pw / 2, top + ph + 9 + kTickFont_px + 8 + kAxisFont_px * 0.8, f.x_label, kAxisFont_px,
            Anchor::kMiddle, false, false, kInk);
  if (!f.y_label.empty())
    cv.text(10 + kAxisFont_px * 0.8, top + ph / 2, f.y_label, kAxisFont_px, Anchor::kMiddle, false, true, kInk);

  // Legend: a column right of the data area, level with its top.
  const double lx = left + pw + kLegendGap_px, row = kLegendFont_px + 8;
  for (size_t k = 0; k < legend.size(); ++k) {
    const LegendEntry& e = legend[k];
    const double cy = top + 4 + (k + 0.5) * row;
    if (!e.series) {
      cv.fill_rect(lx, cy - 5, kSwatch_px, 10, e.color, e.opacity);
    } else {
      if (e.series->style != Style::kScatter)
        cv.polyline({{lx, cy}, {lx + kSwatch_px, cy}}, e.color, e.series->line_width_px, e.series->dashed);
      if (e.series->style != Style::kLine)
        cv.disc(lx + kSwatch_px / 2, cy, std::max(2.5, e.series->marker_radius_px), e.color);
    }
    cv.text(lx + kSwatch_px + 8, cy + kCentreToBaseline_em * kLegendFont_px, e.label, kLegendFont_px, Anchor::kStart,
            false, false, kInk);
  }
}

/// Where the panels of a grid go: each column as wide as its widest figure, each row as high as its
/// highest (a short panel under a tall one leaves no blank band).
struct GridLayout {
  std::vector<long long> column_x, row_y;  ///< left and top edges, then the total width / height
  long long width() const { return column_x.back(); }
  long long height() const { return row_y.back(); }
};

GridLayout grid_layout(const std::vector<Figure>& figures, int columns) {
  const size_t cols = static_cast<size_t>(columns), rows = (figures.size() + cols - 1) / cols;
  std::vector<long long> col_w(cols, 0), row_h(rows, 0);
  for (size_t i = 0; i < figures.size(); ++i) {
    col_w[i % cols] = std::max<long long>(col_w[i % cols], figures[i].width_px);
    row_h[i / cols] = std::max<long long>(row_h[i / cols], figures[i].height_px);
  }
  GridLayout g;
  g.column_x = {0};
  for (long long w : col_w) g.column_x.push_back(g.column_x.back() + w);
  g.row_y = {0};
  for (long long h : row_h) g.row_y.push_back(g.row_y.back() + h);
  return g;
}

void draw_grid(Canvas& cv, const std::vector<Figure>& figures, int columns, const GridLayout& g) {
  for (size_t i = 0; i < figures.size(); ++i) {
    cv.begin_group(static_cast<double>(g.column_x[i % columns]), static_cast<double>(g.row_y[i / columns]));
    draw_figure(cv, figures[i]);
    cv.end_group();
  }
}

std::string lower_extension(const std::string& path) {
  const auto slash = path.find_last_of('/');
  const auto dot = path.find_last_of('.');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
  std::string ext = path.substr(dot);
  for (char& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return ext;
}

using Surface = std::unique_ptr<cairo_surface_t, decltype(&cairo_surface_destroy)>;

/// The figures drawn on `surface` over a white page; false with `error` when cairo could not draw.
bool draw_on(cairo_surface_t* surface, const std::vector<Figure>& figures, int columns, const GridLayout& g,
             const std::string& path, std::string& error) {
  std::unique_ptr<cairo_t, decltype(&cairo_destroy)> cr(cairo_create(surface), &cairo_destroy);
  use_unhinted_metrics(cr.get());
  cairo_set_source_rgb(cr.get(), 1, 1, 1);
  cairo_paint(cr.get());
  Canvas cv(cr.get());
  draw_grid(cv, figures, columns, g);
  if (cairo_status(cr.get()) == CAIRO_STATUS_SUCCESS) return true;
  error = "cannot draw " + path + ": " + cairo_status_to_string(cairo_status(cr.get()));
  return false;
}

bool write_png(const std::vector<Figure>& figures, int columns, const GridLayout& g, const std::string& path,
               std::string& error) {
  const int w = static_cast<int>(g.width()), h = static_cast<int>(g.height());
  Surface surface(cairo_image_surface_create(CAIRO_FORMAT_RGB24, w, h), &cairo_surface_destroy);
  if (!draw_on(surface.get(), figures, columns, g, path, error)) return false;
  cairo_surface_flush(surface.get());
  const cairo_status_t st = cairo_surface_write_to_png(surface.get(), path.c_str());
  if (st != CAIRO_STATUS_SUCCESS) {
    error = "cannot write " + path + ": " + cairo_status_to_string(st);
    return false;
  }
  return true;
}

bool write_svg(const std::vector<Figure>& figures, int columns, const GridLayout& g, const std::string& path,
               std::string& error) {
  Surface surface(cairo_svg_surface_create(path.c_str(), g.width(), g.height()), &cairo_surface_destroy);
  if (cairo_surface_status(surface.get()) != CAIRO_STATUS_SUCCESS) {
    error = "cannot write " + path + ": " + cairo_status_to_string(cairo_surface_status(surface.get()));
    return false;
  }
  cairo_svg_surface_set_document_unit(surface.get(), CAIRO_SVG_UNIT_PX);
  if (!draw_on(surface.get(), figures, columns, g, path, error)) return false;
  // The file is written as the surface finishes: a full disk shows here.
  cairo_surface_finish(surface.get());
  if (cairo_surface_status(surface.get()) != CAIRO_STATUS_SUCCESS) {
    error = "writing " + path + " failed: " + cairo_status_to_string(cairo_surface_status(surface.get()));
    return false;
  }
  return true;
}

}  // namespace

Color palette(size_t i) {
  static const Color kColors[] = {{0, 114, 178}, {213, 94, 0}, {0, 158, 115}, {204, 121, 167},
                                  {230, 159, 0}, {86, 180, 233}, {0, 0, 0}, {240, 228, 66}};
  return kColors[i % 8];
}

Series& Figure::add_line(const std::string& label, std::vector<double> x, std::vector<double> y) {
  Series s;
  s.label = label;
  s.x = std::move(x);
  s.y = std::move(y);
  s.style = Style::kLine;
  series.push_back(std::move(s));
  return series.back();
}

Series& Figure::add_scatter(const std::string& label, std::vector<double> x, std::vector<double> y) {
  Series& s = add_line(label, std::move(x), std::move(y));
  s.style = Style::kScatter;
  return s;
}

Band& Figure::add_band(const std::string& label, std::vector<double> x, std::vector<double> lo,
                       std::vector<double> hi) {
  Band b;
  b.label = label;
  b.x = std::move(x);
  b.lo = std::move(lo);
  b.hi = std::move(hi);
  bands.push_back(std::move(b));
  return bands.back();
}

std::vector<Tick> nice_ticks(double lo, double hi, int target) {
  std::vector<Tick> out;
  if (!(hi > lo) || !std::isfinite(lo) || !std::isfinite(hi) || !std::isfinite(hi - lo) || target < 1) return out;
  const double raw = (hi - lo) / target;
  // step = mantissa x 10^exponent, kept as integers so the labels can be printed exactly.
  int exponent = static_cast<int>(std::floor(std::log10(raw)));
  auto pow10 = [](int k) { return k >= 0 ? std::pow(10.0, k) : 1.0 / std::pow(10.0, -k); };
  auto step_of = [&](int m, int k) { return k >= 0 ? m * pow10(k) : m / pow10(-k); };
  int mantissa = 1;
  // log10 may land one decade off near powers of ten; start a decade low and take the first that fits.
  exponent -= 1;
  for (bool found = false; !found;) {
    for (int m : {1, 2, 5}) {
      if (step_of(m, exponent) >= raw * (1 - 1e-12)) {
        mantissa = m;
        found = true;
        break;
      }
    }
    if (!found) ++exponent;
  }
  const double step = step_of(mantissa, exponent);
  const double first = std::ceil(lo / step - 1e-9), last = std::floor(hi / step + 1e-9);
  if (std::max(std::abs(first), std::abs(last)) > 1e15) return out;
  const int decimals = std::max(0, -exponent);
  for (double n = first; n <= last; n += 1) {
    // The tick is (n * mantissa) x 10^exponent: print that integer and place the decimal point.
    const long long units = static_cast<long long>(n) * mantissa;
    const unsigned long long mag = static_cast<unsigned long long>(units < 0 ? -units : units);
    std::string digits = std::to_string(mag);
    if (exponent > 0 && mag != 0) digits.append(static_cast<size_t>(exponent), '0');
    if (decimals > 0) {
      const size_t d = static_cast<size_t>(decimals);
      if (digits.size() <= d) digits = std::string(d + 1 - digits.size(), '0') + digits;
      digits = digits.substr(0, digits.size() - d) + "." + digits.substr(digits.size() - d);
    }
    Tick t;
    const double u = static_cast<double>(units);
    t.value = exponent >= 0 ? u * pow10(exponent) : u / pow10(-exponent);
    t.label = (units < 0 ? "-" : "") + digits;
    out.push_back(std::move(t));
  }
  return out;
}

double text_width_px(const std::string& text, double size_px) { return measure(text, size_px); }

bool save(const Figure& figure, const std::string& path, std::string& error) {
  return save_grid({figure}, 1, path, error);
}

bool save_grid(const std::vector<Figure>& figures, int columns, const std::string& path, std::string& error) {
  if (figures.empty()) {
    error = "cannot write " + path + ": no figure to draw";
    return false;
  }
  columns = std::clamp(columns, 1, static_cast<int>(figures.size()));
  for (const auto& f : figures)
    if (f.width_px <= 0 || f.height_px <= 0) {
      error = "cannot write " + path + ": a figure of " + std::to_string(f.width_px) + " x " +
              std::to_string(f.height_px) + " px, expected both sizes positive";
      return false;
    }
  const GridLayout g = grid_layout(figures, columns);
  // cairo's image surfaces stop at 32767 pixels a side; the SVG is held to the same.
  if (g.width() > 32767 || g.height() > 32767) {
    error = "cannot write " + path + ": the plot would be " + std::to_string(g.width()) + " x " +
            std::to_string(g.height()) + " px, expected at most 32767 a side";
    return false;
  }
  const std::string ext = lower_extension(path);
  if (ext == ".png")
    return write_png(figures, columns, g, path, error);
  if (ext == ".svg")
    return write_svg(figures, columns, g, path, error);
  error = "cannot write " + path + ": unknown plot format '" + (ext.empty() ? std::string("(no extension)") : ext) +
          "', expected a file name ending in .png or .svg";
  return false;
}

}  // namespace rhpos::plot
