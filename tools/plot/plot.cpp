#include <algorithm>
#include <cmath>
#include <cstdio>

#include "tools/plot/plot.hpp"

namespace rhpos::plot {

namespace {
/// 5x7 glyphs of ASCII 32-95, one byte a row (bit 4 is the left column).
constexpr uint8_t kFont[64][7] = {
    {0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00},  // space
    {0x04, 0x04, 0x04, 0x04, 0x04, 0x00, 0x04},  // !
    {0x0A, 0x0A, 0x00, 0x00, 0x00, 0x00, 0x00},  // "
    {0x0A, 0x1F, 0x0A, 0x0A, 0x0A, 0x1F, 0x0A},  // #
    {0x04, 0x0F, 0x14, 0x0E, 0x05, 0x1E, 0x04},  // $
    {0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03},  // %
    {0x0C, 0x12, 0x14, 0x08, 0x15, 0x12, 0x0D},  // &
    {0x04, 0x04, 0x00, 0x00, 0x00, 0x00, 0x00},  // quote
    {0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02},  // (
    {0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08},  // )
    {0x00, 0x04, 0x15, 0x0E, 0x15, 0x04, 0x00},  // *
    {0x00, 0x04, 0x04, 0x1F, 0x04, 0x04, 0x00},  // +
    {0x00, 0x00, 0x00, 0x00, 0x0C, 0x04, 0x08},  // ,
    {0x00, 0x00, 0x00, 0x1F, 0x00, 0x00, 0x00},  // -
    {0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C},  // .
    {0x00, 0x01, 0x02, 0x04, 0x08, 0x10, 0x00},  // /
    {0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E},  // 0
    {0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E},  // 1
    {0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F},  // 2
    {0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E},  // 3
    {0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02},  // 4
    {0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E},  // 5
    {0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E},  // 6
    {0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08},  // 7
    {0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E},  // 8
    {0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C},  // 9
    {0x00, 0x0C, 0x0C, 0x00, 0x0C, 0x0C, 0x00},  // :
    {0x00, 0x0C, 0x0C, 0x00, 0x0C, 0x04, 0x08},  // ;
    {0x02, 0x04, 0x08, 0x10, 0x08, 0x04, 0x02},  // <
    {0x00, 0x00, 0x1F, 0x00, 0x1F, 0x00, 0x00},  // =
    {0x08, 0x04, 0x02, 0x01, 0x02, 0x04, 0x08},  // >
    {0x0E, 0x11, 0x01, 0x02, 0x04, 0x00, 0x04},  // ?
    {0x0E, 0x11, 0x01, 0x0D, 0x15, 0x15, 0x0E},  // @
    {0x0E, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11},  // A
    {0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E},  // B
    {0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E},  // C
    {0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C},  // D
    {0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F},  // E
    {0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10},  // F
    {0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F},  // G
    {0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11},  // H
    {0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E},  // I
    {0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C},  // J
    {0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11},  // K
    {0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F},  // L
    {0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11},  // M
    {0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11},  // N
    {0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E},  // O
    {0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10},  // P
    {0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D},  // Q
    {0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11},  // R
    {0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E},  // S
    {0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04},  // T
    {0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E},  // U
    {0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04},  // V
    {0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A},  // W
    {0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11},  // X
    {0x11, 0x11, 0x0A, 0x04, 0x04, 0x04, 0x04},  // Y
    {0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F},  // Z
    {0x0E, 0x08, 0x08, 0x08, 0x08, 0x08, 0x0E},  // [
    {0x00, 0x10, 0x08, 0x04, 0x02, 0x01, 0x00},  // backslash
    {0x0E, 0x02, 0x02, 0x02, 0x02, 0x02, 0x0E},  // ]
    {0x04, 0x0A, 0x11, 0x00, 0x00, 0x00, 0x00},  // ^
    {0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x1F},  // _
};
constexpr int kGlyphW = 5, kGlyphH = 7, kAdvance = 6;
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

Image::Image(int w, int h, Color fill) : width(std::max(0, w)), height(std::max(0, h)) {
  rgb.resize(static_cast<size_t>(width) * height * 3);
  for (size_t i = 0; i < rgb.size(); i += 3) {
    rgb[i] = fill.r;
    rgb[i + 1] = fill.g;
    rgb[i + 2] = fill.b;
  }
}

void Image::blend(int x, int y, Color c, double a) {
  if (x < 0 || y < 0 || x >= width || y >= height || a <= 0) return;
  a = std::min(a, 1.0);
  uint8_t* p = &rgb[(static_cast<size_t>(y) * width + x) * 3];
  p[0] = static_cast<uint8_t>(std::lround(p[0] + (c.r - p[0]) * a));
  p[1] = static_cast<uint8_t>(std::lround(p[1] + (c.g - p[1]) * a));
  p[2] = static_cast<uint8_t>(std::lround(p[2] + (c.b - p[2]) * a));
}

Color Image::at(int x, int y) const {
  const uint8_t* p = &rgb[(static_cast<size_t>(y) * width + x) * 3];
  return {p[0], p[1], p[2]};
}

void Image::paste(const Image& src, int x0, int y0) {
  for (int y = 0; y < src.height; ++y)
    for (int x = 0; x < src.width; ++x) blend(x0 + x, y0 + y, src.at(x, y), 1.0);
}

int text_width(const std::string& text, int scale) {
  return text.empty() ? 0 : (static_cast<int>(text.size()) * kAdvance - 1) * scale;
}

int draw_text(Image& img, int x, int y, const std::string& text, Color color, int scale) {
  int cx = x;
  for (char ch : text) {
    int c = static_cast<unsigned char>(ch);
    if (c >= 'a' && c <= 'z') c -= 32;
    if (c < 32 || c > 95) c = '?';
    const bool small = ch >= 'a' && ch <= 'z';  // lower case: a smaller capital on the baseline
    for (int r = 0; r < kGlyphH; ++r)
      for (int col = 0; col < kGlyphW; ++col) {
        if (!(kFont[c - 32][r] & (0x10 >> col))) continue;
        if (small) {
          // rows 0-6 squeezed into rows 2-6: drop rows 1 and 4
          if (r == 1 || r == 4) continue;
          const int rr = r == 0 ? 2 : r < 4 ? r + 1 : r;
          for (int dy = 0; dy < scale; ++dy)
            for (int dx = 0; dx < scale; ++dx) img.blend(cx + col * scale + dx, y + rr * scale + dy, color, 1.0);
          continue;
        }
        for (int dy = 0; dy < scale; ++dy)
          for (int dx = 0; dx < scale; ++dx) img.blend(cx + col * scale + dx, y + r * scale + dy, color, 1.0);
      }
    cx += kAdvance * scale;
  }
  return cx - x;
}

std::vector<double> nice_ticks(double lo, double hi, int target) {
  std::vector<double> out;
  if (!(hi > lo) || !std::isfinite(lo) || !std::isfinite(hi) || target < 1) return out;
  const double raw = (hi - lo) / target;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 2.5, 5.0, 10.0}) {
    step = m * mag;
    if (step >= raw) break;
  }
  const double first = std::ceil(lo / step - 1e-9) * step;
  for (double v = first; v <= hi + step * 1e-9; v += step) out.push_back(std::abs(v) < step * 1e-9 ? 0.0 : v);
  return out;
}

namespace {

struct Clip {
  int x0, y0, x1, y1;
  bool inside(int x, int y) const { return x >= x0 && x <= x1 && y >= y0 && y <= y1; }
};

/// An anti-aliased thick segment: coverage from the pixel centre's distance to the segment.
void draw_segment(Image& img, const Clip& clip, double ax, double ay, double bx, double by, double width, Color c) {
  const double h = 0.5 * width + 1.0;
  const int x0 = std::max(clip.x0, static_cast<int>(std::floor(std::min(ax, bx) - h)));
  const int x1 = std::min(clip.x1, static_cast<int>(std::ceil(std::max(ax, bx) + h)));
  const int y0 = std::max(clip.y0, static_cast<int>(std::floor(std::min(ay, by) - h)));
  const int y1 = std::min(clip.y1, static_cast<int>(std::ceil(std::max(ay, by) + h)));
  const double dx = bx - ax, dy = by - ay, len2 = dx * dx + dy * dy;
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x) {
      const double px = x + 0.5 - ax, py = y + 0.5 - ay;
      const double t = len2 > 0 ? std::clamp((px * dx + py * dy) / len2, 0.0, 1.0) : 0.0;
      const double d = std::hypot(px - t * dx, py - t * dy);
      img.blend(x, y, c, std::clamp(0.5 * width + 0.5 - d, 0.0, 1.0));
    }
}

void draw_disc(Image& img, const Clip& clip, double cx, double cy, double r, Color c) {
  for (int y = static_cast<int>(std::floor(cy - r - 1)); y <= static_cast<int>(std::ceil(cy + r + 1)); ++y)
    for (int x = static_cast<int>(std::floor(cx - r - 1)); x <= static_cast<int>(std::ceil(cx + r + 1)); ++x) {
      if (!clip.inside(x, y)) continue;
      const double d = std::hypot(x + 0.5 - cx, y + 0.5 - cy);
      img.blend(x, y, c, std::clamp(r + 0.5 - d, 0.0, 1.0));
    }
}

void draw_polyline(Image& img, const Clip& clip, const std::vector<std::pair<double, double>>& pts, double width,
                   Color c, bool dashed) {
  constexpr double kOn = 9, kOff = 6;
  double phase = 0;
  for (size_t i = 1; i < pts.size(); ++i) {
    const auto [ax, ay] = pts[i - 1];
    const auto [bx, by] = pts[i];
    if (!std::isfinite(ax) || !std::isfinite(ay) || !std::isfinite(bx) || !std::isfinite(by)) continue;
    if (!dashed) {
      draw_segment(img, clip, ax, ay, bx, by, width, c);
      continue;
    }
    const double len = std::hypot(bx - ax, by - ay);
    double s = 0;
    while (s < len) {
      const double in_period = std::fmod(phase, kOn + kOff);
      const bool on = in_period < kOn;
      const double step = std::min(len - s, on ? kOn - in_period : kOn + kOff - in_period);
      if (on && len > 0)
        draw_segment(img, clip, ax + (bx - ax) * s / len, ay + (by - ay) * s / len, ax + (bx - ax) * (s + step) / len,
                     ay + (by - ay) * (s + step) / len, width, c);
      s += step;
      phase += step;
    }
  }
}

std::string tick_label(double v, double step) {
  const int decimals = step >= 1 ? 0 : std::min(6, static_cast<int>(std::ceil(-std::log10(step) - 1e-9)));
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  if (std::string(buf) == "-0" || std::string(buf).find_first_not_of("-0.") == std::string::npos) {
    std::snprintf(buf, sizeof buf, "%.*f", decimals, 0.0);
  }
  return buf;
}

std::pair<double, double> data_range(const Figure& f, bool x_axis) {
  double lo = INFINITY, hi = -INFINITY;
  for (const auto& s : f.series)
    for (double v : x_axis ? s.x : s.y)
      if (std::isfinite(v)) {
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
  if (!std::isfinite(lo)) return {0, 1};
  if (hi - lo < 1e-12) {
    const double pad = std::max(1e-3, std::abs(lo) * 0.1);
    return {lo - pad, hi + pad};
  }
  const double pad = 0.05 * (hi - lo);
  return {lo - pad, hi + pad};
}

}  // namespace

Image render(const Figure& f) {
  Image img(f.width_px, f.height_px);
  const Color ink{40, 40, 40}, grid{225, 225, 225};
  constexpr int kScale = 2;
  const int char_h = 7 * kScale;
  auto [xlo, xhi] = f.x_range ? *f.x_range : data_range(f, true);
  auto [ylo, yhi] = f.y_range ? *f.y_range : data_range(f, false);
  std::vector<double> yt = nice_ticks(ylo, yhi);
  const double ystep = yt.size() > 1 ? yt[1] - yt[0] : 1;
  int ytick_w = 0;
  for (double v : yt) ytick_w = std::max(ytick_w, text_width(tick_label(v, ystep), kScale));
  const int left = 12 + (f.y_label.empty() ? 0 : char_h + 10) + ytick_w + 8;
  const int top = f.title.empty() ? 14 : char_h + 22;
  const int bottom = char_h + 16 + (f.x_label.empty() ? 0 : char_h + 10);
  const int right = 18;
  const int pw = std::max(10, f.width_px - left - right), ph = std::max(10, f.height_px - top - bottom);
  if (f.equal_aspect) {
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
    yt = nice_ticks(ylo, yhi);
  }
  const std::vector<double> xt = nice_ticks(xlo, xhi);
  const double xstep = xt.size() > 1 ? xt[1] - xt[0] : 1;
  const double ystep2 = yt.size() > 1 ? yt[1] - yt[0] : 1;
  auto px = [&](double x) { return left + (x - xlo) / (xhi - xlo) * pw; };
  auto py = [&](double y) { return top + ph - (y - ylo) / (yhi - ylo) * ph; };
  const Clip all{0, 0, f.width_px - 1, f.height_px - 1};
  const Clip area{left, top, left + pw, top + ph};

  if (f.grid) {
    for (double v : xt) draw_segment(img, area, px(v), top, px(v), top + ph, 1.0, grid);
    for (double v : yt) draw_segment(img, area, left, py(v), left + pw, py(v), 1.0, grid);
  }
  for (size_t i = 0; i < f.series.size(); ++i) {
    const Series& s = f.series[i];
    const Color c = s.color ? *s.color : palette(i);
    const size_t n = std::min(s.x.size(), s.y.size());
    std::vector<std::pair<double, double>> pts(n);
    for (size_t k = 0; k < n; ++k) pts[k] = {px(s.x[k]), py(s.y[k])};
    if (s.style != Style::kScatter) draw_polyline(img, area, pts, s.line_width_px, c, s.dashed);
    if (s.style != Style::kLine)
      for (const auto& [x, y] : pts)
        if (std::isfinite(x) && std::isfinite(y)) draw_disc(img, area, x, y, s.marker_radius_px, c);
  }
  // Frame, ticks and their labels.
  draw_segment(img, all, left, top, left + pw, top, 1.0, ink);
  draw_segment(img, all, left, top + ph, left + pw, top + ph, 1.0, ink);
  draw_segment(img, all, left, top, left, top + ph, 1.0, ink);
  draw_segment(img, all, left + pw, top, left + pw, top + ph, 1.0, ink);
  for (double v : xt) {
    draw_segment(img, all, px(v), top + ph, px(v), top + ph + 5, 1.0, ink);
    const std::string t = tick_label(v, xstep);
    draw_text(img, static_cast<int>(px(v)) - text_width(t, kScale) / 2, top + ph + 9, t, ink, kScale);
  }
  for (double v : yt) {
    draw_segment(img, all, left - 5, py(v), left, py(v), 1.0, ink);
    const std::string t = tick_label(v, ystep2);
    draw_text(img, left - 8 - text_width(t, kScale), static_cast<int>(py(v)) - char_h / 2, t, ink, kScale);
  }
  if (!f.title.empty())
    draw_text(img, left + pw / 2 - text_width(f.title, kScale) / 2, 10, f.title, ink, kScale);
  if (!f.x_label.empty())
    draw_text(img, left + pw / 2 - text_width(f.x_label, kScale) / 2, top + ph + char_h + 18, f.x_label, ink, kScale);
  if (!f.y_label.empty()) {
    // Drawn horizontally into a strip, then turned a quarter counter-clockwise.
    Image strip(text_width(f.y_label, kScale) + 2, char_h + 2);
    draw_text(strip, 1, 1, f.y_label, ink, kScale);
    const int x0 = 12, y0 = top + ph / 2 + strip.width / 2;
    for (int y = 0; y < strip.height; ++y)
      for (int x = 0; x < strip.width; ++x) {
        const Color c = strip.at(x, y);
        if (c.r == 255 && c.g == 255 && c.b == 255) continue;
        img.blend(x0 + y, y0 - x, c, 1.0);
      }
  }
  // Legend, top right inside the plot.
  if (f.legend) {
    std::vector<size_t> listed;
    int w = 0;
    for (size_t i = 0; i < f.series.size(); ++i)
      if (!f.series[i].label.empty()) {
        listed.push_back(i);
        w = std::max(w, text_width(f.series[i].label, kScale));
      }
    if (!listed.empty()) {
      const int row = char_h + 8, bw = w + 50, bh = static_cast<int>(listed.size()) * row + 8;
      const int bx = left + pw - bw - 8, by = top + 8;
      for (int y = by; y < by + bh; ++y)
        for (int x = bx; x < bx + bw; ++x) img.blend(x, y, {255, 255, 255}, 0.85);
      draw_segment(img, all, bx, by, bx + bw, by, 1.0, ink);
      draw_segment(img, all, bx, by + bh, bx + bw, by + bh, 1.0, ink);
      draw_segment(img, all, bx, by, bx, by + bh, 1.0, ink);
      draw_segment(img, all, bx + bw, by, bx + bw, by + bh, 1.0, ink);
      for (size_t k = 0; k < listed.size(); ++k) {
        const Series& s = f.series[listed[k]];
        const Color c = s.color ? *s.color : palette(listed[k]);
        const double cy = by + 4 + k * row + row / 2.0;
        if (s.style != Style::kScatter)
          draw_polyline(img, all, {{bx + 8.0, cy}, {bx + 36.0, cy}}, s.line_width_px, c, s.dashed);
        if (s.style != Style::kLine) draw_disc(img, all, bx + 22.0, cy, s.marker_radius_px, c);
        draw_text(img, bx + 42, static_cast<int>(cy) - char_h / 2, s.label, ink, kScale);
      }
    }
  }
  return img;
}

Image render_grid(const std::vector<Figure>& figures, int columns) {
  if (figures.empty()) return {};
  columns = std::clamp(columns, 1, static_cast<int>(figures.size()));
  int cw = 0, ch = 0;
  for (const auto& f : figures) {
    cw = std::max(cw, f.width_px);
    ch = std::max(ch, f.height_px);
  }
  const int rows = (static_cast<int>(figures.size()) + columns - 1) / columns;
  Image out(cw * columns, ch * rows);
  for (size_t i = 0; i < figures.size(); ++i)
    out.paste(render(figures[i]), static_cast<int>(i % columns) * cw, static_cast<int>(i / columns) * ch);
  return out;
}

bool save_png(const Figure& figure, const std::string& path, std::string& error) {
  return write_png(render(figure), path, error);
}

bool save_png_grid(const std::vector<Figure>& figures, int columns, const std::string& path, std::string& error) {
  return write_png(render_grid(figures, columns), path, error);
}

}  // namespace rhpos::plot
