#include "comparison/method_runner.h"

#include <fstream>
#include <iomanip>
#include <map>

#include "features/query_source.h"
#include "pipeline/result_json.h"
#include "util/progress.h"

namespace cpfloc {

const char* FocalModeName(FocalMode focal) {
  switch (focal) {
    case FocalMode::kKnown: return "known";
    case FocalMode::kUnknown: return "unknown";
    case FocalMode::kAuto: break;
  }
  return "auto";
}

StatusOr<FocalMode> ParseFocalMode(const std::string& text) {
  if (text == "known") return FocalMode::kKnown;
  if (text == "unknown") return FocalMode::kUnknown;
  if (text == "auto") return FocalMode::kAuto;
  return InvalidArgumentError("focal mode is '" + text + "'; use known, unknown or auto");
}

StatusOr<QuerySet> LoadQuerySet(const std::string& queries_path, const std::string& features_path,
                                const std::string& reference_path) {
  QuerySet set;
  CPFLOC_ASSIGN_OR_RETURN(set.entries, colmap::ReadQueryList(queries_path));
  CPFLOC_ASSIGN_OR_RETURN(set.references, colmap::ReadPoseFile(reference_path));
  CPFLOC_ASSIGN_OR_RETURN(const auto source, QuerySource::Open(features_path));
  for (const auto& entry : set.entries) {
    CPFLOC_ASSIGN_OR_RETURN(Query query, source->Load(entry));
    set.queries.push_back(std::move(query));
  }
  return set;
}

StatusOr<std::unique_ptr<MethodLocalizer>> MethodLocalizer::Create(
    const MethodVariant& variant, FocalMode focal, std::shared_ptr<const Model> model,
    std::shared_ptr<const FullDescriptorModel> baseline) {
  if (model == nullptr) return InvalidArgumentError("method '" + variant.name + "': no model");
  CPFLOC_ASSIGN_OR_RETURN(const ResolvedMethodOptions resolved, ResolveMethodOptions(variant, focal));
  std::unique_ptr<MethodLocalizer> method(new MethodLocalizer());
  method->variant_ = variant;
  method->focal_ = focal;
  method->options_ = resolved.localizer;
  if (variant.engine == MethodEngine::kCpf) {
    method->model_bytes_ = model->file_size();
    auto localizer = Localizer::Create(std::move(model), resolved.localizer);
    if (!localizer.ok()) return localizer.status().WithContext("method '" + variant.name + "'");
    method->cpf_ = std::move(localizer).value();
    return method;
  }
  if (baseline == nullptr) {
    return InvalidArgumentError("method '" + variant.name +
                                "' (full_descriptors) needs the full-descriptor model: give the "
                                "map's sparse model and database");
  }
  method->model_bytes_ = baseline->Memory().total_bytes();
  FullDescriptorOptions options;
  options.ratio = resolved.baseline_ratio;
  options.localizer = resolved.localizer;
  auto localizer = FullDescriptorLocalizer::Create(std::move(baseline), options);
  if (!localizer.ok()) return localizer.status().WithContext("method '" + variant.name + "'");
  method->full_descriptors_ = std::move(localizer).value();
  return method;
}

StatusOr<LocalizationResult> MethodLocalizer::Localize(const QueryView& query) const {
  return cpf_ != nullptr ? cpf_->Localize(query) : full_descriptors_->Localize(query);
}

StatusOr<std::vector<MethodOutcome>> RunMethods(const std::vector<const MethodLocalizer*>& methods,
                                                const QuerySet& set) {
  std::vector<MethodOutcome> outcomes(methods.size());
  for (size_t m = 0; m < methods.size(); ++m) {
    outcomes[m].method = methods[m];
    outcomes[m].results.resize(set.queries.size());
  }
  Progress progress("localizing (" + std::to_string(methods.size()) + " methods)",
                    set.queries.size() * methods.size());
  for (size_t i = 0; i < set.queries.size(); ++i) {
    // The first method on a query pays for its cold caches: rotate who goes first.
    for (size_t k = 0; k < methods.size(); ++k) {
      const size_t m = (i + k) % methods.size();
      auto result = methods[m]->Localize(set.queries[i].view());
      if (!result.ok()) {
        return result.status().WithContext("query " + set.entries[i].name + ", method " +
                                           methods[m]->variant().name);
      }
      outcomes[m].results[i] = std::move(result).value();
      progress.Advance();
    }
  }
  progress.Finish();
  std::vector<std::string> names;
  for (const auto& entry : set.entries) names.push_back(entry.name);
  for (MethodOutcome& outcome : outcomes) {
    std::vector<eval::ResultEntry> results;
    std::map<std::string, eval::QueryDiagnostics> diagnostics;
    for (size_t i = 0; i < set.entries.size(); ++i) {
      const LocalizationResult& r = outcome.results[i];
      eval::ResultEntry entry;
      entry.name = names[i];
      entry.localized = r.success;
      entry.failure_reason = r.failure_reason;
      entry.cam_from_world_rotation = r.cam_from_world_rotation;
      entry.cam_from_world_translation = r.cam_from_world_translation;
      results.push_back(std::move(entry));
      eval::QueryDiagnostics d;
      d.name = names[i];
      d.success = r.success;
      d.num_inliers = r.num_inliers;
      d.focal_length = r.focal_length;
      d.total_ms = r.pose.total_ms;
      diagnostics[names[i]] = std::move(d);
    }
    const std::string& label = outcome.method->variant().name;
    CPFLOC_ASSIGN_OR_RETURN(outcome.report,
                            eval::Evaluate(results, set.references, &diagnostics, names,
                                           eval::EvaluationOptions{}, label));
    outcome.report.label = label;
    outcome.report.model_bytes = outcome.method->model_bytes();
  }
  return outcomes;
}

Status WriteMethodOutputs(const QuerySet& set, const MethodOutcome& outcome, const std::string& dir,
                          const std::string& slug) {
  std::ofstream results_file(dir + "/" + slug + ".txt");
  std::ofstream diagnostics_file(dir + "/" + slug + ".jsonl");
  if (!results_file || !diagnostics_file) {
    return FailedPreconditionError("cannot write results into '" + dir + "'");
  }
  results_file << std::setprecision(17);
  for (size_t i = 0; i < set.entries.size(); ++i) {
    const std::string& name = set.entries[i].name;
    const LocalizationResult& r = outcome.results[i];
    if (r.success) {
      const auto& q = r.cam_from_world_rotation;
      const auto& t = r.cam_from_world_translation;
      results_file << name << " " << q.w() << " " << q.x() << " " << q.y() << " " << q.z() << " "
                   << t.x() << " " << t.y() << " " << t.z() << "\n";
    } else {
      results_file << "# FAILED " << name << ": " << r.failure_reason << "\n";
    }
    nlohmann::json j;
    j["name"] = name;
    j.update(LocalizationResultToJson(r, true));
    diagnostics_file << j.dump() << "\n";
  }
  if (!results_file.flush() || !diagnostics_file.flush()) {
    return FailedPreconditionError("cannot write results into '" + dir + "'");
  }
  return Status::Ok();
}

}  // namespace cpfloc
