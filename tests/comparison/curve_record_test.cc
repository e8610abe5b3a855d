#include "comparison/curve_record.h"

#include <cmath>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "comparison/curve_report.h"
#include "test_support/datasets.h"

namespace cpfloc {
namespace {

CurveRecord Record(const std::string& knob, double value, const std::string& focal,
                   const std::string& method, size_t localized, size_t within) {
  CurveRecord r;
  r.setting = {"synth", knob, value};
  r.focal = focal;
  r.method = method;
  r.engine = method == "full_descriptors" ? "full_descriptors" : "cpf";
  r.definition = method + " cpf dubrovnik";
  r.num_queries = 20;
  r.num_localized = localized;
  r.num_within = within;
  r.position_m = {0.01, 0.02, 0.05};
  r.rotation_deg = {0.1, 0.2, 0.3};
  r.median_ms = 12.5;
  r.model_bytes = method == "full_descriptors" ? 4000000 : 1000000;
  return r;
}

TEST(CurveRecordTest, JsonRoundTripKeepsEveryField) {
  CurveRecord r = Record("descriptor_noise", 0.03, "unknown", "full", 17, 15);
  r.position_m.q75 = std::nan("");  // no localized query has no quartile: written as null
  StageSummary stages;
  stages.stage_names = {"matches", "selection"};
  stages.median_total = {5000, 100};
  stages.median_correct = {900, 60};
  stages.median_keypoints_with_correct_match = 850;
  stages.num_queries_matchable = 16;
  r.stages = stages;
  auto back = CurveRecordFromJson(nlohmann::json::parse(CurveRecordToJson(r).dump()));
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->setting.scene, "synth");
  EXPECT_EQ(back->setting.knob, "descriptor_noise");
  EXPECT_DOUBLE_EQ(back->setting.value, 0.03);
  EXPECT_EQ(back->focal, "unknown");
  EXPECT_EQ(back->num_localized, 17u);
  EXPECT_EQ(back->num_within, 15u);
  EXPECT_DOUBLE_EQ(back->position_m.q50, 0.02);
  EXPECT_TRUE(std::isnan(back->position_m.q75));
  EXPECT_EQ(back->model_bytes, 1000000u);
  ASSERT_TRUE(back->stages.has_value());
  EXPECT_EQ(back->stages->stage_names, stages.stage_names);  // pipeline order kept
  EXPECT_EQ(back->stages->median_correct, stages.median_correct);
  EXPECT_EQ(back->stages->num_queries_matchable, 16);
  EXPECT_DOUBLE_EQ(back->localized_share(), 0.85);
}

TEST(CurveRecordTest, InconsistentCountsAreRefused) {
  nlohmann::json j = CurveRecordToJson(Record("k", 1, "known", "full", 10, 5));
  j["num_within_025m_2deg"] = 11;
  EXPECT_FALSE(CurveRecordFromJson(j).ok());
  j.erase("method");
  const auto missing = CurveRecordFromJson(j);
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("method"), std::string::npos) << missing.status().ToString();
}

TEST(CurveReportTest, OnePlotAndOneTablePerKnob) {
  const std::string dir = testing::MakeTempDir("cpfloc-curves");
  std::vector<CurveRecord> records;
  for (const char* focal : {"known", "unknown"}) {
    for (double v : {0.05, 0.01, 0.02}) {  // out of order: sorted by value in the table
      const size_t full = v < 0.04 ? 20 : 9;
      records.push_back(Record("descriptor_noise", v, focal, "full", full, full - 1));
      records.push_back(Record("descriptor_noise", v, focal, "full_descriptors", full - 2, full - 3));
    }
  }
  records.push_back(Record("keep_fraction", 0.5, "known", "full", 19, 19));
  const std::string path = dir + "/records.jsonl";
  ASSERT_TRUE(AppendCurveRecords(records, path).ok());
  auto read = ReadCurveRecords(path);
  ASSERT_TRUE(read.ok()) << read.status().ToString();
  ASSERT_EQ(read->size(), records.size());
  const auto groups = GroupCurves(*read);
  ASSERT_EQ(groups.size(), 2u);
  EXPECT_DOUBLE_EQ(groups[0].front().setting.value, 0.01);
  EXPECT_DOUBLE_EQ(groups[0].back().setting.value, 0.05);

  const std::string table = RenderCurveTable(groups[0]);
  EXPECT_NE(table.find("| descriptor_noise | focal | full | full_descriptors |"), std::string::npos) << table;
  EXPECT_NE(table.find("| 0.05 | unknown | 45 / 40 | 35 / 30 |"), std::string::npos) << table;
  EXPECT_LT(table.find("| 0.01 | known"), table.find("| 0.05 | known")) << table;

  auto markdown = WriteCurveReport(*read, dir + "/report");
  ASSERT_TRUE(markdown.ok()) << markdown.status().ToString();
  for (const char* png : {"synth__descriptor_noise.png", "synth__keep_fraction.png"}) {
    const cv::Mat image = cv::imread(dir + "/report/" + png, cv::IMREAD_COLOR);
    EXPECT_FALSE(image.empty()) << png;
  }
  std::ifstream tsv(dir + "/report/curves.tsv");
  size_t lines = 0;
  for (std::string line; std::getline(tsv, line);) ++lines;
  EXPECT_EQ(lines, records.size() + 1);  // header + one per record
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace cpfloc
