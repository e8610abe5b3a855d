#include "comparison/curve_record.h"

#include <cmath>
#include <fstream>
#include <limits>

namespace cpfloc {
namespace {

// NaN (no localized query) is written as null.
nlohmann::json Number(double value) {
  return std::isfinite(value) ? nlohmann::json(value) : nlohmann::json(nullptr);
}

double NumberFrom(const nlohmann::json& value) {
  return value.is_number() ? value.get<double>() : std::numeric_limits<double>::quiet_NaN();
}

nlohmann::json QuartilesToJson(const eval::Quartiles& q) {
  return nlohmann::json::array({Number(q.q25), Number(q.q50), Number(q.q75)});
}

}  // namespace

CurveRecord MakeCurveRecord(const CurveSetting& setting, const MethodOutcome& outcome,
                            const std::optional<StageSummary>& stages) {
  const MethodLocalizer& method = *outcome.method;
  const eval::EvaluationReport& report = outcome.report;
  CurveRecord record;
  record.setting = setting;
  record.focal = FocalModeName(method.focal());
  record.method = method.variant().name;
  record.engine = MethodEngineName(method.variant().engine);
  record.definition = FormatMethodVariant(method.variant());
  record.num_queries = report.num_queries;
  record.num_localized = report.num_localized;
  for (size_t t = 0; t < report.thresholds.size(); ++t) {
    if (report.thresholds[t].position_m == 0.25 && report.thresholds[t].rotation_deg == 2.0) {
      record.num_within = report.within_counts[t];
    }
  }
  record.position_m = report.position_m;
  record.rotation_deg = report.rotation_deg;
  record.median_ms = report.median_total_ms;
  record.model_bytes = method.model_bytes();
  record.stages = stages;
  return record;
}

nlohmann::json CurveRecordToJson(const CurveRecord& r) {
  nlohmann::json j;
  j["scene"] = r.setting.scene;
  j["knob"] = r.setting.knob;
  j["value"] = r.setting.value;
  j["focal"] = r.focal;
  j["method"] = r.method;
  j["engine"] = r.engine;
  j["definition"] = r.definition;
  j["num_queries"] = r.num_queries;
  j["num_localized"] = r.num_localized;
  j["num_within_025m_2deg"] = r.num_within;
  j["localized_share"] = r.localized_share();
  j["within_share"] = r.within_share();
  j["position_m"] = QuartilesToJson(r.position_m);
  j["rotation_deg"] = QuartilesToJson(r.rotation_deg);
  j["median_ms"] = r.median_ms;
  j["model_bytes"] = r.model_bytes;
  if (r.stages) {
    nlohmann::json stages = nlohmann::json::array();  // in pipeline order
    for (size_t s = 0; s < r.stages->stage_names.size(); ++s) {
      stages.push_back({{"stage", r.stages->stage_names[s]},
                        {"median_total", r.stages->median_total[s]},
                        {"median_correct", r.stages->median_correct[s]}});
    }
    j["stages"] = stages;
    j["median_keypoints_with_correct_match"] = r.stages->median_keypoints_with_correct_match;
    j["num_queries_matchable"] = r.stages->num_queries_matchable;
  }
  return j;
}

StatusOr<CurveRecord> CurveRecordFromJson(const nlohmann::json& j) {
  if (!j.is_object()) return InvalidArgumentError("curve record is not a JSON object");
  CurveRecord r;
  try {
    r.setting.scene = j.at("scene").get<std::string>();
    r.setting.knob = j.at("knob").get<std::string>();
    r.setting.value = j.at("value").get<double>();
    r.focal = j.at("focal").get<std::string>();
    r.method = j.at("method").get<std::string>();
    r.engine = j.at("engine").get<std::string>();
    r.definition = j.value("definition", std::string());
    r.num_queries = j.at("num_queries").get<size_t>();
    r.num_localized = j.at("num_localized").get<size_t>();
    r.num_within = j.at("num_within_025m_2deg").get<size_t>();
    const auto& p = j.at("position_m");
    const auto& q = j.at("rotation_deg");
    r.position_m = {NumberFrom(p.at(0)), NumberFrom(p.at(1)), NumberFrom(p.at(2))};
    r.rotation_deg = {NumberFrom(q.at(0)), NumberFrom(q.at(1)), NumberFrom(q.at(2))};
    r.median_ms = j.at("median_ms").get<double>();
    r.model_bytes = j.at("model_bytes").get<uint64_t>();
    if (j.contains("stages")) {
      StageSummary stages;
      for (const auto& value : j.at("stages")) {
        stages.stage_names.push_back(value.at("stage").get<std::string>());
        stages.median_total.push_back(value.at("median_total").get<double>());
        stages.median_correct.push_back(value.at("median_correct").get<double>());
      }
      stages.median_keypoints_with_correct_match =
          j.at("median_keypoints_with_correct_match").get<double>();
      if (j.contains("num_queries_matchable")) {
        stages.num_queries_matchable = j.at("num_queries_matchable").get<int>();
      }
      r.stages = std::move(stages);
    }
  } catch (const nlohmann::json::exception& e) {
    return InvalidArgumentError(std::string("curve record: ") + e.what());
  }
  if (r.num_localized > r.num_queries || r.num_within > r.num_localized) {
    return InvalidArgumentError("curve record of " + r.method + ": counts disagree (" +
                                std::to_string(r.num_within) + " within, " +
                                std::to_string(r.num_localized) + " localized, " +
                                std::to_string(r.num_queries) + " queries)");
  }
  return r;
}

StatusOr<std::vector<CurveRecord>> ReadCurveRecords(const std::string& path) {
  std::ifstream in(path);
  if (!in) return NotFoundError("cannot read curve records '" + path + "'");
  std::vector<CurveRecord> records;
  int line_number = 0;
  for (std::string line; std::getline(in, line);) {
    ++line_number;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const std::string where = path + ":" + std::to_string(line_number);
    const nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
    if (j.is_discarded()) return InvalidArgumentError(where + ": not JSON");
    auto record = CurveRecordFromJson(j);
    if (!record.ok()) return record.status().WithContext(where);
    records.push_back(std::move(record).value());
  }
  return records;
}

Status AppendCurveRecords(const std::vector<CurveRecord>& records, const std::string& path) {
  std::ofstream out(path, std::ios::app);
  if (!out) return FailedPreconditionError("cannot append to '" + path + "'");
  for (const CurveRecord& record : records) out << CurveRecordToJson(record).dump() << "\n";
  if (!out.flush()) return FailedPreconditionError("cannot write '" + path + "'");
  return Status::Ok();
}

}  // namespace cpfloc
