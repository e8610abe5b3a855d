// Accuracy of a set of localization results against reference poses, the way the paper reports
// it: how many queries are localized, the quartiles of the errors, and the share of queries
// within (position, rotation) thresholds.
#pragma once

#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "colmap/pose_file.h"
#include "eval/diagnostics_file.h"
#include "eval/results_file.h"
#include "util/status.h"

namespace cpfloc::eval {

struct AccuracyThreshold {
  double position_m = 0;
  double rotation_deg = 0;
};

struct EvaluationOptions {
  // A query counts as localized when its results line gives a pose and, when the inlier count
  // is known (diagnostics), it has at least this many inliers (the paper's 12).
  size_t min_inliers = 12;
  // The standard (0.25 m, 2 deg), (0.5 m, 5 deg), (5 m, 10 deg) bins.
  std::vector<AccuracyThreshold> thresholds = {{0.25, 2.0}, {0.5, 5.0}, {5.0, 10.0}};
};

struct QueryEvaluation {
  std::string name;
  bool in_results = false;  // the results file names the query (pose or FAILED line)
  bool localized = false;
  std::string failure_reason;
  double position_m = 0;  // +inf when not localized
  double rotation_deg = 0;
  long long num_inliers = -1;  // -1: unknown (no diagnostics)
  double total_ms = -1;        // -1: unknown
};

struct Quartiles {
  double q25 = 0, q50 = 0, q75 = 0;  // NaN when no query is localized
};

struct EvaluationReport {
  std::string label;
  std::vector<QueryEvaluation> queries;  // in the query set's order
  size_t num_queries = 0;
  size_t num_localized = 0;
  // Quartiles over the localized queries, as the paper's Dubrovnik tables report them; read
  // them beside num_localized (a method that drops hard queries has lower quartiles).
  Quartiles position_m;
  Quartiles rotation_deg;
  std::vector<AccuracyThreshold> thresholds;
  std::vector<size_t> within_counts;  // per threshold: localized and within both limits
  double median_total_ms = -1;        // over queries with a recorded latency; -1: none
  std::optional<uint64_t> model_bytes;  // the model's memory when given
};

// Type-7 (linear interpolation) quantile of sorted values; +inf entries are ordinary values, so
// the quantile is +inf once it falls among them. Empty: NaN.
double Quantile(const std::vector<double>& sorted_values, double q);

// Evaluates `results` against `references`. The query set is `query_names` when non-empty (a
// query missing from the results counts as not localized; a result naming a query outside the
// set is an error naming its line), else the names in the results. Every query of the set
// needs a reference pose (an error names the query and the results line). `diagnostics`
// (optional) supplies inlier counts and latency.
StatusOr<EvaluationReport> Evaluate(const std::vector<ResultEntry>& results,
                                    const std::vector<colmap::NamedPose>& references,
                                    const std::map<std::string, QueryDiagnostics>* diagnostics,
                                    const std::vector<std::string>& query_names,
                                    const EvaluationOptions& options,
                                    const std::string& results_path = "results");

// Aligned text: per-query rows (when `per_query`) and the summary.
std::string RenderEvaluationText(const EvaluationReport& report, bool per_query);
nlohmann::json RenderEvaluationJson(const EvaluationReport& report);

// One row per report (the paper's Table 6 layout): method, localized, error quartiles, bins.
std::string RenderComparisonTable(const std::vector<EvaluationReport>& reports);

// "1.23 m" style helpers used by the tables: fixed precision, "-" for +inf.
std::string FormatMetres(double value);
std::string FormatDegrees(double value);

}  // namespace cpfloc::eval
