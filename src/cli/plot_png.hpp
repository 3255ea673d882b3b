// A tiny plot rasteriser for the CLI's reports: axes (linear or log), ticks,
// points, lines, horizontal guide lines and a 5x7 bitmap font, written as PNG
// through util/png_write (stb_image_write). Text is drawn in capitals.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "hybridmodal/status.hpp"

namespace hm::cli::plot {

struct Series {
    std::string label;                     ///< legend entry ("" = none)
    std::vector<double> x, y;
    uint32_t rgb = 0x1f77b4;
    bool line = false;                     ///< connect the points in order
    bool points = true;
    int marker = 0;                        ///< 0 disc, 1 square, 2 diamond, 3 ring
    int size = 3;                          ///< marker radius [px]
    int width = 1;                         ///< line width [px]
    std::vector<std::string> point_labels; ///< optional, one per point
};

struct HLine {
    double y = 0;
    std::string label;
    uint32_t rgb = 0x888888;
};

struct Plot {
    std::string title, xlabel, ylabel;
    bool logx = false, logy = false;
    int width = 760, height = 500;
    std::vector<Series> series;
    std::vector<HLine> hlines;
    std::vector<std::string> notes;  ///< small lines printed under the title
};

/// Renders the plot to an RGB image (width x height x 3, row-major).
std::vector<uint8_t> render(const Plot& p);
/// Renders and writes a PNG.
Status write_png(const Plot& p, const std::string& path);

/// Indices of the Pareto-optimal points (minimise both x and y), sorted by x.
std::vector<size_t> pareto_front(const std::vector<double>& x, const std::vector<double>& y);

}  // namespace hm::cli::plot
