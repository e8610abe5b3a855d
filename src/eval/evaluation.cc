#include "eval/evaluation.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <unordered_map>
#include <unordered_set>

#include "eval/pose_error.h"

namespace cpfloc::eval {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

Quartiles QuartilesOf(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  return {Quantile(values, 0.25), Quantile(values, 0.5), Quantile(values, 0.75)};
}

std::string Format(const char* format, double value) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), format, value);
  return buffer;
}

std::string ThresholdLabel(const AccuracyThreshold& t) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "(%gm,%gdeg)", t.position_m, t.rotation_deg);
  return buffer;
}

nlohmann::json NumberOrNull(double value) {
  return std::isfinite(value) ? nlohmann::json(value) : nlohmann::json(nullptr);
}

}  // namespace

double Quantile(const std::vector<double>& sorted, double q) {
  if (sorted.empty()) return std::numeric_limits<double>::quiet_NaN();
  const double position = q * static_cast<double>(sorted.size() - 1);
  const size_t lower = static_cast<size_t>(std::floor(position));
  const size_t upper = std::min(sorted.size() - 1, lower + 1);
  const double fraction = position - static_cast<double>(lower);
  if (fraction == 0.0 || sorted[lower] == sorted[upper]) return sorted[lower];
  if (!std::isfinite(sorted[upper])) return kInf;
  return sorted[lower] + fraction * (sorted[upper] - sorted[lower]);
}

StatusOr<EvaluationReport> Evaluate(const std::vector<ResultEntry>& results,
                                    const std::vector<colmap::NamedPose>& references,
                                    const std::map<std::string, QueryDiagnostics>* diagnostics,
                                    const std::vector<std::string>& query_names,
                                    const EvaluationOptions& options,
                                    const std::string& results_path) {
  std::unordered_map<std::string, const colmap::NamedPose*> reference_by_name;
  for (const auto& pose : references) reference_by_name[pose.name] = &pose;
  std::unordered_map<std::string, const ResultEntry*> result_by_name;
  for (const auto& entry : results) result_by_name[entry.name] = &entry;

  auto where = [&](const ResultEntry& entry) {
    return results_path + (entry.line > 0 ? ":" + std::to_string(entry.line) : std::string());
  };
  std::vector<std::string> names = query_names;
  if (names.empty()) {
    for (const auto& entry : results) names.push_back(entry.name);
  } else {
    const std::unordered_set<std::string> in_set(names.begin(), names.end());
    for (const auto& entry : results) {
      if (in_set.count(entry.name) == 0) {
        return InvalidArgumentError(where(entry) + ": query '" + entry.name +
                                    "' is not in the query list");
      }
    }
  }

  EvaluationReport report;
  report.thresholds = options.thresholds;
  report.within_counts.assign(options.thresholds.size(), 0);
  std::vector<double> positions, rotations, latencies;
  for (const std::string& name : names) {
    QueryEvaluation q;
    q.name = name;
    const auto result = result_by_name.find(name);
    const auto reference = reference_by_name.find(name);
    if (reference == reference_by_name.end()) {
      if (result != result_by_name.end()) {
        return InvalidArgumentError(where(*result->second) + ": query '" + name +
                                    "' has no reference pose");
      }
      return InvalidArgumentError("query '" + name + "' of the query list has no reference pose");
    }
    const QueryDiagnostics* diag = nullptr;
    if (diagnostics != nullptr) {
      const auto it = diagnostics->find(name);
      if (it != diagnostics->end()) diag = &it->second;
    }
    if (diag != nullptr) {
      q.num_inliers = static_cast<long long>(diag->num_inliers);
      q.total_ms = diag->total_ms;
      if (diag->total_ms >= 0) latencies.push_back(diag->total_ms);
    }
    q.in_results = result != result_by_name.end();
    q.localized = q.in_results && result->second->localized;
    if (q.in_results && !result->second->localized) q.failure_reason = result->second->failure_reason;
    if (!q.in_results) q.failure_reason = "not in the results";
    if (q.localized && diag != nullptr && diag->num_inliers < options.min_inliers) {
      q.localized = false;
      q.failure_reason = std::to_string(diag->num_inliers) + " inliers < " +
                         std::to_string(options.min_inliers);
    }
    q.position_m = kInf;
    q.rotation_deg = kInf;
    if (q.localized) {
      const ResultEntry& r = *result->second;
      const PoseError error =
          ComputePoseError(r.cam_from_world_rotation, r.cam_from_world_translation,
                           reference->second->cam_from_world_rotation,
                           reference->second->cam_from_world_translation);
      q.position_m = error.position_m;
      q.rotation_deg = error.rotation_deg;
      positions.push_back(q.position_m);
      rotations.push_back(q.rotation_deg);
      ++report.num_localized;
      for (size_t t = 0; t < options.thresholds.size(); ++t) {
        if (q.position_m <= options.thresholds[t].position_m &&
            q.rotation_deg <= options.thresholds[t].rotation_deg) {
          ++report.within_counts[t];
        }
      }
    }
    report.queries.push_back(std::move(q));
  }
  report.num_queries = report.queries.size();
  report.position_m = QuartilesOf(positions);
  report.rotation_deg = QuartilesOf(rotations);
  if (!latencies.empty()) {
    std::sort(latencies.begin(), latencies.end());
    report.median_total_ms = Quantile(latencies, 0.5);
  }
  return report;
}

std::string FormatMetres(double value) {
  if (std::isnan(value)) return "-";
  if (!std::isfinite(value)) return "inf";
  return Format(value < 1.0 ? "%.3f" : "%.2f", value);
}

std::string FormatDegrees(double value) {
  if (std::isnan(value)) return "-";
  if (!std::isfinite(value)) return "inf";
  return Format("%.3f", value);
}

std::string RenderEvaluationText(const EvaluationReport& r, bool per_query) {
  std::string out;
  char line[512];
  if (!r.label.empty()) out += "[" + r.label + "]\n";
  if (per_query) {
    std::snprintf(line, sizeof(line), "%-24s %-8s %12s %12s %8s %10s\n", "query", "status",
                  "position_m", "rotation_deg", "inliers", "total_ms");
    out += line;
    for (const auto& q : r.queries) {
      std::snprintf(line, sizeof(line), "%-24s %-8s %12s %12s %8s %10s%s%s\n", q.name.c_str(),
                    q.localized ? "ok" : "FAILED", FormatMetres(q.position_m).c_str(),
                    FormatDegrees(q.rotation_deg).c_str(),
                    q.num_inliers < 0 ? "-" : std::to_string(q.num_inliers).c_str(),
                    q.total_ms < 0 ? "-" : Format("%.1f", q.total_ms).c_str(),
                    q.failure_reason.empty() ? "" : "  ", q.failure_reason.c_str());
      out += line;
    }
  }
  std::snprintf(line, sizeof(line), "localized: %zu / %zu\n", r.num_localized, r.num_queries);
  out += line;
  std::snprintf(line, sizeof(line), "position error quartiles (m):   %s / %s / %s\n",
                FormatMetres(r.position_m.q25).c_str(), FormatMetres(r.position_m.q50).c_str(),
                FormatMetres(r.position_m.q75).c_str());
  out += line;
  std::snprintf(line, sizeof(line), "rotation error quartiles (deg): %s / %s / %s\n",
                FormatDegrees(r.rotation_deg.q25).c_str(), FormatDegrees(r.rotation_deg.q50).c_str(),
                FormatDegrees(r.rotation_deg.q75).c_str());
  out += line;
  for (size_t t = 0; t < r.thresholds.size(); ++t) {
    const double share = r.num_queries == 0 ? 0.0 : 100.0 * r.within_counts[t] / r.num_queries;
    std::snprintf(line, sizeof(line), "within %-16s %zu / %zu (%.1f %%)\n",
                  ThresholdLabel(r.thresholds[t]).c_str(), r.within_counts[t], r.num_queries, share);
    out += line;
  }
  if (r.median_total_ms >= 0) {
    std::snprintf(line, sizeof(line), "median latency: %.1f ms per query\n", r.median_total_ms);
    out += line;
  }
  if (r.model_bytes) {
    std::snprintf(line, sizeof(line), "model memory: %llu bytes (%.2f MiB)\n",
                  static_cast<unsigned long long>(*r.model_bytes), *r.model_bytes / 1048576.0);
    out += line;
  }
  return out;
}

nlohmann::json RenderEvaluationJson(const EvaluationReport& r) {
  nlohmann::json j;
  if (!r.label.empty()) j["label"] = r.label;
  j["num_queries"] = r.num_queries;
  j["num_localized"] = r.num_localized;
  j["position_error_m"] = {{"q25", NumberOrNull(r.position_m.q25)},
                           {"q50", NumberOrNull(r.position_m.q50)},
                           {"q75", NumberOrNull(r.position_m.q75)}};
  j["rotation_error_deg"] = {{"q25", NumberOrNull(r.rotation_deg.q25)},
                             {"q50", NumberOrNull(r.rotation_deg.q50)},
                             {"q75", NumberOrNull(r.rotation_deg.q75)}};
  nlohmann::json bins = nlohmann::json::array();
  for (size_t t = 0; t < r.thresholds.size(); ++t) {
    bins.push_back({{"position_m", r.thresholds[t].position_m},
                    {"rotation_deg", r.thresholds[t].rotation_deg},
                    {"count", r.within_counts[t]},
                    {"share", r.num_queries == 0 ? 0.0
                                                 : static_cast<double>(r.within_counts[t]) / r.num_queries}});
  }
  j["within"] = bins;
  if (r.median_total_ms >= 0) j["median_total_ms"] = r.median_total_ms;
  if (r.model_bytes) j["model_bytes"] = *r.model_bytes;
  nlohmann::json queries = nlohmann::json::array();
  for (const auto& q : r.queries) {
    nlohmann::json row = {{"name", q.name},
                          {"localized", q.localized},
                          {"position_error_m", NumberOrNull(q.position_m)},
                          {"rotation_error_deg", NumberOrNull(q.rotation_deg)}};
    if (q.num_inliers >= 0) row["num_inliers"] = q.num_inliers;
    if (q.total_ms >= 0) row["total_ms"] = q.total_ms;
    if (!q.failure_reason.empty()) row["failure_reason"] = q.failure_reason;
    queries.push_back(std::move(row));
  }
  j["queries"] = queries;
  return j;
}

std::string RenderComparisonTable(const std::vector<EvaluationReport>& reports) {
  std::string out;
  char line[512];
  std::string header = "";
  std::snprintf(line, sizeof(line), "%-28s %11s %26s", "method", "localized",
                "position quartiles (m)");
  header = line;
  if (!reports.empty()) {
    for (const auto& t : reports.front().thresholds) {
      std::snprintf(line, sizeof(line), " %16s", ThresholdLabel(t).c_str());
      header += line;
    }
  }
  header += "   median ms\n";
  out += header;
  for (const auto& r : reports) {
    std::snprintf(line, sizeof(line), "%-28s %5zu / %-3zu %8s %8s %8s", r.label.c_str(),
                  r.num_localized, r.num_queries, FormatMetres(r.position_m.q25).c_str(),
                  FormatMetres(r.position_m.q50).c_str(), FormatMetres(r.position_m.q75).c_str());
    out += line;
    for (size_t t = 0; t < r.thresholds.size(); ++t) {
      const double share = r.num_queries == 0 ? 0.0 : 100.0 * r.within_counts[t] / r.num_queries;
      std::snprintf(line, sizeof(line), " %15.1f%%", share);
      out += line;
    }
    out += r.median_total_ms >= 0 ? Format("   %9.1f\n", r.median_total_ms) : "           -\n";
  }
  return out;
}

}  // namespace cpfloc::eval
