// PNG figures of an evaluation: the cumulative position-error curve of one or more result sets
// on one plot (legend), and a match overlay of one query (inliers green, the other keypoints
// red, like Fig. 3 of the paper). Drawn with OpenCV primitives, written with cv::imwrite.
#pragma once

#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "util/status.h"

namespace cpfloc::eval {

struct ErrorCurve {
  std::string label;
  // One value per query of the set: the position error (m), +inf when not localized.
  std::vector<double> position_errors_m;
};

struct CumulativePlotOptions {
  int width = 900;
  int height = 600;
  // Logarithmic x axis from min to max metres (errors span centimetres to tens of metres).
  double min_error_m = 0.001;
  double max_error_m = 100.0;
  std::string title = "Cumulative position error";
};

// y(x) = share of the set's queries localized with position error <= x.
Status WriteCumulativeErrorPlot(const std::vector<ErrorCurve>& curves,
                                const CumulativePlotOptions& options, const std::string& png_path);

// One curve of a line plot: points (x[i], y[i]), drawn joined in the given order with a marker
// on each. NaN y values are gaps (no marker, the line breaks).
struct PlotSeries {
  std::string label;
  std::vector<double> x;
  std::vector<double> y;
};

struct LinePlotOptions {
  int width = 900;
  int height = 600;
  std::string title;
  std::string x_label;
  std::string y_label;
  // Logarithmic x axis (decades); x values must then be > 0. Tick labels use k / M / G.
  bool log_x = false;
  // y range; NaN: from the data (0 included, 5 % headroom).
  double y_min = std::numeric_limits<double>::quiet_NaN();
  double y_max = std::numeric_limits<double>::quiet_NaN();
};

// y against x for each series, one colour per series, legend top left. Errors: no series, a
// series whose x and y sizes differ, no finite point, x <= 0 on a log axis, a bad size or range.
Status WriteLinePlot(const std::vector<PlotSeries>& series, const LinePlotOptions& options,
                     const std::string& png_path);

// Keypoints (x y pairs, COLMAP pixel convention) over the image at `image_path`: the keypoints
// listed in `inlier_indices` as green circles, every other keypoint as a red dot. Errors: the
// image cannot be read, an inlier index >= the number of keypoints, the PNG cannot be written.
Status WriteMatchOverlay(const std::string& image_path, std::span<const float> keypoints_xy,
                         std::span<const uint32_t> inlier_indices, const std::string& caption,
                         const std::string& png_path);

}  // namespace cpfloc::eval
