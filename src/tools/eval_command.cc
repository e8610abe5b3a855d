#include "tools/eval_command.h"

#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "colmap/pose_file.h"
#include "colmap/query_list.h"
#include "eval/evaluation.h"
#include "eval/plots.h"
#include "features/query_source.h"
#include "model/model.h"

namespace cpfloc {
namespace {

int Fail(const Status& status) {
  std::fprintf(stderr, "cpfloc eval: %s\n", status.ToString().c_str());
  return 1;
}

Status WriteOverlay(const EvalCommandOptions& o, const eval::QueryDiagnostics& diagnostics,
                    const std::string& png_path) {
  if (o.features_path.empty() || o.images_dir.empty()) {
    return InvalidArgumentError("--overlay needs --features (the query keypoints) and --images");
  }
  CPFLOC_ASSIGN_OR_RETURN(const auto source, QuerySource::Open(o.features_path));
  colmap::QueryEntry entry;
  entry.name = o.overlay_query;
  CPFLOC_ASSIGN_OR_RETURN(const Query query, source->Load(entry));
  const std::string caption = o.overlay_query + (diagnostics.success ? "" : " (not localized)");
  return eval::WriteMatchOverlay(o.images_dir + "/" + o.overlay_query, query.keypoints_xy,
                                 diagnostics.inlier_query_indices, caption, png_path);
}

}  // namespace

int RunEvalCommand(const EvalCommandOptions& o) {
  if (o.results_paths.empty()) return Fail(InvalidArgumentError("--results: none given"));
  if (!o.labels.empty() && o.labels.size() != o.results_paths.size()) {
    return Fail(InvalidArgumentError("--label given " + std::to_string(o.labels.size()) +
                                     " times for " + std::to_string(o.results_paths.size()) +
                                     " --results files"));
  }
  if (o.diagnostics_paths.size() > o.results_paths.size()) {
    return Fail(InvalidArgumentError("--diagnostics given " +
                                     std::to_string(o.diagnostics_paths.size()) + " times for " +
                                     std::to_string(o.results_paths.size()) + " --results files"));
  }
  const auto references = colmap::ReadPoseFile(o.reference_path);
  if (!references.ok()) return Fail(references.status());
  std::vector<std::string> query_names;
  if (!o.queries_path.empty()) {
    const auto queries = colmap::ReadQueryList(o.queries_path);
    if (!queries.ok()) return Fail(queries.status());
    for (const auto& q : *queries) query_names.push_back(q.name);
  }
  std::optional<uint64_t> model_bytes;
  if (!o.model_path.empty()) {
    ModelOpenOptions open_options;
    open_options.verify_checksums = false;
    const auto model = Model::Open(o.model_path, open_options);
    if (!model.ok()) return Fail(model.status());
    model_bytes = (*model)->file_size();
  }
  eval::EvaluationOptions options;
  options.min_inliers = o.min_inliers;

  std::vector<eval::EvaluationReport> reports;
  std::vector<std::map<std::string, eval::QueryDiagnostics>> all_diagnostics(o.results_paths.size());
  for (size_t i = 0; i < o.results_paths.size(); ++i) {
    const auto results = eval::ReadResultsFile(o.results_paths[i]);
    if (!results.ok()) return Fail(results.status());
    const std::map<std::string, eval::QueryDiagnostics>* diagnostics = nullptr;
    if (i < o.diagnostics_paths.size() && !o.diagnostics_paths[i].empty()) {
      auto read = eval::ReadDiagnosticsFile(o.diagnostics_paths[i]);
      if (!read.ok()) return Fail(read.status());
      all_diagnostics[i] = std::move(read).value();
      diagnostics = &all_diagnostics[i];
    }
    auto report = eval::Evaluate(*results, *references, diagnostics, query_names, options,
                                 o.results_paths[i]);
    if (!report.ok()) return Fail(report.status());
    report->label = o.labels.empty() ? std::filesystem::path(o.results_paths[i]).filename().string()
                                     : o.labels[i];
    report->model_bytes = model_bytes;
    reports.push_back(std::move(report).value());
  }

  std::vector<std::string> written;
  if (!o.plots_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(o.plots_dir, ec);
    if (ec) return Fail(FailedPreconditionError("cannot create --plots folder '" + o.plots_dir + "': " + ec.message()));
    std::vector<eval::ErrorCurve> curves;
    for (const auto& r : reports) {
      eval::ErrorCurve curve{r.label, {}};
      for (const auto& q : r.queries) curve.position_errors_m.push_back(q.position_m);
      curves.push_back(std::move(curve));
    }
    const std::string curve_path = o.plots_dir + "/cumulative_position_error.png";
    if (Status s = eval::WriteCumulativeErrorPlot(curves, {}, curve_path); !s.ok()) return Fail(s);
    written.push_back(curve_path);
  }
  if (!o.overlay_query.empty()) {
    if (o.plots_dir.empty()) return Fail(InvalidArgumentError("--overlay needs --plots DIR"));
    if (all_diagnostics.empty() || o.diagnostics_paths.empty()) {
      return Fail(InvalidArgumentError("--overlay needs --diagnostics of the first --results (the inlier keypoint indices)"));
    }
    const auto it = all_diagnostics[0].find(o.overlay_query);
    if (it == all_diagnostics[0].end()) {
      return Fail(NotFoundError("--overlay: query '" + o.overlay_query + "' is not in " +
                                o.diagnostics_paths[0]));
    }
    const std::string overlay_path =
        o.plots_dir + "/overlay_" + std::filesystem::path(o.overlay_query).stem().string() + ".png";
    if (Status s = WriteOverlay(o, it->second, overlay_path); !s.ok()) return Fail(s);
    written.push_back(overlay_path);
  }

  if (o.json) {
    nlohmann::json j = nlohmann::json::array();
    for (const auto& r : reports) j.push_back(eval::RenderEvaluationJson(r));
    nlohmann::json out = {{"evaluations", j}, {"plots", written}};
    std::printf("%s\n", out.dump(2).c_str());
    return 0;
  }
  for (const auto& r : reports) std::printf("%s\n", eval::RenderEvaluationText(r, o.per_query).c_str());
  if (reports.size() > 1) std::printf("%s", eval::RenderComparisonTable(reports).c_str());
  for (const auto& path : written) std::printf("wrote %s\n", path.c_str());
  return 0;
}

}  // namespace cpfloc
