#include "eval/plots.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace cpfloc::eval {
namespace {

// Distinguishable line colours (BGR), cycled.
const cv::Scalar kPalette[] = {{200, 80, 20},  {30, 30, 220}, {40, 160, 40},  {160, 40, 160},
                               {0, 140, 230},  {120, 120, 0}, {90, 90, 90},  {180, 180, 40},
                               {60, 60, 140},  {20, 200, 200}};

Status WritePng(const cv::Mat& image, const std::string& png_path) {
  bool written = false;
  try {
    // Maximum zlib compression: plots are flat colours, and some are kept in docs/.
    written = cv::imwrite(png_path, image, {cv::IMWRITE_PNG_COMPRESSION, 9});
  } catch (const cv::Exception& e) {
    return FailedPreconditionError("cannot write PNG '" + png_path + "': " + e.what());
  }
  if (!written) return FailedPreconditionError("cannot write PNG '" + png_path + "'");
  return Status::Ok();
}

std::string TickLabel(double metres) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%g", metres);
  return buffer;
}

}  // namespace

Status WriteCumulativeErrorPlot(const std::vector<ErrorCurve>& curves,
                                const CumulativePlotOptions& o, const std::string& png_path) {
  if (curves.empty()) return InvalidArgumentError("cumulative plot: no curves");
  if (!(o.min_error_m > 0 && o.max_error_m > o.min_error_m)) {
    return InvalidArgumentError("cumulative plot: error range [" + std::to_string(o.min_error_m) +
                                ", " + std::to_string(o.max_error_m) +
                                "] must be positive and increasing");
  }
  if (o.width < 300 || o.height < 200) {
    return InvalidArgumentError("cumulative plot: size " + std::to_string(o.width) + "x" +
                                std::to_string(o.height) + " is below 300x200");
  }
  cv::Mat image(o.height, o.width, CV_8UC3, cv::Scalar(255, 255, 255));
  const int left = 80, right = o.width - 30, top = 50, bottom = o.height - 70;
  const double log_min = std::log10(o.min_error_m), log_max = std::log10(o.max_error_m);
  auto x_of = [&](double metres) {
    const double t = (std::log10(std::clamp(metres, o.min_error_m, o.max_error_m)) - log_min) /
                     (log_max - log_min);
    return static_cast<int>(std::lround(left + t * (right - left)));
  };
  auto y_of = [&](double share) {
    return static_cast<int>(std::lround(bottom - share * (bottom - top)));
  };
  const cv::Scalar grid(225, 225, 225), black(0, 0, 0);
  const int font = cv::FONT_HERSHEY_SIMPLEX;
  // Grid and ticks: every decade on x, every 10 % on y.
  for (double decade = std::pow(10.0, std::ceil(log_min)); decade <= o.max_error_m * 1.0001;
       decade *= 10.0) {
    const int x = x_of(decade);
    cv::line(image, {x, top}, {x, bottom}, grid, 1);
    const std::string label = TickLabel(decade);
    cv::putText(image, label, {x - 4 * static_cast<int>(label.size()), bottom + 20}, font, 0.45,
                black, 1, cv::LINE_AA);
  }
  for (int p = 0; p <= 10; ++p) {
    const int y = y_of(p / 10.0);
    cv::line(image, {left, y}, {right, y}, grid, 1);
    cv::putText(image, std::to_string(p * 10), {left - 32, y + 5}, font, 0.45, black, 1, cv::LINE_AA);
  }
  cv::rectangle(image, {left, top}, {right, bottom}, black, 1);
  cv::putText(image, "position error (m, log scale)", {(left + right) / 2 - 120, o.height - 25},
              font, 0.55, black, 1, cv::LINE_AA);
  cv::putText(image, "% of queries", {8, top - 15}, font, 0.55, black, 1, cv::LINE_AA);
  cv::putText(image, o.title, {left + 150, 30}, font, 0.7, black, 2, cv::LINE_AA);

  // Curves: a step function through the sorted errors.
  for (size_t c = 0; c < curves.size(); ++c) {
    const cv::Scalar colour = kPalette[c % std::size(kPalette)];
    std::vector<double> errors = curves[c].position_errors_m;
    std::sort(errors.begin(), errors.end());
    const double n = static_cast<double>(std::max<size_t>(1, errors.size()));
    std::vector<cv::Point> polyline = {{left, y_of(0)}};
    size_t below = 0;
    while (below < errors.size() && errors[below] <= o.min_error_m) ++below;
    polyline.back().y = y_of(below / n);
    for (size_t i = below; i < errors.size() && errors[i] <= o.max_error_m; ++i) {
      const int x = x_of(errors[i]);
      polyline.push_back({x, y_of(i / n)});
      polyline.push_back({x, y_of((i + 1) / n)});
      below = i + 1;
    }
    polyline.push_back({right, y_of(below / n)});
    cv::polylines(image, polyline, false, colour, 2, cv::LINE_AA);
    // Legend, top left inside the axes.
    const int ly = top + 22 + 22 * static_cast<int>(c);
    cv::line(image, {left + 12, ly - 5}, {left + 42, ly - 5}, colour, 3, cv::LINE_AA);
    char label[256];
    std::snprintf(label, sizeof(label), "%s (%zu/%zu localized)", curves[c].label.c_str(),
                  static_cast<size_t>(std::count_if(errors.begin(), errors.end(),
                                                    [](double e) { return std::isfinite(e); })),
                  errors.size());
    cv::putText(image, label, {left + 50, ly}, font, 0.5, black, 1, cv::LINE_AA);
  }
  return WritePng(image, png_path);
}

namespace {

// A "nice" tick step (1, 2 or 5 times a power of ten) giving about `count` ticks over `range`.
double NiceStep(double range, int count) {
  const double raw = range / std::max(1, count);
  const double power = std::pow(10.0, std::floor(std::log10(raw)));
  for (double factor : {1.0, 2.0, 5.0}) {
    if (factor * power >= raw) return factor * power;
  }
  return 10.0 * power;
}

// Marker number `kind` (cycled) centred at p.
void DrawMarker(cv::Mat& image, cv::Point p, int kind, const cv::Scalar& colour) {
  const int r = 5;
  switch (kind % 6) {
    case 0: cv::circle(image, p, r, colour, cv::FILLED, cv::LINE_AA); break;
    case 1: cv::rectangle(image, {p.x - r, p.y - r}, {p.x + r, p.y + r}, colour, cv::FILLED); break;
    case 2: {
      const std::vector<cv::Point> triangle = {{p.x, p.y - r - 1}, {p.x - r, p.y + r}, {p.x + r, p.y + r}};
      cv::fillConvexPoly(image, triangle, colour, cv::LINE_AA);
      break;
    }
    case 3: {
      const std::vector<cv::Point> diamond = {{p.x, p.y - r - 1}, {p.x + r + 1, p.y}, {p.x, p.y + r + 1}, {p.x - r - 1, p.y}};
      cv::fillConvexPoly(image, diamond, colour, cv::LINE_AA);
      break;
    }
    case 4:
      cv::line(image, {p.x - r, p.y - r}, {p.x + r, p.y + r}, colour, 2, cv::LINE_AA);
      cv::line(image, {p.x - r, p.y + r}, {p.x + r, p.y - r}, colour, 2, cv::LINE_AA);
      break;
    default:
      cv::circle(image, p, r, colour, 2, cv::LINE_AA);
      break;
  }
}

}  // namespace

Status WriteLinePlot(const std::vector<LinePanel>& panels, const LinePlotOptions& o,
                     const std::string& png_path) {
  if (panels.empty()) return InvalidArgumentError("line plot: no panels");
  if (!(o.y_max > o.y_min) || !std::isfinite(o.y_min) || !std::isfinite(o.y_max)) {
    return InvalidArgumentError("line plot: y range [" + std::to_string(o.y_min) + ", " +
                                std::to_string(o.y_max) + "] is not increasing");
  }
  if (o.y_scale == AxisScale::kLog && !(o.y_min > 0)) {
    return InvalidArgumentError("line plot: y_min = " + std::to_string(o.y_min) +
                                " on a log y axis (must be > 0)");
  }
  if (o.y_scale == AxisScale::kCategorical) {
    return InvalidArgumentError("line plot: a categorical y axis is not supported");
  }
  if (o.panel_width < 300 || o.height < 300) {
    return InvalidArgumentError("line plot: panel size " + std::to_string(o.panel_width) + "x" +
                                std::to_string(o.height) + " is below 300x300");
  }
  // Every label gets one colour and marker across panels; x values shared by all panels.
  std::vector<std::string> labels;
  std::vector<double> xs;
  for (const LinePanel& panel : panels) {
    if (panel.series.empty()) return InvalidArgumentError("line plot: panel '" + panel.title + "' has no series");
    for (const LineSeries& series : panel.series) {
      if (series.x.size() != series.y.size()) {
        return InvalidArgumentError("line plot: series '" + series.label + "' has " +
                                    std::to_string(series.x.size()) + " x and " +
                                    std::to_string(series.y.size()) + " y values");
      }
      if (std::find(labels.begin(), labels.end(), series.label) == labels.end()) labels.push_back(series.label);
      for (double x : series.x) {
        if (!std::isfinite(x) || (o.x_scale == AxisScale::kLog && x <= 0)) {
          return InvalidArgumentError("line plot: series '" + series.label + "' has x = " +
                                      std::to_string(x) + ", not allowed on this axis");
        }
        xs.push_back(x);
      }
    }
  }
  if (xs.empty()) return InvalidArgumentError("line plot: no points");
  std::sort(xs.begin(), xs.end());
  xs.erase(std::unique(xs.begin(), xs.end()), xs.end());

  const int legend_columns = 3, legend_row_height = 24;
  const int legend_rows = static_cast<int>((labels.size() + legend_columns - 1) / legend_columns);
  const int header = 45, legend_height = 20 + legend_rows * legend_row_height;
  const int width = o.panel_width * static_cast<int>(panels.size());
  const int height = o.height + header + legend_height;
  cv::Mat image(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  const cv::Scalar grid(225, 225, 225), black(0, 0, 0);
  const int font = cv::FONT_HERSHEY_SIMPLEX;
  cv::putText(image, o.title, {20, 30}, font, 0.7, black, 2, cv::LINE_AA);

  // x -> [0, 1] on the axis.
  double lo = xs.front(), hi = xs.back();
  if (o.x_scale == AxisScale::kLog) { lo = std::log10(lo); hi = std::log10(hi); }
  if (hi <= lo) { lo -= 0.5; hi += 0.5; }
  auto axis_position = [&](double x) {
    if (o.x_scale == AxisScale::kCategorical) {
      const size_t i = static_cast<size_t>(std::lower_bound(xs.begin(), xs.end(), x) - xs.begin());
      return (static_cast<double>(i) + 0.5) / static_cast<double>(xs.size());
    }
    const double v = o.x_scale == AxisScale::kLog ? std::log10(x) : x;
    return 0.04 + 0.92 * (v - lo) / (hi - lo);
  };
  // Tick positions and labels.
  std::vector<std::pair<double, std::string>> ticks;
  if (o.x_scale == AxisScale::kCategorical) {
    for (double x : xs) ticks.emplace_back(x, TickLabel(x));
  } else if (o.x_scale == AxisScale::kLog) {
    for (double decade = std::pow(10.0, std::ceil(lo - 1e-9)); std::log10(decade) <= hi + 1e-9; decade *= 10.0) {
      ticks.emplace_back(decade, TickLabel(decade));
    }
    if (ticks.size() < 2) ticks = {{xs.front(), TickLabel(xs.front())}, {xs.back(), TickLabel(xs.back())}};
  } else {
    const double step = NiceStep(hi - lo, 6);
    for (double t = std::ceil(lo / step - 1e-9) * step; t <= hi + 1e-9 * step; t += step) {
      ticks.emplace_back(std::abs(t) < 1e-12 * step ? 0.0 : t, TickLabel(std::abs(t) < 1e-12 * step ? 0.0 : t));
    }
  }

  for (size_t p = 0; p < panels.size(); ++p) {
    const int x0 = static_cast<int>(p) * o.panel_width;
    const int left = x0 + 70, right = x0 + o.panel_width - 25, top = header + 35, bottom = header + o.height - 60;
    auto px = [&](double x) { return static_cast<int>(std::lround(left + axis_position(x) * (right - left))); };
    auto py = [&](double y) {
      const double c = std::clamp(y, o.y_min, o.y_max);
      const double t = o.y_scale == AxisScale::kLog
                           ? (std::log10(c) - std::log10(o.y_min)) / (std::log10(o.y_max) - std::log10(o.y_min))
                           : (c - o.y_min) / (o.y_max - o.y_min);
      return static_cast<int>(std::lround(bottom - t * (bottom - top)));
    };
    for (const auto& [x, label] : ticks) {
      cv::line(image, {px(x), top}, {px(x), bottom}, grid, 1);
      cv::putText(image, label, {px(x) - 4 * static_cast<int>(label.size()), bottom + 20}, font, 0.45,
                  black, 1, cv::LINE_AA);
    }
    std::vector<double> y_ticks;
    if (o.y_scale == AxisScale::kLog) {
      for (double decade = std::pow(10.0, std::floor(std::log10(o.y_min))); decade <= o.y_max; decade *= 10.0) {
        for (double m : {1.0, 2.0, 5.0}) {
          if (m * decade >= o.y_min * (1 - 1e-9) && m * decade <= o.y_max * (1 + 1e-9)) y_ticks.push_back(m * decade);
        }
      }
    } else {
      for (int k = 0; k <= 10; ++k) y_ticks.push_back(o.y_min + (o.y_max - o.y_min) * k / 10.0);
    }
    for (const double y : y_ticks) {
      cv::line(image, {left, py(y)}, {right, py(y)}, grid, 1);
      const std::string label = TickLabel(y);
      cv::putText(image, label, {left - 10 - 9 * static_cast<int>(label.size()), py(y) + 5}, font, 0.45,
                  black, 1, cv::LINE_AA);
    }
    cv::rectangle(image, {left, top}, {right, bottom}, black, 1);
    cv::putText(image, panels[p].title, {left, top - 10}, font, 0.6, black, 1, cv::LINE_AA);
    cv::putText(image, o.x_label, {(left + right) / 2 - 4 * static_cast<int>(o.x_label.size()), bottom + 45},
                font, 0.5, black, 1, cv::LINE_AA);
    cv::putText(image, o.y_label, {x0 + 8, top - 32}, font, 0.45, black, 1, cv::LINE_AA);
    // Curves, the first drawn thickest so that curves lying on top of each other stay visible.
    for (const LineSeries& series : panels[p].series) {
      const size_t c = static_cast<size_t>(std::find(labels.begin(), labels.end(), series.label) - labels.begin());
      const cv::Scalar colour = kPalette[c % std::size(kPalette)];
      const int thickness = std::max(1, 2 + static_cast<int>(labels.size() - c) / 2);
      std::vector<size_t> order(series.x.size());
      for (size_t i = 0; i < order.size(); ++i) order[i] = i;
      std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return series.x[a] < series.x[b]; });
      std::vector<cv::Point> run;
      auto flush = [&]() {
        if (run.size() >= 2) cv::polylines(image, run, false, colour, thickness, cv::LINE_AA);
        run.clear();
      };
      for (size_t i : order) {
        if (!std::isfinite(series.y[i])) { flush(); continue; }
        run.push_back({px(series.x[i]), py(series.y[i])});
      }
      flush();
      for (size_t i : order) {
        if (std::isfinite(series.y[i])) DrawMarker(image, {px(series.x[i]), py(series.y[i])}, static_cast<int>(c), colour);
      }
    }
  }
  // Legend band under the panels.
  const int legend_top = header + o.height + 5;
  const int column_width = width / legend_columns;
  for (size_t c = 0; c < labels.size(); ++c) {
    const cv::Scalar colour = kPalette[c % std::size(kPalette)];
    const int lx = 20 + static_cast<int>(c % legend_columns) * column_width;
    const int ly = legend_top + 12 + static_cast<int>(c / legend_columns) * legend_row_height;
    cv::line(image, {lx, ly}, {lx + 34, ly}, colour, 3, cv::LINE_AA);
    DrawMarker(image, {lx + 17, ly}, static_cast<int>(c), colour);
    cv::putText(image, labels[c], {lx + 44, ly + 5}, font, 0.5, black, 1, cv::LINE_AA);
  }
  return WritePng(image, png_path);
}

Status WriteMatchOverlay(const std::string& image_path, std::span<const float> keypoints_xy,
                         std::span<const uint32_t> inlier_indices, const std::string& caption,
                         const std::string& png_path) {
  const size_t num_keypoints = keypoints_xy.size() / 2;
  for (uint32_t index : inlier_indices) {
    if (index >= num_keypoints) {
      return InvalidArgumentError("match overlay: inlier keypoint index " + std::to_string(index) +
                                  " >= " + std::to_string(num_keypoints) + " keypoints of the query");
    }
  }
  cv::Mat image;
  try {
    image = cv::imread(image_path, cv::IMREAD_COLOR);
  } catch (const cv::Exception& e) {
    return InvalidArgumentError("cannot read image '" + image_path + "': " + e.what());
  }
  if (image.empty()) return NotFoundError("cannot read image '" + image_path + "'");
  // Keep the PNG a viewable size; keypoints scale with the image.
  const double scale = std::min(1.0, 1600.0 / std::max(image.cols, image.rows));
  if (scale < 1.0) cv::resize(image, image, cv::Size(), scale, scale, cv::INTER_AREA);
  // Dim the photo so the marks stand out.
  image.convertTo(image, -1, 0.6, 40);
  std::vector<char> is_inlier(num_keypoints, 0);
  for (uint32_t index : inlier_indices) is_inlier[index] = 1;
  // COLMAP pixels: (0, 0) is the top-left corner, OpenCV's pixel centres are at integers.
  auto point = [&](size_t i) {
    return cv::Point(static_cast<int>(std::lround((keypoints_xy[2 * i] - 0.5) * scale)),
                     static_cast<int>(std::lround((keypoints_xy[2 * i + 1] - 0.5) * scale)));
  };
  for (size_t i = 0; i < num_keypoints; ++i) {
    if (!is_inlier[i]) cv::circle(image, point(i), 2, cv::Scalar(0, 0, 230), cv::FILLED, cv::LINE_AA);
  }
  for (size_t i = 0; i < num_keypoints; ++i) {
    if (is_inlier[i]) cv::circle(image, point(i), 5, cv::Scalar(0, 200, 0), 2, cv::LINE_AA);
  }
  const std::string text = caption + "  (green: " + std::to_string(inlier_indices.size()) +
                           " inliers, red: " + std::to_string(num_keypoints - inlier_indices.size()) +
                           " other keypoints)";
  cv::rectangle(image, {0, 0}, {image.cols, 34}, cv::Scalar(255, 255, 255), cv::FILLED);
  cv::putText(image, text, {10, 24}, cv::FONT_HERSHEY_SIMPLEX, 0.65, cv::Scalar(0, 0, 0), 1,
              cv::LINE_AA);
  return WritePng(image, png_path);
}

}  // namespace cpfloc::eval
