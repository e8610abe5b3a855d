#include "eval/plots.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace cpfloc::eval {
namespace {

// Distinguishable line colours (BGR), cycled.
const cv::Scalar kPalette[] = {{200, 80, 20},  {30, 30, 220}, {40, 160, 40},  {160, 40, 160},
                               {0, 140, 230},  {120, 120, 0}, {90, 90, 90}};

Status WritePng(const cv::Mat& image, const std::string& png_path) {
  bool written = false;
  try {
    written = cv::imwrite(png_path, image);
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

// 2500 -> "2.5k", 1e6 -> "1M": counts on a log axis.
std::string SiLabel(double value) {
  static const char* kSuffix[] = {"", "k", "M", "G"};
  int power = 0;
  while (std::abs(value) >= 1000.0 && power < 3) {
    value /= 1000.0;
    ++power;
  }
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%g%s", value, kSuffix[power]);
  return buffer;
}

}  // namespace

Status WriteLinePlot(const std::vector<PlotSeries>& series, const LinePlotOptions& o,
                     const std::string& png_path) {
  if (series.empty()) return InvalidArgumentError("line plot: no series");
  if (o.width < 300 || o.height < 200) {
    return InvalidArgumentError("line plot: size " + std::to_string(o.width) + "x" +
                                std::to_string(o.height) + " is below 300x200");
  }
  double x_lo = std::numeric_limits<double>::infinity(), x_hi = -x_lo;
  double y_lo = x_lo, y_hi = -x_lo;
  for (const PlotSeries& s : series) {
    if (s.x.size() != s.y.size()) {
      return InvalidArgumentError("line plot: series '" + s.label + "' has " +
                                  std::to_string(s.x.size()) + " x values but " +
                                  std::to_string(s.y.size()) + " y values");
    }
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || (o.log_x && s.x[i] <= 0)) {
        return InvalidArgumentError("line plot: series '" + s.label + "' x value " +
                                    std::to_string(s.x[i]) +
                                    (o.log_x ? " must be finite and > 0 (log axis)" : " must be finite"));
      }
      if (!std::isfinite(s.y[i])) continue;
      x_lo = std::min(x_lo, s.x[i]);
      x_hi = std::max(x_hi, s.x[i]);
      y_lo = std::min(y_lo, s.y[i]);
      y_hi = std::max(y_hi, s.y[i]);
    }
  }
  if (!std::isfinite(x_lo)) return InvalidArgumentError("line plot: no finite point");
  y_lo = std::isnan(o.y_min) ? std::min(0.0, y_lo) : o.y_min;
  y_hi = std::isnan(o.y_max) ? y_hi + 0.05 * (y_hi - y_lo) : o.y_max;
  if (!(y_hi > y_lo)) y_hi = y_lo + 1.0;
  // Round y ticks: a step of 1, 2 or 5 x 10^k giving at most 10 intervals; a range taken from
  // the data is widened to whole steps.
  double y_step = std::pow(10.0, std::floor(std::log10((y_hi - y_lo) / 10.0)));
  for (const double factor : {1.0, 2.0, 5.0, 10.0}) {
    if ((y_hi - y_lo) / (factor * y_step) <= 10.0 + 1e-9) {
      y_step *= factor;
      break;
    }
  }
  if (std::isnan(o.y_min)) y_lo = std::floor(y_lo / y_step + 1e-9) * y_step;
  if (std::isnan(o.y_max)) y_hi = std::ceil(y_hi / y_step - 1e-9) * y_step;
  if (o.log_x) {
    x_lo = std::pow(10.0, std::floor(std::log10(x_lo)));
    x_hi = std::pow(10.0, std::ceil(std::log10(x_hi)));
  }
  if (!(x_hi > x_lo)) {
    x_lo -= 0.5;
    x_hi += 0.5;
  }

  cv::Mat image(o.height, o.width, CV_8UC3, cv::Scalar(255, 255, 255));
  const int left = 80, right = o.width - 30, top = 50, bottom = o.height - 70;
  auto x_of = [&](double x) {
    const double t = o.log_x ? (std::log10(x) - std::log10(x_lo)) /
                                   (std::log10(x_hi) - std::log10(x_lo))
                             : (x - x_lo) / (x_hi - x_lo);
    return static_cast<int>(std::lround(left + t * (right - left)));
  };
  auto y_of = [&](double y) {
    const double t = (std::clamp(y, y_lo, y_hi) - y_lo) / (y_hi - y_lo);
    return static_cast<int>(std::lround(bottom - t * (bottom - top)));
  };
  const cv::Scalar grid(225, 225, 225), black(0, 0, 0);
  const int font = cv::FONT_HERSHEY_SIMPLEX;
  auto x_tick = [&](double x, const std::string& label) {
    const int px = x_of(x);
    cv::line(image, {px, top}, {px, bottom}, grid, 1);
    cv::putText(image, label, {px - 4 * static_cast<int>(label.size()), bottom + 20}, font, 0.45,
                black, 1, cv::LINE_AA);
  };
  if (o.log_x) {
    for (double decade = x_lo; decade <= x_hi * 1.0001; decade *= 10.0) x_tick(decade, SiLabel(decade));
  } else {
    for (int i = 0; i <= 10; ++i) x_tick(x_lo + i * (x_hi - x_lo) / 10, TickLabel(x_lo + i * (x_hi - x_lo) / 10));
  }
  for (double y = y_lo; y <= y_hi + 1e-9 * y_step; y += y_step) {
    char label[32];
    std::snprintf(label, sizeof(label), "%.3g", y);
    cv::line(image, {left, y_of(y)}, {right, y_of(y)}, grid, 1);
    cv::putText(image, label, {left - 8 - 9 * static_cast<int>(std::strlen(label)), y_of(y) + 5},
                font, 0.45, black, 1, cv::LINE_AA);
  }
  cv::rectangle(image, {left, top}, {right, bottom}, black, 1);
  const std::string x_label = o.x_label + (o.log_x ? " (log scale)" : "");
  cv::putText(image, x_label, {(left + right) / 2 - 4 * static_cast<int>(x_label.size()), o.height - 25},
              font, 0.55, black, 1, cv::LINE_AA);
  cv::putText(image, o.y_label, {8, top - 15}, font, 0.55, black, 1, cv::LINE_AA);
  cv::putText(image, o.title, {left + 150, 30}, font, 0.7, black, 2, cv::LINE_AA);

  for (size_t c = 0; c < series.size(); ++c) {
    const cv::Scalar colour = kPalette[c % std::size(kPalette)];
    // Earlier series are drawn wider, so that curves lying on top of each other (e.g. two at
    // 100 %) stay visible as nested stripes.
    const int width = 2 + 2 * static_cast<int>(std::min<size_t>(3, series.size() - 1 - c));
    std::vector<cv::Point> run;
    auto flush = [&] {
      if (run.size() > 1) cv::polylines(image, run, false, colour, width, cv::LINE_AA);
      run.clear();
    };
    for (size_t i = 0; i < series[c].x.size(); ++i) {
      if (!std::isfinite(series[c].y[i])) {
        flush();
        continue;
      }
      const cv::Point p(x_of(series[c].x[i]), y_of(series[c].y[i]));
      cv::circle(image, p, 2 + width, colour, cv::FILLED, cv::LINE_AA);
      run.push_back(p);
    }
    flush();
    const int ly = top + 22 + 22 * static_cast<int>(c);
    cv::line(image, {left + 12, ly - 5}, {left + 42, ly - 5}, colour, 3, cv::LINE_AA);
    cv::putText(image, series[c].label, {left + 50, ly}, font, 0.5, black, 1, cv::LINE_AA);
  }
  return WritePng(image, png_path);
}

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
