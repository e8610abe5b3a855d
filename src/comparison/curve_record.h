// One point of a breaking-point curve: one method, in one focal mode, on the query set of one
// setting (a scene and the value of the knob that makes it hard). `cpfloc methods` writes them
// as JSON lines; `cpfloc curves` reads them back into tables and plots.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "comparison/method_runner.h"
#include "comparison/stage_analysis.h"
#include "eval/evaluation.h"
#include "util/status.h"

namespace cpfloc {

struct CurveSetting {
  std::string scene;  // e.g. "synth_medium", "south_building"
  std::string knob;   // e.g. "descriptor_noise"; "" for a single setting
  double value = 0;   // the knob's value
};

struct CurveRecord {
  CurveSetting setting;
  std::string focal;   // "known" / "unknown"
  std::string method;  // the variant's name
  std::string engine;  // "cpf" / "full_descriptors"
  std::string definition;  // the variant's line (FormatMethodVariant)
  size_t num_queries = 0;
  size_t num_localized = 0;
  size_t num_within = 0;  // localized within (0.25 m, 2 deg)
  eval::Quartiles position_m;    // over the localized queries (NaN when none)
  eval::Quartiles rotation_deg;
  double median_ms = -1;   // median total latency per query
  uint64_t model_bytes = 0;
  std::optional<StageSummary> stages;  // CPF variants with stage analysis

  double localized_share() const { return num_queries ? double(num_localized) / num_queries : 0.0; }
  double within_share() const { return num_queries ? double(num_within) / num_queries : 0.0; }
};

// The record of one method's outcome (within = the report's (0.25 m, 2 deg) bin).
CurveRecord MakeCurveRecord(const CurveSetting& setting, const MethodOutcome& outcome,
                            const std::optional<StageSummary>& stages);

nlohmann::json CurveRecordToJson(const CurveRecord& record);
// Errors name the missing or mistyped field.
StatusOr<CurveRecord> CurveRecordFromJson(const nlohmann::json& json);
// JSON lines; errors name the file and line.
StatusOr<std::vector<CurveRecord>> ReadCurveRecords(const std::string& path);
Status AppendCurveRecords(const std::vector<CurveRecord>& records, const std::string& path);

}  // namespace cpfloc
