#include "eval/evaluation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "test_support/datasets.h"

namespace cpfloc::eval {
namespace {

// cam_from_world of a camera at `centre` rotated by `angle_deg` about `axis`: t = -R C.
colmap::NamedPose PoseAt(const std::string& name, const Eigen::Vector3d& centre, double angle_deg,
                         const Eigen::Vector3d& axis) {
  colmap::NamedPose pose;
  pose.name = name;
  pose.cam_from_world_rotation = Eigen::Quaterniond(Eigen::AngleAxisd(angle_deg * M_PI / 180.0, axis.normalized()));
  pose.cam_from_world_translation = -(pose.cam_from_world_rotation * centre);
  return pose;
}

ResultEntry Localized(const colmap::NamedPose& pose, size_t line = 0) {
  ResultEntry e;
  e.name = pose.name;
  e.localized = true;
  e.cam_from_world_rotation = pose.cam_from_world_rotation;
  e.cam_from_world_translation = pose.cam_from_world_translation;
  e.line = line;
  return e;
}

TEST(QuantileTest, LinearInterpolationAndInfinity) {
  EXPECT_DOUBLE_EQ(Quantile({1, 2, 3, 4, 5}, 0.5), 3.0);
  EXPECT_DOUBLE_EQ(Quantile({1, 2, 3, 4}, 0.5), 2.5);
  EXPECT_DOUBLE_EQ(Quantile({1, 2, 3, 4}, 0.25), 1.75);  // position 0.75 between 1 and 2
  EXPECT_TRUE(std::isinf(Quantile({1, INFINITY}, 0.75)));
  EXPECT_TRUE(std::isnan(Quantile({}, 0.5)));
}

// Hand-computed: reference cameras at the origin, identity rotation; estimates displaced by
// 0.1, 0.3, 0.4 m and 1 m with rotations 1, 3, 4 and 20 degrees; one query failed.
class EvaluateTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const Eigen::Vector3d z = Eigen::Vector3d::UnitZ(), x = Eigen::Vector3d::UnitX();
    for (const char* name : {"a", "b", "c", "d", "e"}) {
      references_.push_back(PoseAt(name, Eigen::Vector3d::Zero(), 0.0, z));
    }
    results_.push_back(Localized(PoseAt("a", {0.1, 0, 0}, 1.0, z)));
    results_.push_back(Localized(PoseAt("b", {0, 0.3, 0}, 3.0, x)));
    // Quaternion sign flipped: the same rotation.
    ResultEntry c = Localized(PoseAt("c", {0, 0, 0.4}, 4.0, z));
    c.cam_from_world_rotation.coeffs() *= -1.0;
    results_.push_back(c);
    results_.push_back(Localized(PoseAt("d", {0.6, 0.8, 0}, 20.0, z)));
    ResultEntry e;
    e.name = "e";
    e.failure_reason = "too few matches";
    results_.push_back(e);
  }
  std::vector<colmap::NamedPose> references_;
  std::vector<ResultEntry> results_;
};

TEST_F(EvaluateTest, HandComputedSummary) {
  const auto report = Evaluate(results_, references_, nullptr, {}, EvaluationOptions{});
  ASSERT_TRUE(report.ok()) << report.status().ToString();
  EXPECT_EQ(report->num_queries, 5u);
  EXPECT_EQ(report->num_localized, 4u);
  ASSERT_EQ(report->queries.size(), 5u);
  EXPECT_NEAR(report->queries[0].position_m, 0.1, 1e-12);
  EXPECT_NEAR(report->queries[0].rotation_deg, 1.0, 1e-9);
  EXPECT_NEAR(report->queries[2].position_m, 0.4, 1e-12);
  EXPECT_NEAR(report->queries[2].rotation_deg, 4.0, 1e-9);  // sign ambiguity handled
  EXPECT_NEAR(report->queries[3].position_m, 1.0, 1e-12);
  EXPECT_TRUE(std::isinf(report->queries[4].position_m));
  EXPECT_FALSE(report->queries[4].localized);
  EXPECT_EQ(report->queries[4].failure_reason, "too few matches");
  // Quartiles over the four localized: positions 0.1 0.3 0.4 1.0.
  EXPECT_NEAR(report->position_m.q25, 0.1 + 0.75 * 0.2, 1e-12);
  EXPECT_NEAR(report->position_m.q50, 0.35, 1e-12);
  EXPECT_NEAR(report->position_m.q75, 0.4 + 0.25 * 0.6, 1e-12);
  EXPECT_NEAR(report->rotation_deg.q50, 3.5, 1e-9);
  // (0.25 m, 2 deg): a; (0.5 m, 5 deg): a b c; (5 m, 10 deg): a b c (d is 20 deg off).
  ASSERT_EQ(report->within_counts.size(), 3u);
  EXPECT_EQ(report->within_counts[0], 1u);
  EXPECT_EQ(report->within_counts[1], 3u);
  EXPECT_EQ(report->within_counts[2], 3u);
}

TEST_F(EvaluateTest, DiagnosticsBelowMinInliersAreNotLocalized) {
  std::map<std::string, QueryDiagnostics> diagnostics;
  diagnostics["a"] = {"a", true, 11, {}, 0, 12.5, 1};
  diagnostics["b"] = {"b", true, 40, {}, 0, 7.5, 2};
  const auto report = Evaluate(results_, references_, &diagnostics, {}, EvaluationOptions{});
  ASSERT_TRUE(report.ok());
  EXPECT_EQ(report->num_localized, 3u);
  EXPECT_FALSE(report->queries[0].localized);
  EXPECT_EQ(report->queries[0].num_inliers, 11);
  EXPECT_EQ(report->queries[1].num_inliers, 40);
  EXPECT_DOUBLE_EQ(report->median_total_ms, 10.0);
}

TEST_F(EvaluateTest, QueryListMissingQueriesCountAsFailures) {
  references_.push_back(PoseAt("f", Eigen::Vector3d::Zero(), 0.0, Eigen::Vector3d::UnitZ()));
  const auto report = Evaluate(results_, references_, nullptr, {"a", "b", "c", "d", "e", "f"},
                               EvaluationOptions{});
  ASSERT_TRUE(report.ok());
  EXPECT_EQ(report->num_queries, 6u);
  EXPECT_EQ(report->num_localized, 4u);
  EXPECT_FALSE(report->queries[5].in_results);
}

TEST_F(EvaluateTest, ResultOutsideTheQueryListNamesTheLine) {
  results_[1].line = 7;
  const auto report = Evaluate(results_, references_, nullptr, {"a", "c", "d", "e"},
                               EvaluationOptions{}, "res.txt");
  ASSERT_FALSE(report.ok());
  EXPECT_NE(report.status().message().find("res.txt:7"), std::string::npos) << report.status().message();
  EXPECT_NE(report.status().message().find("'b'"), std::string::npos);
}

TEST_F(EvaluateTest, MissingReferenceNamesTheLine) {
  references_.erase(references_.begin() + 3);  // "d"
  results_[3].line = 4;
  const auto report = Evaluate(results_, references_, nullptr, {}, EvaluationOptions{}, "res.txt");
  ASSERT_FALSE(report.ok());
  EXPECT_NE(report.status().message().find("res.txt:4"), std::string::npos) << report.status().message();
  EXPECT_NE(report.status().message().find("no reference pose"), std::string::npos);
}

TEST_F(EvaluateTest, RenderingsCarryTheNumbers) {
  auto report = Evaluate(results_, references_, nullptr, {}, EvaluationOptions{});
  ASSERT_TRUE(report.ok());
  report->model_bytes = 4096;
  const std::string text = RenderEvaluationText(*report, true);
  EXPECT_NE(text.find("localized: 4 / 5"), std::string::npos) << text;
  EXPECT_NE(text.find("model memory: 4096 bytes"), std::string::npos) << text;
  const nlohmann::json j = RenderEvaluationJson(*report);
  EXPECT_EQ(j["num_localized"], 4);
  EXPECT_NEAR(j["position_error_m"]["q50"].get<double>(), 0.35, 1e-12);
  EXPECT_TRUE(j["queries"][4]["position_error_m"].is_null());
  EXPECT_EQ(j["within"][1]["count"], 3);
}

}  // namespace
}  // namespace cpfloc::eval
