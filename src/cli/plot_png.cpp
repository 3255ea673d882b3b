// Tiny plot rasteriser (see plot_png.hpp).
#include "cli/plot_png.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>

#include "util/png_write.hpp"

namespace hm::cli::plot {
namespace {

// ---- 5x7 bitmap font (rows top to bottom, '#' = ink) --------------------------------
struct Glyph {
    char c;
    const char* rows[7];
};
const Glyph kFont[] = {
    {'0', {".###.", "#...#", "#..##", "#.#.#", "##..#", "#...#", ".###."}},
    {'1', {"..#..", ".##..", "..#..", "..#..", "..#..", "..#..", ".###."}},
    {'2', {".###.", "#...#", "....#", "...#.", "..#..", ".#...", "#####"}},
    {'3', {"#####", "...#.", "..#..", "...#.", "....#", "#...#", ".###."}},
    {'4', {"...#.", "..##.", ".#.#.", "#..#.", "#####", "...#.", "...#."}},
    {'5', {"#####", "#....", "####.", "....#", "....#", "#...#", ".###."}},
    {'6', {"..##.", ".#...", "#....", "####.", "#...#", "#...#", ".###."}},
    {'7', {"#####", "....#", "...#.", "..#..", ".#...", ".#...", ".#..."}},
    {'8', {".###.", "#...#", "#...#", ".###.", "#...#", "#...#", ".###."}},
    {'9', {".###.", "#...#", "#...#", ".####", "....#", "...#.", ".##.."}},
    {'A', {".###.", "#...#", "#...#", "#####", "#...#", "#...#", "#...#"}},
    {'B', {"####.", "#...#", "#...#", "####.", "#...#", "#...#", "####."}},
    {'C', {".###.", "#...#", "#....", "#....", "#....", "#...#", ".###."}},
    {'D', {"###..", "#..#.", "#...#", "#...#", "#...#", "#..#.", "###.."}},
    {'E', {"#####", "#....", "#....", "####.", "#....", "#....", "#####"}},
    {'F', {"#####", "#....", "#....", "####.", "#....", "#....", "#...."}},
    {'G', {".###.", "#...#", "#....", "#.###", "#...#", "#...#", ".####"}},
    {'H', {"#...#", "#...#", "#...#", "#####", "#...#", "#...#", "#...#"}},
    {'I', {".###.", "..#..", "..#..", "..#..", "..#..", "..#..", ".###."}},
    {'J', {"..###", "...#.", "...#.", "...#.", "...#.", "#..#.", ".##.."}},
    {'K', {"#...#", "#..#.", "#.#..", "##...", "#.#..", "#..#.", "#...#"}},
    {'L', {"#....", "#....", "#....", "#....", "#....", "#....", "#####"}},
    {'M', {"#...#", "##.##", "#.#.#", "#.#.#", "#...#", "#...#", "#...#"}},
    {'N', {"#...#", "#...#", "##..#", "#.#.#", "#..##", "#...#", "#...#"}},
    {'O', {".###.", "#...#", "#...#", "#...#", "#...#", "#...#", ".###."}},
    {'P', {"####.", "#...#", "#...#", "####.", "#....", "#....", "#...."}},
    {'Q', {".###.", "#...#", "#...#", "#...#", "#.#.#", "#..#.", ".##.#"}},
    {'R', {"####.", "#...#", "#...#", "####.", "#.#..", "#..#.", "#...#"}},
    {'S', {".####", "#....", "#....", ".###.", "....#", "....#", "####."}},
    {'T', {"#####", "..#..", "..#..", "..#..", "..#..", "..#..", "..#.."}},
    {'U', {"#...#", "#...#", "#...#", "#...#", "#...#", "#...#", ".###."}},
    {'V', {"#...#", "#...#", "#...#", "#...#", "#...#", ".#.#.", "..#.."}},
    {'W', {"#...#", "#...#", "#...#", "#.#.#", "#.#.#", "#.#.#", ".#.#."}},
    {'X', {"#...#", "#...#", ".#.#.", "..#..", ".#.#.", "#...#", "#...#"}},
    {'Y', {"#...#", "#...#", ".#.#.", "..#..", "..#..", "..#..", "..#.."}},
    {'Z', {"#####", "....#", "...#.", "..#..", ".#...", "#....", "#####"}},
    {'.', {".....", ".....", ".....", ".....", ".....", ".##..", ".##.."}},
    {',', {".....", ".....", ".....", ".....", ".##..", "..#..", ".#..."}},
    {'-', {".....", ".....", ".....", "#####", ".....", ".....", "....."}},
    {'+', {".....", "..#..", "..#..", "#####", "..#..", "..#..", "....."}},
    {'(', {"...#.", "..#..", ".#...", ".#...", ".#...", "..#..", "...#."}},
    {')', {".#...", "..#..", "...#.", "...#.", "...#.", "..#..", ".#..."}},
    {'[', {".###.", ".#...", ".#...", ".#...", ".#...", ".#...", ".###."}},
    {']', {".###.", "...#.", "...#.", "...#.", "...#.", "...#.", ".###."}},
    {'/', {".....", "....#", "...#.", "..#..", ".#...", "#....", "....."}},
    {':', {".....", ".##..", ".##..", ".....", ".##..", ".##..", "....."}},
    {'%', {"##...", "##..#", "...#.", "..#..", ".#...", "#..##", "...##"}},
    {'=', {".....", ".....", "#####", ".....", "#####", ".....", "....."}},
    {'_', {".....", ".....", ".....", ".....", ".....", ".....", "#####"}},
    {'*', {".....", "..#..", "#.#.#", ".###.", "#.#.#", "..#..", "....."}},
    {'<', {"...#.", "..#..", ".#...", "#....", ".#...", "..#..", "...#."}},
    {'>', {".#...", "..#..", "...#.", "....#", "...#.", "..#..", ".#..."}},
    {'|', {"..#..", "..#..", "..#..", "..#..", "..#..", "..#..", "..#.."}},
    {'\'', {"..#..", "..#..", ".#...", ".....", ".....", ".....", "....."}},
    {'#', {".#.#.", ".#.#.", "#####", ".#.#.", "#####", ".#.#.", ".#.#."}},
    {'?', {".###.", "#...#", "....#", "...#.", "..#..", ".....", "..#.."}},
    {'!', {"..#..", "..#..", "..#..", "..#..", "..#..", ".....", "..#.."}},
    {'^', {"..#..", ".#.#.", "#...#", ".....", ".....", ".....", "....."}},
    {'~', {".....", ".....", ".#...", "#.#.#", "...#.", ".....", "....."}},
};

const Glyph* glyph(char c) {
    if (c >= 'a' && c <= 'z') c = static_cast<char>(c - 'a' + 'A');
    for (const auto& g : kFont)
        if (g.c == c) return &g;
    return nullptr;
}

struct Canvas {
    int w, h;
    std::vector<uint8_t> px;
    Canvas(int W, int H) : w(W), h(H), px(static_cast<size_t>(W) * H * 3, 255) {}
    void set(int x, int y, uint32_t rgb) {
        if (x < 0 || y < 0 || x >= w || y >= h) return;
        uint8_t* p = &px[3 * (static_cast<size_t>(y) * w + x)];
        p[0] = static_cast<uint8_t>(rgb >> 16), p[1] = static_cast<uint8_t>(rgb >> 8), p[2] = static_cast<uint8_t>(rgb);
    }
    void rect(int x0, int y0, int x1, int y1, uint32_t rgb) {
        for (int y = std::min(y0, y1); y <= std::max(y0, y1); ++y)
            for (int x = std::min(x0, x1); x <= std::max(x0, x1); ++x) set(x, y, rgb);
    }
    void line(double x0, double y0, double x1, double y1, uint32_t rgb, int width = 1, int dash = 0) {
        const double len = std::hypot(x1 - x0, y1 - y0);
        const int n = std::max(1, static_cast<int>(std::ceil(len * 2)));
        const int r0 = -(width - 1) / 2, r1 = width / 2;
        for (int i = 0; i <= n; ++i) {
            if (dash > 0 && (static_cast<int>(i * len / n) / dash) % 2) continue;
            const double t = static_cast<double>(i) / n;
            const int x = static_cast<int>(std::lround(x0 + t * (x1 - x0)));
            const int y = static_cast<int>(std::lround(y0 + t * (y1 - y0)));
            for (int a = r0; a <= r1; ++a)
                for (int b = r0; b <= r1; ++b) set(x + a, y + b, rgb);
        }
    }
    void marker(double cx, double cy, int r, int kind, uint32_t rgb) {
        const int X = static_cast<int>(std::lround(cx)), Y = static_cast<int>(std::lround(cy));
        for (int dy = -r; dy <= r; ++dy)
            for (int dx = -r; dx <= r; ++dx) {
                const int d2 = dx * dx + dy * dy;
                bool on = false;
                if (kind == 0) on = d2 <= r * r + r / 2;
                else if (kind == 1) on = true;
                else if (kind == 2) on = std::abs(dx) + std::abs(dy) <= r;
                else on = d2 <= r * r + r && d2 >= (r - 1) * (r - 1) - 1;
                if (on) set(X + dx, Y + dy, rgb);
            }
    }
    // Text (scale s); returns the width in pixels.
    int text(int x, int y, const std::string& s, uint32_t rgb, int scale = 1) {
        int cx = x;
        for (char ch : s) {
            if (const Glyph* g = glyph(ch))
                for (int r = 0; r < 7; ++r)
                    for (int c = 0; c < 5; ++c)
                        if (g->rows[r][c] == '#')
                            for (int a = 0; a < scale; ++a)
                                for (int b = 0; b < scale; ++b) set(cx + c * scale + a, y + r * scale + b, rgb);
            cx += 6 * scale;
        }
        return cx - x;
    }
    // Vertical text, bottom to top, starting at (x, y) = bottom-left.
    void vtext(int x, int y, const std::string& s, uint32_t rgb, int scale = 1) {
        int cy = y;
        for (char ch : s) {
            if (const Glyph* g = glyph(ch))
                for (int r = 0; r < 7; ++r)
                    for (int c = 0; c < 5; ++c)
                        if (g->rows[r][c] == '#')
                            for (int a = 0; a < scale; ++a)
                                for (int b = 0; b < scale; ++b) set(x + r * scale + a, cy - c * scale - b, rgb);
            cy -= 6 * scale;
        }
    }
};

int text_width(const std::string& s, int scale = 1) { return static_cast<int>(s.size()) * 6 * scale; }

std::string fmt_tick(double v) {
    char b[32];
    if (v == 0) return "0";
    const double a = std::abs(v);
    if (a >= 1e-3 && a < 1e4) {
        std::snprintf(b, sizeof b, "%g", v);
    } else {
        const int e = static_cast<int>(std::floor(std::log10(a) + 1e-9));
        const double m = v / std::pow(10.0, e);
        if (std::abs(m - 1) < 1e-9) std::snprintf(b, sizeof b, "1E%d", e);
        else std::snprintf(b, sizeof b, "%gE%d", std::round(m * 10) / 10, e);
    }
    return b;
}

struct Axis {
    double lo, hi;
    bool log;
    double map(double v, double p0, double p1) const {
        const double a = log ? std::log10(lo) : lo, b = log ? std::log10(hi) : hi;
        const double t = ((log ? std::log10(v) : v) - a) / (b - a);
        return p0 + t * (p1 - p0);
    }
    // major ticks (labelled) and minor ticks
    void ticks(std::vector<double>& major, std::vector<double>& minor) const {
        if (log) {
            const int e0 = static_cast<int>(std::floor(std::log10(lo))), e1 = static_cast<int>(std::ceil(std::log10(hi)));
            const int decades = e1 - e0;
            const int every = std::max(1, decades / 8);
            for (int e = e0; e <= e1; ++e) {
                const double d = std::pow(10.0, e);
                if (d >= lo * (1 - 1e-9) && d <= hi * (1 + 1e-9) && (e - e0) % every == 0) major.push_back(d);
                for (int m = 2; m <= 9; ++m) {
                    const double v = m * d;
                    if (v < lo || v > hi) continue;
                    if (decades <= 2 && (m == 2 || m == 5)) major.push_back(v);
                    else if (every == 1) minor.push_back(v);
                }
            }
        } else {
            const double span = hi - lo;
            const double raw = span / 6;
            const double p = std::pow(10.0, std::floor(std::log10(raw)));
            double step = p;
            for (double m : {1.0, 2.0, 5.0, 10.0})
                if (m * p >= raw) {
                    step = m * p;
                    break;
                }
            for (double v = std::ceil(lo / step) * step; v <= hi + 1e-9 * span; v += step) major.push_back(std::abs(v) < 1e-12 * span ? 0 : v);
        }
    }
};

Axis make_axis(std::vector<double> vals, bool log, const std::vector<double>& extra) {
    for (double v : extra) vals.push_back(v);
    double lo = 1e300, hi = -1e300;
    for (double v : vals) {
        if (!std::isfinite(v) || (log && v <= 0)) continue;
        lo = std::min(lo, v), hi = std::max(hi, v);
    }
    if (lo > hi) lo = log ? 1e-3 : 0, hi = log ? 1 : 1;
    if (log) {
        if (hi / lo < 10) {
            const double c = std::sqrt(hi * lo);
            lo = std::min(lo, c / 3.2), hi = std::max(hi, c * 3.2);
        }
        lo = std::pow(10.0, std::floor(std::log10(lo) * 4 - 0.25) / 4);
        hi = std::pow(10.0, std::ceil(std::log10(hi) * 4 + 0.25) / 4);
    } else {
        const double span = hi > lo ? hi - lo : std::max(1.0, std::abs(hi));
        lo -= 0.06 * span, hi += 0.06 * span;
    }
    return {lo, hi, log};
}

}  // namespace

std::vector<size_t> pareto_front(const std::vector<double>& x, const std::vector<double>& y) {
    std::vector<size_t> idx;
    for (size_t i = 0; i < x.size() && i < y.size(); ++i)
        if (std::isfinite(x[i]) && std::isfinite(y[i])) idx.push_back(i);
    std::sort(idx.begin(), idx.end(), [&](size_t a, size_t b) { return x[a] < x[b] || (x[a] == x[b] && y[a] < y[b]); });
    std::vector<size_t> front;
    double best = 1e300;
    for (size_t i : idx)
        if (y[i] < best) {
            front.push_back(i);
            best = y[i];
        }
    return front;
}

std::vector<uint8_t> render(const Plot& p) {
    Canvas cv(p.width, p.height);
    const uint32_t ink = 0x202020, grid = 0xe6e6e6, minor_grid = 0xf3f3f3;
    const int notes_h = 10 * static_cast<int>(p.notes.size());
    const int L = 78, R = 16, T = 34 + notes_h, B = 48;
    const int x0 = L, x1 = p.width - R, y0 = p.height - B, y1 = T;  // y0 bottom
    std::vector<double> xs, ys, hy;
    for (const auto& s : p.series) xs.insert(xs.end(), s.x.begin(), s.x.end()), ys.insert(ys.end(), s.y.begin(), s.y.end());
    for (const auto& h : p.hlines) hy.push_back(h.y);
    const Axis ax = make_axis(xs, p.logx, {}), ay = make_axis(ys, p.logy, hy);
    std::vector<double> xmaj, xmin, ymaj, ymin;
    ax.ticks(xmaj, xmin);
    ay.ticks(ymaj, ymin);
    for (double v : xmin) cv.line(ax.map(v, x0, x1), y0, ax.map(v, x0, x1), y1, minor_grid);
    for (double v : ymin) cv.line(x0, ay.map(v, y0, y1), x1, ay.map(v, y0, y1), minor_grid);
    for (double v : xmaj) {
        const double X = ax.map(v, x0, x1);
        cv.line(X, y0, X, y1, grid);
        cv.line(X, y0, X, y0 + 4, ink);
        const std::string s = fmt_tick(v);
        cv.text(static_cast<int>(X) - text_width(s) / 2, y0 + 8, s, ink);
    }
    for (double v : ymaj) {
        const double Y = ay.map(v, y0, y1);
        cv.line(x0, Y, x1, Y, grid);
        cv.line(x0 - 4, Y, x0, Y, ink);
        const std::string s = fmt_tick(v);
        cv.text(x0 - 7 - text_width(s), static_cast<int>(Y) - 3, s, ink);
    }
    cv.line(x0, y0, x1, y0, ink);
    cv.line(x0, y0, x0, y1, ink);
    cv.line(x1, y0, x1, y1, 0xb0b0b0);
    cv.line(x0, y1, x1, y1, 0xb0b0b0);
    cv.text((x0 + x1) / 2 - text_width(p.xlabel) / 2, p.height - 18, p.xlabel, ink);
    cv.vtext(6, (y0 + y1) / 2 + text_width(p.ylabel) / 2, p.ylabel, ink);
    cv.text(p.width / 2 - text_width(p.title, 2) / 2, 6, p.title, ink, 2);
    for (size_t i = 0; i < p.notes.size(); ++i) cv.text(L, 26 + 10 * static_cast<int>(i), p.notes[i], 0x555555);
    for (const auto& h : p.hlines) {
        if (p.logy && h.y <= 0) continue;
        const double Y = ay.map(h.y, y0, y1);
        cv.line(x0, Y, x1, Y, h.rgb, 1, 4);
        cv.text(x1 - 4 - text_width(h.label), static_cast<int>(Y) - 10, h.label, h.rgb);
    }
    auto inside = [&](double X, double Y) { return X >= x0 - 1 && X <= x1 + 1 && Y <= y0 + 1 && Y >= y1 - 1; };
    struct Rect {
        int x0, y0, x1, y1;
    };
    std::vector<Rect> placed;  // point labels drawn so far (shifted down to avoid overlaps)
    auto place_label = [&](int X, int Y, const std::string& s, uint32_t rgb) {
        const int w = text_width(s);
        int y = Y;
        for (int tries = 0; tries < 6; ++tries) {
            bool clash = false;
            for (const auto& r : placed)
                if (X < r.x1 && X + w > r.x0 && y < r.y1 && y + 8 > r.y0) clash = true;
            if (!clash) break;
            y += 9;
        }
        placed.push_back({X, y, X + w, y + 8});
        cv.text(X, y, s, rgb);
    };
    for (const auto& s : p.series) {
        std::vector<std::pair<double, double>> pts;
        for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
            if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i]) || (p.logx && s.x[i] <= 0) || (p.logy && s.y[i] <= 0)) {
                pts.emplace_back(NAN, NAN);
                continue;
            }
            pts.emplace_back(ax.map(s.x[i], x0, x1), ay.map(s.y[i], y0, y1));
        }
        if (s.line)
            for (size_t i = 1; i < pts.size(); ++i)
                if (std::isfinite(pts[i - 1].first) && std::isfinite(pts[i].first))
                    cv.line(pts[i - 1].first, pts[i - 1].second, pts[i].first, pts[i].second, s.rgb, s.width);
        if (s.points)
            for (size_t i = 0; i < pts.size(); ++i)
                if (std::isfinite(pts[i].first) && inside(pts[i].first, pts[i].second)) {
                    cv.marker(pts[i].first, pts[i].second, s.size, s.marker, s.rgb);
                    if (i < s.point_labels.size() && !s.point_labels[i].empty())
                        place_label(static_cast<int>(pts[i].first) + s.size + 2, static_cast<int>(pts[i].second) - 9, s.point_labels[i],
                                    s.rgb);
                }
    }
    // Legend (top right, inside the axes).
    int ly = y1 + 6;
    int lw = 0;
    for (const auto& s : p.series)
        if (!s.label.empty()) lw = std::max(lw, text_width(s.label));
    if (lw > 0) {
        const int lx = x1 - lw - 30;
        int n = 0;
        for (const auto& s : p.series) n += s.label.empty() ? 0 : 1;
        cv.rect(lx - 4, ly - 3, x1 - 4, ly + 11 * n, 0xffffff);
        for (const auto& s : p.series) {
            if (s.label.empty()) continue;
            if (s.line) cv.line(lx, ly + 3, lx + 16, ly + 3, s.rgb, s.width);
            if (s.points) cv.marker(lx + 8, ly + 3, std::min(s.size, 3), s.marker, s.rgb);
            cv.text(lx + 22, ly, s.label, ink);
            ly += 11;
        }
    }
    return cv.px;
}

Status write_png(const Plot& p, const std::string& path) {
    const auto px = render(p);
    if (!png::write_file(path, p.width, p.height, 3, px.data(), 9)) return Status::error("cannot write " + path);
    return Status::ok();
}

}  // namespace hm::cli::plot
