#include "eval/plots.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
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

Status WriteLinePlot(const std::vector<LinePanel>& panels, const LinePlotOptions& o,
                     const std::string& png_path) {
  if (panels.empty()) return InvalidArgumentError("line plot: no panel");
  if (o.panel_width < 300 || o.height < 200) {
    return InvalidArgumentError("line plot: panel size " + std::to_string(o.panel_width) + "x" +
                                std::to_string(o.height) + " is below 300x200");
  }
  if (!(o.y_max > o.y_min)) {
    return InvalidArgumentError("line plot: y range [" + std::to_string(o.y_min) + ", " +
                                std::to_string(o.y_max) + "] is not increasing");
  }
  // Colours by label, in order of first appearance; the x range (or categories) over all panels.
  std::vector<std::string> labels;
  std::vector<double> categories;
  double x_lo = std::numeric_limits<double>::infinity(), x_hi = -x_lo;
  for (const LinePanel& panel : panels) {
    if (panel.series.empty()) return InvalidArgumentError("line plot: panel '" + panel.title + "' has no series");
    for (const LineSeries& s : panel.series) {
      if (s.x.size() != s.y.size()) {
        return InvalidArgumentError("line plot: series '" + s.label + "' has " +
                                    std::to_string(s.x.size()) + " x values but " +
                                    std::to_string(s.y.size()) + " y values");
      }
      if (std::find(labels.begin(), labels.end(), s.label) == labels.end()) labels.push_back(s.label);
      for (double x : s.x) {
        if (!std::isfinite(x) || (o.x_scale == AxisScale::kLog && x <= 0)) {
          return InvalidArgumentError("line plot: series '" + s.label + "' has x = " + TickLabel(x) +
                                      (o.x_scale == AxisScale::kLog ? " on a log axis (needs x > 0)" : ""));
        }
        x_lo = std::min(x_lo, x);
        x_hi = std::max(x_hi, x);
        categories.push_back(x);
      }
    }
  }
  if (categories.empty()) return InvalidArgumentError("line plot: no point");
  std::sort(categories.begin(), categories.end());
  categories.erase(std::unique(categories.begin(), categories.end()), categories.end());
  if (o.x_scale == AxisScale::kLog) {
    x_lo = std::pow(10.0, std::floor(std::log10(x_lo)));
    x_hi = std::pow(10.0, std::ceil(std::log10(x_hi)));
  }
  if (!(x_hi > x_lo)) {
    x_lo -= 0.5;
    x_hi += 0.5;
  }
  // y ticks: a step of 1, 2 or 5 x 10^k giving at most 10 intervals.
  double y_step = std::pow(10.0, std::floor(std::log10((o.y_max - o.y_min) / 10.0)));
  for (const double factor : {1.0, 2.0, 5.0, 10.0}) {
    if ((o.y_max - o.y_min) / (factor * y_step) <= 10.0 + 1e-9) {
      y_step *= factor;
      break;
    }
  }

  const int legend_rows = static_cast<int>(labels.size());
  const int band = 45 + 22 * legend_rows;  // title above, legend below the panels
  cv::Mat image(o.height + band, o.panel_width * static_cast<int>(panels.size()), CV_8UC3,
                cv::Scalar(255, 255, 255));
  const cv::Scalar grid(225, 225, 225), black(0, 0, 0);
  const int font = cv::FONT_HERSHEY_SIMPLEX;
  cv::putText(image, o.title, {20, 30}, font, 0.7, black, 2, cv::LINE_AA);
  for (size_t p = 0; p < panels.size(); ++p) {
    const int x0 = static_cast<int>(p) * o.panel_width;
    const int left = x0 + 75, right = x0 + o.panel_width - 25, top = 80, bottom = 45 + o.height - 60;
    auto x_of = [&](double x) {
      double t = 0.5;
      if (o.x_scale == AxisScale::kCategorical) {
        const size_t i = std::lower_bound(categories.begin(), categories.end(), x) - categories.begin();
        t = categories.size() > 1 ? static_cast<double>(i) / (categories.size() - 1) : 0.5;
      } else if (o.x_scale == AxisScale::kLog) {
        t = (std::log10(x) - std::log10(x_lo)) / (std::log10(x_hi) - std::log10(x_lo));
      } else {
        t = (x - x_lo) / (x_hi - x_lo);
      }
      return static_cast<int>(std::lround(left + t * (right - left)));
    };
    auto y_of = [&](double y) {
      const double t = (std::clamp(y, o.y_min, o.y_max) - o.y_min) / (o.y_max - o.y_min);
      return static_cast<int>(std::lround(bottom - t * (bottom - top)));
    };
    auto x_tick = [&](double x, const std::string& label) {
      const int px = x_of(x);
      cv::line(image, {px, top}, {px, bottom}, grid, 1);
      cv::putText(image, label, {px - 4 * static_cast<int>(label.size()), bottom + 20}, font, 0.45,
                  black, 1, cv::LINE_AA);
    };
    if (o.x_scale == AxisScale::kLog) {
      for (double decade = x_lo; decade <= x_hi * 1.0001; decade *= 10.0) x_tick(decade, SiLabel(decade));
    } else if (o.x_scale == AxisScale::kCategorical) {
      for (double x : categories) x_tick(x, TickLabel(x));
    } else {
      for (int i = 0; i <= 10; ++i) x_tick(x_lo + i * (x_hi - x_lo) / 10, TickLabel(x_lo + i * (x_hi - x_lo) / 10));
    }
    for (double y = o.y_min; y <= o.y_max + 1e-9 * y_step; y += y_step) {
      char label[32];
      std::snprintf(label, sizeof(label), "%.3g", y);
      cv::line(image, {left, y_of(y)}, {right, y_of(y)}, grid, 1);
      cv::putText(image, label, {left - 8 - 9 * static_cast<int>(std::strlen(label)), y_of(y) + 5},
                  font, 0.45, black, 1, cv::LINE_AA);
    }
    cv::rectangle(image, {left, top}, {right, bottom}, black, 1);
    const std::string x_label = o.x_label + (o.x_scale == AxisScale::kLog ? " (log scale)" : "");
    cv::putText(image, x_label, {(left + right) / 2 - 4 * static_cast<int>(x_label.size()), bottom + 45},
                font, 0.55, black, 1, cv::LINE_AA);
    cv::putText(image, o.y_label, {x0 + 8, top - 12}, font, 0.5, black, 1, cv::LINE_AA);
    cv::putText(image, panels[p].title,
                {(left + right) / 2 - 5 * static_cast<int>(panels[p].title.size()), top - 12}, font,
                0.6, black, 1, cv::LINE_AA);

    for (const LineSeries& s : panels[p].series) {
      const size_t c = std::find(labels.begin(), labels.end(), s.label) - labels.begin();
      const cv::Scalar colour = kPalette[c % std::size(kPalette)];
      // Earlier labels are drawn wider, so that curves lying on top of each other (e.g. two at
      // 100 %) stay visible as nested stripes.
      const int width = 2 + 2 * static_cast<int>(std::min<size_t>(3, labels.size() - 1 - c));
      std::vector<cv::Point> run;
      auto flush = [&] {
        if (run.size() > 1) cv::polylines(image, run, false, colour, width, cv::LINE_AA);
        run.clear();
      };
      for (size_t i = 0; i < s.x.size(); ++i) {
        if (!std::isfinite(s.y[i])) {
          flush();
          continue;
        }
        const cv::Point point(x_of(s.x[i]), y_of(s.y[i]));
        cv::circle(image, point, 2 + width, colour, cv::FILLED, cv::LINE_AA);
        run.push_back(point);
      }
      flush();
    }
  }
  for (int c = 0; c < legend_rows; ++c) {
    const cv::Scalar colour = kPalette[c % std::size(kPalette)];
    const int ly = o.height + 45 + 22 * c;
    cv::line(image, {20, ly - 5}, {50, ly - 5}, colour, 3, cv::LINE_AA);
    cv::putText(image, labels[c], {58, ly}, font, 0.5, black, 1, cv::LINE_AA);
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
