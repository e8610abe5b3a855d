#include "client/load_report.h"

#include <gtest/gtest.h>

#include <thread>

namespace cpfloc::client {
namespace {

TEST(LoadRecorder, CountsAnswersErrorsAndRetriesPerModel) {
  LoadRecorder recorder({"a", "b"});
  recorder.RecordAnswer(0, true, 10.0, 1, false);
  recorder.RecordAnswer(0, false, 30.0, 3, false);  // two retries
  recorder.RecordAnswer(1, true, 20.0, 1, true);
  recorder.RecordError(1, "UNAVAILABLE", 1, false);
  recorder.RecordError(1, "UNAVAILABLE", 1, false);
  recorder.RecordError(0, "DEADLINE_EXCEEDED", 1, false);
  const LoadReport report = recorder.Report();
  EXPECT_EQ(report.requests, 6u);
  EXPECT_EQ(report.ok, 3u);
  EXPECT_EQ(report.localized, 2u);
  EXPECT_EQ(report.errors, 3u);
  EXPECT_EQ(report.retries, 2u);
  EXPECT_EQ(report.late_starts, 1u);
  EXPECT_EQ(report.errors_by_status.at("UNAVAILABLE"), 2u);
  EXPECT_EQ(report.errors_by_status.at("DEADLINE_EXCEEDED"), 1u);
  EXPECT_EQ(report.per_model.at("a").requests, 3u);
  EXPECT_EQ(report.per_model.at("b").errors, 2u);
  EXPECT_EQ(report.latency.count, 3u);
  EXPECT_EQ(report.latency.max_ms, 30.0);
  EXPECT_EQ(report.per_model.at("b").latency.p50_ms, 20.0);
  EXPECT_EQ(recorder.Snapshot().requests, 6u);
}

TEST(LoadRecorder, IsThreadSafe) {
  LoadRecorder recorder({"m"});
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&recorder, t] {
      for (int i = 0; i < 1000; ++i) recorder.RecordAnswer(0, true, t * 1000 + i, 1, false);
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_EQ(recorder.Report().ok, 4000u);
}

TEST(LoadReport, JsonAndTextCarryTheFigures) {
  LoadRecorder recorder({"castle"});
  recorder.RecordAnswer(0, true, 12.5, 1, false);
  recorder.RecordError(0, "RESOURCE_EXHAUSTED", 4, false);
  LoadReport report = recorder.Report();
  report.mode = "open";
  report.concurrency = 2;
  report.target_rate = 5.0;
  report.duration_seconds = 3.0;
  report.elapsed_seconds = 3.2;
  report.throughput_rps = 1 / 3.2;
  report.unsent_slots = 13;  // 15 slots, 2 sent
  const nlohmann::json j = LoadReportToJson(report);
  EXPECT_EQ(j["mode"], "open");
  EXPECT_EQ(j["requests"], 2);
  EXPECT_EQ(j["errors_by_status"]["RESOURCE_EXHAUSTED"], 1);
  EXPECT_EQ(j["retries"], 3);
  EXPECT_DOUBLE_EQ(j["latency_ms"]["p99"].get<double>(), 12.5);
  EXPECT_DOUBLE_EQ(j["target_rate"].get<double>(), 5.0);
  const std::string text = FormatLoadReport(report);
  EXPECT_NE(text.find("open loop at 5.0 req/s"), std::string::npos) << text;
  EXPECT_NE(text.find("RESOURCE_EXHAUSTED 1"), std::string::npos) << text;
  EXPECT_NE(text.find("p99 12.5"), std::string::npos) << text;
  EXPECT_EQ(j["unsent_slots"], 13);
  EXPECT_NE(text.find("13 slots unsent"), std::string::npos) << text;
  // Closed loop has no slots: neither key nor text.
  report.mode = "closed";
  EXPECT_FALSE(LoadReportToJson(report).contains("unsent_slots"));
  EXPECT_EQ(FormatLoadReport(report).find("unsent"), std::string::npos);
}

}  // namespace
}  // namespace cpfloc::client
