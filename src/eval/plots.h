// PNG figures of an evaluation: the cumulative position-error curve of one or more result sets
// on one plot (legend), and a match overlay of one query (inliers green, the other keypoints
// red, like Fig. 3 of the paper). Drawn with OpenCV primitives, written with cv::imwrite.
#pragma once

#include <cstdint>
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

// Line plots of y against x, one curve per series, in one or more side-by-side panels sharing
// the axes' ranges and a legend (e.g. localized share against a difficulty knob or the map size,
// one curve per method, one panel per focal mode).
enum class AxisScale {
  kLinear,
  kLog,          // x > 0
  kCategorical,  // the distinct x values, equally spaced and labelled (uneven sweeps)
};

struct LineSeries {
  std::string label;
  std::vector<double> x;
  std::vector<double> y;  // same size as x; a non-finite y leaves a gap
};

struct LinePanel {
  std::string title;
  std::vector<LineSeries> series;  // the same labels in every panel get the same colour
};

struct LinePlotOptions {
  int panel_width = 640;
  int height = 620;
  std::string title;
  std::string x_label;
  std::string y_label;
  AxisScale x_scale = AxisScale::kLinear;
  // kLinear or kLog (then 0 < y_min < y_max; ticks at 1, 2 and 5 per decade).
  AxisScale y_scale = AxisScale::kLinear;
  double y_min = 0.0;
  double y_max = 100.0;
};

// Errors: no panel or no series, sizes that disagree, a non-positive x on a log axis, a y range
// that is not increasing, the PNG cannot be written.
Status WriteLinePlot(const std::vector<LinePanel>& panels, const LinePlotOptions& options,
                     const std::string& png_path);

// Keypoints (x y pairs, COLMAP pixel convention) over the image at `image_path`: the keypoints
// listed in `inlier_indices` as green circles, every other keypoint as a red dot. Errors: the
// image cannot be read, an inlier index >= the number of keypoints, the PNG cannot be written.
Status WriteMatchOverlay(const std::string& image_path, std::span<const float> keypoints_xy,
                         std::span<const uint32_t> inlier_indices, const std::string& caption,
                         const std::string& png_path);

}  // namespace cpfloc::eval
