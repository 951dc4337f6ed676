#include "eval/plot.h"

#include <png.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>

namespace cairn::eval {
namespace {

// 5x7 glyphs for ASCII 32..126 (HD44780-style): 7 rows top to bottom, bit 4
// = leftmost column. Small enough to read and fix by eye.
constexpr std::array<std::array<std::uint8_t, 7>, 95> kFont = {{
    {0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00},  // ' '
    {0x04, 0x04, 0x04, 0x04, 0x00, 0x00, 0x04},  // !
    {0x0A, 0x0A, 0x0A, 0x00, 0x00, 0x00, 0x00},  // "
    {0x0A, 0x0A, 0x1F, 0x0A, 0x1F, 0x0A, 0x0A},  // #
    {0x04, 0x0F, 0x14, 0x0E, 0x05, 0x1E, 0x04},  // $
    {0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03},  // %
    {0x0C, 0x12, 0x14, 0x08, 0x15, 0x12, 0x0D},  // &
    {0x0C, 0x04, 0x08, 0x00, 0x00, 0x00, 0x00},  // '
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
    {0x0E, 0x11, 0x11, 0x11, 0x1F, 0x11, 0x11},  // A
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
    {0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04},  // Y
    {0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F},  // Z
    {0x0E, 0x08, 0x08, 0x08, 0x08, 0x08, 0x0E},  // [
    {0x00, 0x10, 0x08, 0x04, 0x02, 0x01, 0x00},  // backslash
    {0x0E, 0x02, 0x02, 0x02, 0x02, 0x02, 0x0E},  // ]
    {0x04, 0x0A, 0x11, 0x00, 0x00, 0x00, 0x00},  // ^
    {0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x1F},  // _
    {0x08, 0x04, 0x02, 0x00, 0x00, 0x00, 0x00},  // `
    {0x00, 0x00, 0x0E, 0x01, 0x0F, 0x11, 0x0F},  // a
    {0x10, 0x10, 0x16, 0x19, 0x11, 0x11, 0x1E},  // b
    {0x00, 0x00, 0x0E, 0x10, 0x10, 0x11, 0x0E},  // c
    {0x01, 0x01, 0x0D, 0x13, 0x11, 0x11, 0x0F},  // d
    {0x00, 0x00, 0x0E, 0x11, 0x1F, 0x10, 0x0E},  // e
    {0x06, 0x09, 0x08, 0x1C, 0x08, 0x08, 0x08},  // f
    {0x00, 0x00, 0x0F, 0x11, 0x0F, 0x01, 0x0E},  // g (x-height, unlike 9)
    {0x10, 0x10, 0x16, 0x19, 0x11, 0x11, 0x11},  // h
    {0x04, 0x00, 0x0C, 0x04, 0x04, 0x04, 0x0E},  // i
    {0x02, 0x00, 0x06, 0x02, 0x02, 0x12, 0x0C},  // j
    {0x10, 0x10, 0x12, 0x14, 0x18, 0x14, 0x12},  // k
    {0x0C, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E},  // l
    {0x00, 0x00, 0x1A, 0x15, 0x15, 0x11, 0x11},  // m
    {0x00, 0x00, 0x16, 0x19, 0x11, 0x11, 0x11},  // n
    {0x00, 0x00, 0x0E, 0x11, 0x11, 0x11, 0x0E},  // o
    {0x00, 0x00, 0x1E, 0x11, 0x1E, 0x10, 0x10},  // p
    {0x00, 0x00, 0x0D, 0x13, 0x0F, 0x01, 0x01},  // q
    {0x00, 0x00, 0x16, 0x19, 0x10, 0x10, 0x10},  // r
    {0x00, 0x00, 0x0E, 0x10, 0x0E, 0x01, 0x1E},  // s
    {0x08, 0x08, 0x1C, 0x08, 0x08, 0x09, 0x06},  // t
    {0x00, 0x00, 0x11, 0x11, 0x11, 0x13, 0x0D},  // u
    {0x00, 0x00, 0x11, 0x11, 0x11, 0x0A, 0x04},  // v
    {0x00, 0x00, 0x11, 0x11, 0x15, 0x15, 0x0A},  // w
    {0x00, 0x00, 0x11, 0x0A, 0x04, 0x0A, 0x11},  // x
    {0x00, 0x00, 0x11, 0x11, 0x0F, 0x01, 0x0E},  // y
    {0x00, 0x00, 0x1F, 0x02, 0x04, 0x08, 0x1F},  // z
    {0x02, 0x04, 0x04, 0x08, 0x04, 0x04, 0x02},  // {
    {0x04, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04},  // |
    {0x08, 0x04, 0x04, 0x02, 0x04, 0x04, 0x08},  // }
    {0x00, 0x00, 0x08, 0x15, 0x02, 0x00, 0x00},  // ~
}};

constexpr Rgb kWhite{255, 255, 255};
constexpr Rgb kBlack{0, 0, 0};
constexpr Rgb kGrid{225, 225, 225};
constexpr Rgb kLegendBorder{160, 160, 160};
constexpr int kTextScale = 2;  // 10x14 px glyphs: legible at report sizes
constexpr int kTitleScale = 3;
constexpr int kTickLength = 5;

const std::array<std::uint8_t, 7>& Glyph(char c) {
  const int i = static_cast<unsigned char>(c) - 32;
  return kFont[(i >= 0 && i < 95) ? i : '?' - 32];
}

int TextWidth(const std::string& s, int scale) {
  return s.empty() ? 0 : (6 * static_cast<int>(s.size()) - 1) * scale;
}
int TextHeight(int scale) { return 7 * scale; }

class Canvas {
 public:
  Canvas(int width, int height) : w_(width), h_(height), px_(static_cast<std::size_t>(width) * height * 3, 255) {
    ResetClip();
  }
  int width() const { return w_; }
  int height() const { return h_; }
  const std::vector<std::uint8_t>& pixels() const { return px_; }

  void SetClip(int x0, int y0, int x1, int y1) {
    cx0_ = std::max(x0, 0);
    cy0_ = std::max(y0, 0);
    cx1_ = std::min(x1, w_ - 1);
    cy1_ = std::min(y1, h_ - 1);
  }
  void ResetClip() { SetClip(0, 0, w_ - 1, h_ - 1); }

  void Set(int x, int y, Rgb c) {
    if (x < cx0_ || x > cx1_ || y < cy0_ || y > cy1_) return;
    std::uint8_t* p = &px_[(static_cast<std::size_t>(y) * w_ + x) * 3];
    p[0] = c.r;
    p[1] = c.g;
    p[2] = c.b;
  }

  void FillRect(int x0, int y0, int x1, int y1, Rgb c) {
    for (int y = std::max(y0, cy0_); y <= std::min(y1, cy1_); ++y)
      for (int x = std::max(x0, cx0_); x <= std::min(x1, cx1_); ++x) Set(x, y, c);
  }

  void StrokeRect(int x0, int y0, int x1, int y1, Rgb c) {
    FillRect(x0, y0, x1, y0, c);
    FillRect(x0, y1, x1, y1, c);
    FillRect(x0, y0, x0, y1, c);
    FillRect(x1, y0, x1, y1, c);
  }

  void Disc(int cx, int cy, int r, Rgb c) {
    for (int dy = -r; dy <= r; ++dy)
      for (int dx = -r; dx <= r; ++dx)
        if (dx * dx + dy * dy <= r * r + r) Set(cx + dx, cy + dy, c);
  }

  // Bresenham with a square brush; callers clip the segment first so that
  // the loop length stays bounded by the canvas.
  void Line(int x0, int y0, int x1, int y1, Rgb c, int width) {
    const int lo = -(width - 1) / 2, hi = width / 2;
    const int dx = std::abs(x1 - x0), dy = -std::abs(y1 - y0);
    const int sx = x0 < x1 ? 1 : -1, sy = y0 < y1 ? 1 : -1;
    int err = dx + dy;
    while (true) {
      FillRect(x0 + lo, y0 + lo, x0 + hi, y0 + hi, c);
      if (x0 == x1 && y0 == y1) break;
      const int e2 = 2 * err;
      if (e2 >= dy) {
        err += dy;
        x0 += sx;
      }
      if (e2 <= dx) {
        err += dx;
        y0 += sy;
      }
    }
  }

  // (x, y) is the top-left corner of the text.
  void Text(int x, int y, const std::string& s, int scale, Rgb c) {
    for (std::size_t i = 0; i < s.size(); ++i) {
      const auto& g = Glyph(s[i]);
      const int gx = x + static_cast<int>(i) * 6 * scale;
      for (int row = 0; row < 7; ++row)
        for (int col = 0; col < 5; ++col)
          if (g[row] & (0x10 >> col))
            FillRect(gx + col * scale, y + row * scale, gx + (col + 1) * scale - 1, y + (row + 1) * scale - 1, c);
    }
  }

  // Rotated 90 degrees counter-clockwise, read bottom to top (y-axis labels);
  // (x, y) is the bottom-left corner of the rotated text's bounding box.
  void TextUp(int x, int y, const std::string& s, int scale, Rgb c) {
    for (std::size_t i = 0; i < s.size(); ++i) {
      const auto& g = Glyph(s[i]);
      const int along = static_cast<int>(i) * 6 * scale;
      for (int row = 0; row < 7; ++row)
        for (int col = 0; col < 5; ++col)
          if (g[row] & (0x10 >> col)) {
            const int px = x + row * scale;
            const int py = y - along - (col + 1) * scale + 1;
            FillRect(px, py, px + scale - 1, py + scale - 1, c);
          }
    }
  }

 private:
  int w_, h_;
  std::vector<std::uint8_t> px_;
  int cx0_ = 0, cy0_ = 0, cx1_ = 0, cy1_ = 0;
};

struct PngError {
  char message[256] = {0};
};

void OnPngError(png_structp png, png_const_charp msg) {
  auto* err = static_cast<PngError*>(png_get_error_ptr(png));
  std::snprintf(err->message, sizeof(err->message), "%s", msg);
  png_longjmp(png, 1);
}
void OnPngWarning(png_structp, png_const_charp) {}

// Only trivially destructible objects live between setjmp and the libpng
// calls, so the longjmp on error skips no destructor.
Status WritePng(const Canvas& canvas, const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) return MakeError("cannot open " + path + " for writing: " + std::strerror(errno));
  std::vector<png_bytep> rows(canvas.height());
  auto* data = const_cast<std::uint8_t*>(canvas.pixels().data());  // libpng's row type is non-const
  for (int y = 0; y < canvas.height(); ++y) rows[y] = data + static_cast<std::size_t>(y) * canvas.width() * 3;

  PngError err;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &err, OnPngError, OnPngWarning);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!png || !info) {
    png_destroy_write_struct(&png, &info);
    std::fclose(f);
    return MakeError("libpng: out of memory writing " + path);
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    std::fclose(f);
    return MakeError("libpng failed writing " + path + ": " + err.message);
  }
  png_init_io(png, f);
  png_set_IHDR(png, info, canvas.width(), canvas.height(), 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  png_write_image(png, rows.data());
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  if (std::fclose(f) != 0) return MakeError("error closing " + path + ": " + std::strerror(errno));
  return Status::Ok();
}

Status CheckSize(int w, int h) {
  if (w < 64 || h < 64 || w > 8192 || h > 8192)
    return MakeError("plot size must be in [64, 8192] pixels per side, got " + std::to_string(w) + "x" +
                     std::to_string(h));
  return Status::Ok();
}

// Step of 1, 2 or 5 times a power of ten giving about `target` intervals.
double NiceStep(double span, int target) {
  const double raw = span / std::max(target, 1);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double norm = raw / mag;
  return (norm < 1.5 ? 1.0 : norm < 3.0 ? 2.0 : norm < 7.0 ? 5.0 : 10.0) * mag;
}

std::vector<double> Ticks(double lo, double hi, double step) {
  std::vector<double> ticks;
  const double first = std::ceil(lo / step - 1e-9) * step;
  for (int i = 0; i < 200; ++i) {
    const double v = first + i * step;
    if (v > hi + step * 1e-9) break;
    ticks.push_back(v);
  }
  return ticks;
}

std::string FormatTick(double v, double step) {
  const int decimals = std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9)));
  if (std::abs(v) < step * 1e-6) v = 0.0;  // no "-0.0"
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", decimals, v);
  return buf;
}

AxisRange PaddedRange(double lo, double hi) {
  if (!(lo <= hi)) return {0.0, 1.0};  // no finite data
  if (lo == hi) {
    const double pad = std::max(std::abs(lo) * 0.05, 0.5);
    return {lo - pad, hi + pad};
  }
  const double pad = (hi - lo) * 0.05;
  return {lo - pad, hi + pad};
}

// Pixel rectangle of the data area and the mapping into it.
struct Frame {
  int x0, y0, x1, y1;  // inclusive pixel bounds
  AxisRange xr, yr;
  double X(double v) const { return x0 + (v - xr.min) / (xr.max - xr.min) * (x1 - x0); }
  double Y(double v) const { return y1 - (v - yr.min) / (yr.max - yr.min) * (y1 - y0); }
};

struct Margins {
  int left, top, right, bottom;
};

Margins ComputeMargins(const std::string& title, const std::string& x_label, const std::string& y_label,
                       const std::vector<std::string>& y_tick_labels, const std::vector<std::string>& x_tick_labels) {
  int widest = 0;
  for (const auto& s : y_tick_labels) widest = std::max(widest, TextWidth(s, kTextScale));
  const int last_x = x_tick_labels.empty() ? 0 : TextWidth(x_tick_labels.back(), kTextScale) / 2;
  Margins m;
  m.top = 14 + (title.empty() ? 0 : TextHeight(kTitleScale) + 12);
  m.bottom = kTickLength + 6 + TextHeight(kTextScale) + (x_label.empty() ? 0 : 10 + TextHeight(kTextScale)) + 12;
  m.left = 12 + (y_label.empty() ? 0 : TextHeight(kTextScale) + 10) + widest + 6 + kTickLength;
  m.right = std::max(20, last_x + 8);
  return m;
}

// Axes, grid, tick labels, title and axis labels around `frame`.
void DrawAxes(Canvas& c, const Frame& f, double xstep, double ystep, const std::string& title,
              const std::string& x_label, const std::string& y_label) {
  const auto xt = Ticks(f.xr.min, f.xr.max, xstep);
  const auto yt = Ticks(f.yr.min, f.yr.max, ystep);
  for (double v : xt) {
    const int x = static_cast<int>(std::lround(f.X(v)));
    c.FillRect(x, f.y0, x, f.y1, kGrid);
    c.FillRect(x, f.y1 + 1, x, f.y1 + kTickLength, kBlack);
    const std::string s = FormatTick(v, xstep);
    c.Text(x - TextWidth(s, kTextScale) / 2, f.y1 + kTickLength + 6, s, kTextScale, kBlack);
  }
  int widest = 0;
  for (double v : yt) {
    const int y = static_cast<int>(std::lround(f.Y(v)));
    c.FillRect(f.x0, y, f.x1, y, kGrid);
    c.FillRect(f.x0 - kTickLength, y, f.x0 - 1, y, kBlack);
    const std::string s = FormatTick(v, ystep);
    widest = std::max(widest, TextWidth(s, kTextScale));
    c.Text(f.x0 - kTickLength - 6 - TextWidth(s, kTextScale), y - TextHeight(kTextScale) / 2, s, kTextScale, kBlack);
  }
  c.StrokeRect(f.x0 - 1, f.y0 - 1, f.x1 + 1, f.y1 + 1, kBlack);

  const int cx = (f.x0 + f.x1) / 2, cy = (f.y0 + f.y1) / 2;
  if (!title.empty()) {
    // Long titles fall back to the smaller scale rather than being cut.
    const int scale = TextWidth(title, kTitleScale) <= c.width() - 20 ? kTitleScale : kTextScale;
    c.Text(std::max(4, c.width() / 2 - TextWidth(title, scale) / 2), 14, title, scale, kBlack);
  }
  if (!x_label.empty())
    c.Text(cx - TextWidth(x_label, kTextScale) / 2, f.y1 + kTickLength + 6 + TextHeight(kTextScale) + 10, x_label,
           kTextScale, kBlack);
  if (!y_label.empty())
    c.TextUp(12, cy + TextWidth(y_label, kTextScale) / 2, y_label, kTextScale, kBlack);
}

struct LegendEntry {
  std::string text;
  Rgb color;
  bool disc;  // a dot (map) rather than a line sample (curves)
};

void DrawLegend(Canvas& c, const Frame& f, const std::vector<LegendEntry>& entries, LegendCorner corner) {
  if (entries.empty() || corner == LegendCorner::kNone) return;
  constexpr int kPad = 8, kSample = 28, kGap = 8;
  const int row_h = TextHeight(kTextScale) + 8;
  int text_w = 0;
  for (const auto& e : entries) text_w = std::max(text_w, TextWidth(e.text, kTextScale));
  const int w = kPad + kSample + kGap + text_w + kPad;
  const int h = kPad + static_cast<int>(entries.size()) * row_h - 8 + kPad;
  const bool right = corner == LegendCorner::kTopRight || corner == LegendCorner::kBottomRight;
  const bool top = corner == LegendCorner::kTopRight || corner == LegendCorner::kTopLeft;
  const int x0 = right ? f.x1 - 10 - w : f.x0 + 10;
  const int y0 = top ? f.y0 + 10 : f.y1 - 10 - h;
  c.FillRect(x0, y0, x0 + w, y0 + h, kWhite);
  c.StrokeRect(x0, y0, x0 + w, y0 + h, kLegendBorder);
  for (std::size_t i = 0; i < entries.size(); ++i) {
    const int ty = y0 + kPad + static_cast<int>(i) * row_h;
    const int my = ty + TextHeight(kTextScale) / 2;
    if (entries[i].disc)
      c.Disc(x0 + kPad + kSample / 2, my, 4, entries[i].color);
    else
      c.Line(x0 + kPad, my, x0 + kPad + kSample, my, entries[i].color, 3);
    c.Text(x0 + kPad + kSample + kGap, ty, entries[i].text, kTextScale, kBlack);
  }
}

// Liang-Barsky clip of a segment to [x0, x1] x [y0, y1]; false when outside.
bool ClipSegment(double& ax, double& ay, double& bx, double& by, double x0, double y0, double x1, double y1) {
  double t0 = 0.0, t1 = 1.0;
  const double dx = bx - ax, dy = by - ay;
  const double p[4] = {-dx, dx, -dy, dy};
  const double q[4] = {ax - x0, x1 - ax, ay - y0, y1 - ay};
  for (int i = 0; i < 4; ++i) {
    if (p[i] == 0.0) {
      if (q[i] < 0.0) return false;
      continue;
    }
    const double t = q[i] / p[i];
    if (p[i] < 0.0) {
      if (t > t1) return false;
      t0 = std::max(t0, t);
    } else {
      if (t < t0) return false;
      t1 = std::min(t1, t);
    }
  }
  const double nax = ax + t0 * dx, nay = ay + t0 * dy;
  bx = ax + t1 * dx;
  by = ay + t1 * dy;
  ax = nax;
  ay = nay;
  return true;
}

std::vector<std::string> TickLabels(const AxisRange& r, double step) {
  std::vector<std::string> out;
  for (double v : Ticks(r.min, r.max, step)) out.push_back(FormatTick(v, step));
  return out;
}

}  // namespace

Rgb SeriesColor(std::size_t index) {
  static constexpr std::array<Rgb, 10> kTab10 = {{{31, 119, 180},
                                                   {255, 127, 14},
                                                   {44, 160, 44},
                                                   {214, 39, 40},
                                                   {148, 103, 189},
                                                   {140, 86, 75},
                                                   {227, 119, 194},
                                                   {127, 127, 127},
                                                   {188, 189, 34},
                                                   {23, 190, 207}}};
  return kTab10[index % kTab10.size()];
}

Status WriteLinePlot(const std::vector<Series>& series, const LinePlotConfig& config, const std::string& path) {
  if (Status s = CheckSize(config.width, config.height); !s.ok()) return s;
  double xmin = std::numeric_limits<double>::infinity(), xmax = -xmin;
  double ymin = xmin, ymax = -xmin;
  for (const auto& s : series) {
    if (s.x.size() != s.y.size())
      return MakeError("series '" + s.name + "' has " + std::to_string(s.x.size()) + " x values but " +
                       std::to_string(s.y.size()) + " y values");
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      xmin = std::min(xmin, s.x[i]);
      xmax = std::max(xmax, s.x[i]);
      ymin = std::min(ymin, s.y[i]);
      ymax = std::max(ymax, s.y[i]);
    }
  }
  Frame f{};
  f.xr = config.x_range.value_or(PaddedRange(xmin, xmax));
  f.yr = config.y_range.value_or(PaddedRange(ymin, ymax));
  if (!(f.xr.max > f.xr.min) || !(f.yr.max > f.yr.min)) return MakeError("plot axis range must have max > min");

  const double xstep = NiceStep(f.xr.max - f.xr.min, std::max(2, config.width / 110));
  const double ystep = NiceStep(f.yr.max - f.yr.min, std::max(2, config.height / 80));
  const Margins m = ComputeMargins(config.title, config.x_label, config.y_label, TickLabels(f.yr, ystep),
                                   TickLabels(f.xr, xstep));
  f.x0 = m.left;
  f.y0 = m.top;
  f.x1 = config.width - 1 - m.right;
  f.y1 = config.height - 1 - m.bottom;
  if (f.x1 - f.x0 < 16 || f.y1 - f.y0 < 16) return MakeError("plot too small for its axes and labels");

  Canvas c(config.width, config.height);
  DrawAxes(c, f, xstep, ystep, config.title, config.x_label, config.y_label);

  // Lines may overshoot the frame by half their width; clip them to it.
  c.SetClip(f.x0, f.y0, f.x1, f.y1);
  const int lw = std::max(config.line_width, 1);
  for (const auto& s : series) {
    for (std::size_t i = 0; i + 1 < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i]) || !std::isfinite(s.x[i + 1]) ||
          !std::isfinite(s.y[i + 1]))
        continue;
      double ax = f.X(s.x[i]), ay = f.Y(s.y[i]), bx = f.X(s.x[i + 1]), by = f.Y(s.y[i + 1]);
      if (!ClipSegment(ax, ay, bx, by, f.x0 - 2.0, f.y0 - 2.0, f.x1 + 2.0, f.y1 + 2.0)) continue;
      c.Line(static_cast<int>(std::lround(ax)), static_cast<int>(std::lround(ay)), static_cast<int>(std::lround(bx)),
             static_cast<int>(std::lround(by)), s.color, lw);
    }
    // A single point draws nothing as a line: always mark it.
    if (config.markers || s.x.size() == 1) {
      for (std::size_t i = 0; i < s.x.size(); ++i) {
        if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
        const double px = f.X(s.x[i]), py = f.Y(s.y[i]);
        if (px < f.x0 - 10 || px > f.x1 + 10 || py < f.y0 - 10 || py > f.y1 + 10) continue;
        c.Disc(static_cast<int>(std::lround(px)), static_cast<int>(std::lround(py)), lw + 2, s.color);
      }
    }
  }
  c.ResetClip();

  std::vector<LegendEntry> legend;
  for (const auto& s : series)
    if (!s.name.empty()) legend.push_back({s.name, s.color, false});
  DrawLegend(c, f, legend, config.legend);
  return WritePng(c, path);
}

Status WriteRouteMap(const std::vector<MapPoint>& points, const MapPlotConfig& config, const std::string& path) {
  if (Status s = CheckSize(config.width, config.height); !s.ok()) return s;
  double xmin = std::numeric_limits<double>::infinity(), xmax = -xmin;
  double ymin = xmin, ymax = -xmin;
  std::array<std::size_t, 4> counts{};
  for (const auto& p : points) {
    if (!p.xy.allFinite()) continue;
    xmin = std::min(xmin, p.xy.x());
    xmax = std::max(xmax, p.xy.x());
    ymin = std::min(ymin, p.xy.y());
    ymax = std::max(ymax, p.xy.y());
    ++counts[static_cast<int>(p.category)];
  }
  AxisRange xr = PaddedRange(xmin, xmax), yr = PaddedRange(ymin, ymax);
  // One tick step for both axes, from the larger extent, keeps the grid square.
  const double span = std::max(xr.max - xr.min, yr.max - yr.min);
  const double step = NiceStep(span, std::max(2, std::min(config.width, config.height) / 110));

  // Margins are computed for the unexpanded ranges; expanding to equal scale
  // below only changes tick labels of similar width.
  const Margins m =
      ComputeMargins(config.title, config.x_label, config.y_label, TickLabels(yr, step), TickLabels(xr, step));
  Frame f{};
  f.x0 = m.left;
  f.y0 = m.top;
  f.x1 = config.width - 1 - m.right;
  f.y1 = config.height - 1 - m.bottom;
  if (f.x1 - f.x0 < 16 || f.y1 - f.y0 < 16) return MakeError("map too small for its axes and labels");

  // Equal scaling: metres per pixel fixed by the tighter axis; the other axis
  // grows about its centre to fill the frame.
  const double pw = f.x1 - f.x0, ph = f.y1 - f.y0;
  const double scale = std::min(pw / (xr.max - xr.min), ph / (yr.max - yr.min));  // pixels per metre
  const double cx = 0.5 * (xr.min + xr.max), cy = 0.5 * (yr.min + yr.max);
  f.xr = {cx - 0.5 * pw / scale, cx + 0.5 * pw / scale};
  f.yr = {cy - 0.5 * ph / scale, cy + 0.5 * ph / scale};

  Canvas c(config.width, config.height);
  DrawAxes(c, f, step, step, config.title, config.x_label, config.y_label);
  c.SetClip(f.x0, f.y0, f.x1, f.y1);
  const int r = std::max(config.point_radius, 1);
  constexpr std::array<PointCategory, 4> kOrder = {PointCategory::kDatabase, PointCategory::kRejected,
                                                   PointCategory::kWrong, PointCategory::kCorrect};
  auto color_of = [](PointCategory cat) {
    switch (cat) {
      case PointCategory::kCorrect: return kCorrectColor;
      case PointCategory::kWrong: return kWrongColor;
      case PointCategory::kRejected: return kRejectedColor;
      case PointCategory::kDatabase: break;
    }
    return kDatabaseColor;
  };
  for (PointCategory cat : kOrder) {
    const int radius = cat == PointCategory::kDatabase ? std::max(r - 1, 1) : r;
    for (const auto& p : points) {
      if (p.category != cat || !p.xy.allFinite()) continue;
      c.Disc(static_cast<int>(std::lround(f.X(p.xy.x()))), static_cast<int>(std::lround(f.Y(p.xy.y()))), radius,
             color_of(cat));
    }
  }
  c.ResetClip();

  std::vector<LegendEntry> legend;
  const std::array<std::pair<PointCategory, const char*>, 4> kNames = {{{PointCategory::kCorrect, "correct"},
                                                                        {PointCategory::kWrong, "wrong"},
                                                                        {PointCategory::kRejected, "rejected"},
                                                                        {PointCategory::kDatabase, "database"}}};
  for (const auto& [cat, name] : kNames) {
    const std::size_t n = counts[static_cast<int>(cat)];
    if (n > 0) legend.push_back({std::string(name) + " (" + std::to_string(n) + ")", color_of(cat), true});
  }
  DrawLegend(c, f, legend, config.legend);
  return WritePng(c, path);
}

Series PrecisionRecallSeries(const std::vector<PrPoint>& curve, std::string name, Rgb color) {
  Series s;
  s.name = std::move(name);
  s.color = color;
  for (const auto& p : curve) {
    s.x.push_back(p.recall);
    s.y.push_back(p.precision);
  }
  return s;
}

Series RecallAtNSeries(const RecallCurve& curve, std::string name, Rgb color) {
  Series s;
  s.name = std::move(name);
  s.color = color;
  for (std::size_t n = 0; n < curve.recall.size(); ++n) {
    s.x.push_back(static_cast<double>(n + 1));
    s.y.push_back(curve.recall[n]);
  }
  return s;
}

}  // namespace cairn::eval
