#include "eval/plots.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "test_support/datasets.h"

namespace cpfloc::eval {
namespace {

class PlotsTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = testing::MakeTempDir("cpfloc-eval-plots"); }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string dir_;
};

// Pixels of exactly this BGR colour.
int CountColour(const cv::Mat& image, const cv::Vec3b& colour) {
  int count = 0;
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) count += image.at<cv::Vec3b>(y, x) == colour;
  }
  return count;
}

TEST_F(PlotsTest, CumulativeCurveHasOneColourPerCurve) {
  const std::string path = dir_ + "/curve.png";
  CumulativePlotOptions options;
  ASSERT_TRUE(WriteCumulativeErrorPlot({{"cpf", {0.02, 0.1, 1.0, INFINITY}}, {"baseline", {0.05, 0.5, 3.0, 20.0}}},
                                       options, path)
                  .ok());
  const cv::Mat image = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_FALSE(image.empty());
  EXPECT_EQ(image.cols, options.width);
  EXPECT_EQ(image.rows, options.height);
  // The first two palette colours are the two curves (BGR 200,80,20 and 30,30,220).
  EXPECT_GT(CountColour(image, {200, 80, 20}), 100);
  EXPECT_GT(CountColour(image, {30, 30, 220}), 100);
}

TEST_F(PlotsTest, CumulativeCurveRejectsBadOptions) {
  CumulativePlotOptions options;
  options.min_error_m = 0;
  EXPECT_FALSE(WriteCumulativeErrorPlot({{"x", {1.0}}}, options, dir_ + "/x.png").ok());
  EXPECT_FALSE(WriteCumulativeErrorPlot({}, {}, dir_ + "/x.png").ok());
}

TEST_F(PlotsTest, LinePlotDrawsEveryCurveInEveryPanel) {
  const std::string path = dir_ + "/lines.png";
  LinePlotOptions options;
  options.x_scale = AxisScale::kCategorical;
  const LineSeries a{"full", {0.01, 0.02, 0.05}, {100, 90, 40}};
  const LineSeries b{"baseline", {0.01, 0.02, 0.05}, {100, 60, 10}};
  ASSERT_TRUE(WriteLinePlot({{"known", {a, b}}, {"unknown", {b}}}, options, path).ok());
  const cv::Mat image = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_FALSE(image.empty());
  EXPECT_EQ(image.cols, 2 * options.panel_width);
  EXPECT_GT(image.rows, options.height);  // the title and the legend band
  // "baseline" keeps the second palette colour in the right panel, where it is the only curve.
  const cv::Mat left = image(cv::Rect(0, 0, options.panel_width, image.rows));
  const cv::Mat right = image(cv::Rect(options.panel_width, 0, options.panel_width, image.rows));
  EXPECT_GT(CountColour(left, {200, 80, 20}), 100);
  EXPECT_GT(CountColour(left, {30, 30, 220}), 100);
  EXPECT_GT(CountColour(right, {30, 30, 220}), 100);
  EXPECT_EQ(CountColour(right, {200, 80, 20}), 0);
}

TEST_F(PlotsTest, LinePlotRejectsBadInput) {
  LinePlotOptions options;
  EXPECT_FALSE(WriteLinePlot({}, options, dir_ + "/x.png").ok());
  EXPECT_FALSE(WriteLinePlot({{"p", {}}}, options, dir_ + "/x.png").ok());
  EXPECT_FALSE(WriteLinePlot({{"p", {{"s", {1, 2}, {3}}}}}, options, dir_ + "/x.png").ok());
  options.x_scale = AxisScale::kLog;
  const Status log_of_zero = WriteLinePlot({{"p", {{"s", {0, 2}, {3, 4}}}}}, options, dir_ + "/x.png");
  ASSERT_FALSE(log_of_zero.ok());
  EXPECT_NE(log_of_zero.message().find("x = 0"), std::string::npos) << log_of_zero.ToString();
  options.x_scale = AxisScale::kLinear;
  options.y_max = options.y_min;
  EXPECT_FALSE(WriteLinePlot({{"p", {{"s", {1, 2}, {3, 4}}}}}, options, dir_ + "/x.png").ok());
}

TEST_F(PlotsTest, OverlayMarksInliersGreenAndOthersRed) {
  const std::string image_path = dir_ + "/query.png";
  cv::imwrite(image_path, cv::Mat(200, 300, CV_8UC3, cv::Scalar(128, 128, 128)));
  const std::vector<float> keypoints = {50.5f, 100.5f, 150.5f, 100.5f, 250.5f, 150.5f};
  const std::vector<uint32_t> inliers = {1};
  const std::string out = dir_ + "/overlay.png";
  ASSERT_TRUE(WriteMatchOverlay(image_path, keypoints, inliers, "q", out).ok());
  const cv::Mat image = cv::imread(out, cv::IMREAD_COLOR);
  ASSERT_EQ(image.cols, 300);
  // Centre of an outlier dot is pure red (BGR 0,0,230); a point on the inlier's ring is green.
  EXPECT_EQ(image.at<cv::Vec3b>(100, 50), cv::Vec3b(0, 0, 230));
  EXPECT_EQ(image.at<cv::Vec3b>(150, 250), cv::Vec3b(0, 0, 230));
  EXPECT_EQ(image.at<cv::Vec3b>(100, 155), cv::Vec3b(0, 200, 0));
  EXPECT_NE(image.at<cv::Vec3b>(100, 150), cv::Vec3b(0, 0, 230));  // inlier centre is not red
}

TEST_F(PlotsTest, OverlayErrors) {
  const std::vector<float> keypoints = {1, 1};
  const std::vector<uint32_t> bad = {3};
  const auto status = WriteMatchOverlay(dir_ + "/none.png", keypoints, bad, "q", dir_ + "/o.png");
  ASSERT_FALSE(status.ok());
  EXPECT_NE(status.message().find("index 3"), std::string::npos);
  EXPECT_EQ(WriteMatchOverlay(dir_ + "/none.png", keypoints, {}, "q", dir_ + "/o.png").code(),
            StatusCode::kNotFound);
}

TEST_F(PlotsTest, LinePlotOnALogAxisKeepsOneColourPerLabelAcrossPanels) {
  const std::string path = dir_ + "/scale.png";
  LinePlotOptions options;
  options.x_scale = AxisScale::kLog;
  options.title = "localized vs map size";
  options.x_label = "map points";
  options.y_label = "% of queries";
  const std::vector<double> points = {14454, 44700, 2.05e6, 5.05e6};
  const LineSeries localized{"localized", points, {100, 100, 83.3, 66.7}};
  const LineSeries within{"within", points, {100, std::nan(""), 66.7, 50}};
  ASSERT_TRUE(WriteLinePlot({{"known focal", {localized, within}}, {"unknown focal", {within}}},
                            options, path)
                  .ok());
  const cv::Mat image = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_FALSE(image.empty());
  EXPECT_EQ(image.cols, 2 * options.panel_width);
  EXPECT_GT(image.rows, options.height);
  const cv::Mat left = image(cv::Rect(0, 0, options.panel_width, options.height));
  const cv::Mat right = image(cv::Rect(options.panel_width, 0, options.panel_width, options.height));
  EXPECT_GT(CountColour(left, {200, 80, 20}), 100);
  EXPECT_GT(CountColour(left, {30, 30, 220}), 100);
  EXPECT_GT(CountColour(right, {30, 30, 220}), 100);  // "within" keeps its colour
  EXPECT_EQ(CountColour(right, {200, 80, 20}), 0);
}

TEST_F(PlotsTest, LinePlotErrorsNameTheProblem) {
  LinePlotOptions options;
  const std::string path = dir_ + "/x.png";
  EXPECT_FALSE(WriteLinePlot({}, options, path).ok());
  EXPECT_FALSE(WriteLinePlot({{"empty", {}}}, options, path).ok());
  EXPECT_NE(WriteLinePlot({{"p", {{"a", {1, 2}, {1}}}}}, options, path).message().find("2 x and 1 y values"),
            std::string::npos);
  options.x_scale = AxisScale::kLog;
  EXPECT_NE(WriteLinePlot({{"p", {{"a", {0, 2}, {1, 2}}}}}, options, path).message().find("x = 0"),
            std::string::npos);
  options.x_scale = AxisScale::kLinear;
  options.y_max = options.y_min;
  EXPECT_NE(WriteLinePlot({{"p", {{"a", {1, 2}, {1, 2}}}}}, options, path).message().find("not increasing"),
            std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(path));
}

// On a log y axis [1, 100] a constant y = 10 lies half-way up the plot area (the linear axis
// puts it at a tenth); y_min <= 0 is refused.
TEST_F(PlotsTest, LinePlotLogYAxisPlacesDecadesEvenly) {
  const std::string path = dir_ + "/logy.png";
  LinePlotOptions options;
  options.x_scale = AxisScale::kLog;
  options.y_scale = AxisScale::kLog;
  options.y_min = 1;
  options.y_max = 100;
  ASSERT_TRUE(WriteLinePlot({{"p", {{"flat", {1000, 10000}, {10, 10}}}}}, options, path).ok());
  const cv::Mat image = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_FALSE(image.empty());
  const cv::Mat panel = image(cv::Rect(0, 0, options.panel_width, options.height));
  double rows = 0;
  int count = 0;
  for (int y = 0; y < panel.rows; ++y) {
    for (int x = 0; x < panel.cols; ++x) {
      if (panel.at<cv::Vec3b>(y, x) == cv::Vec3b(200, 80, 20)) {
        rows += y;
        ++count;
      }
    }
  }
  ASSERT_GT(count, 100);
  const double top = 45 + 35, bottom = 45 + options.height - 60;  // the plot area (plots.cc)
  EXPECT_NEAR(rows / count, 0.5 * (top + bottom), 12.0);
  options.y_min = 0;
  EXPECT_NE(WriteLinePlot({{"p", {{"flat", {1000, 10000}, {10, 10}}}}}, options, dir_ + "/bad.png")
                .message()
                .find("log y axis"),
            std::string::npos);
}

}  // namespace
}  // namespace cpfloc::eval
