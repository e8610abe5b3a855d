#include "tools/localize_command.h"

#include <spdlog/spdlog.h>

#include <atomic>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <thread>

#include "colmap/query_list.h"
#include "features/query_source.h"
#include "pipeline/localizer.h"
#include "pipeline/option_overrides.h"
#include "pipeline/prior_file.h"
#include "pipeline/result_json.h"
#include "util/progress.h"

namespace cpfloc {

StatusOr<LocalizerOptions> MakeLocalizerOptions(const LocalizeCommandOptions& o) {
  CPFLOC_ASSIGN_OR_RETURN(LocalizerOptions options, LocalizerOptions::Preset(o.preset));
  if (o.focal == "known") options.focal_mode = FocalMode::kKnown;
  else if (o.focal == "unknown") options.focal_mode = FocalMode::kUnknown;
  else if (o.focal == "auto") options.focal_mode = FocalMode::kAuto;
  else return InvalidArgumentError("--focal is '" + o.focal + "'; use known, unknown or auto");
  // The switches change the preset only where given (the paper preset has no refinement).
  if (o.baseline_voting) options.cascade.baseline_voting = true;
  if (o.no_qsr) options.cascade.spatial_reconfiguration = false;
  if (o.no_pfl) options.pose.principal_focal_length = false;
  if (o.local_optimization) options.pose.local_optimization = true;
  if (o.no_refine) options.pose.refine_final_pose = false;
  if (o.center_principal_point) options.principal_point = UnknownFocalPrincipalPoint::kImageCenter;
  if (o.coarse_probes != 0) options.coarse_probes = o.coarse_probes;
  if (o.no_prior_fallback) options.prior.fallback_to_global = false;
  options.pose.focal_prior_px = o.focal_prior_px;
  options.pose.focal_prior_relative_sigma = o.focal_prior_relative_sigma;
  options.pose.min_focal_px = o.min_focal_px;
  options.pose.max_focal_px = o.max_focal_px;
  for (const std::string& assignment : o.parameters) {
    CPFLOC_RETURN_IF_ERROR(ApplyOptionOverride(assignment, &options).WithContext("--param"));
  }
  CPFLOC_RETURN_IF_ERROR(options.Validate());
  return options;
}

namespace {

struct QueryOutcome {
  bool done = false;
  Status status;  // an error loading or validating the query
  LocalizationResult result;
};

int Fail(const Status& status) {
  std::fprintf(stderr, "cpfloc localize: %s\n", status.ToString().c_str());
  return 1;
}

}  // namespace

int RunLocalizeCommand(const LocalizeCommandOptions& o) {
  if (o.parameters.size() == 1 && o.parameters[0] == "list") {
    for (const auto& [name, description] : OptionOverrideNames()) {
      std::printf("  %-30s %s\n", name.c_str(), description.c_str());
    }
    return 0;
  }
  const auto options = MakeLocalizerOptions(o);
  if (!options.ok()) return Fail(options.status());
  if (o.threads < 1 || o.threads > 256) {
    return Fail(InvalidArgumentError("--threads is " + std::to_string(o.threads) + "; must be in [1, 256]"));
  }
  ModelOpenOptions open_options;
  // The image -> point index serves the priors' step-2 slack only.
  open_options.build_image_point_index = !o.priors_path.empty();
  open_options.verify_checksums = o.verify_checksums;
  auto model = Model::Open(o.model_path, open_options);
  if (!model.ok()) return Fail(model.status());
  auto localizer = Localizer::Create(*model, *options);
  if (!localizer.ok()) return Fail(localizer.status());
  auto queries = colmap::ReadQueryList(o.queries_path);
  if (!queries.ok()) return Fail(queries.status());
  auto source = QuerySource::Open(o.features_path);
  if (!source.ok()) return Fail(source.status());
  std::unordered_map<std::string, LocationPrior> priors;
  if (!o.priors_path.empty()) {
    auto read = ReadPriorFile(o.priors_path);
    if (!read.ok()) return Fail(read.status());
    priors = std::move(read).value();
  }

  // Fail before hours of work if the outputs cannot be written.
  for (const std::string& path : {o.out_path + ".tmp", o.diagnostics_path}) {
    if (path.empty()) continue;
    std::ofstream probe(path, std::ios::app);
    if (!probe) return Fail(FailedPreconditionError("cannot write '" + path + "'"));
  }
  std::vector<QueryOutcome> outcomes(queries->size());
  std::atomic<size_t> next{0};
  Progress progress("localizing", queries->size());
  auto worker = [&] {
    for (size_t i = next++; i < queries->size(); i = next++) {
      QueryOutcome& outcome = outcomes[i];
      auto query = (*source)->Load((*queries)[i]);
      if (query.ok()) {
        if (const auto prior = priors.find((*queries)[i].name); prior != priors.end()) {
          query->prior = prior->second;
        }
      }
      if (!query.ok()) {
        outcome.status = query.status();
      } else {
        auto result = (*localizer)->Localize(query->view());
        if (!result.ok()) outcome.status = result.status();
        else outcome.result = std::move(result).value();
      }
      outcome.done = true;
      progress.Advance();
    }
  };
  std::vector<std::thread> workers;
  for (int t = 1; t < o.threads; ++t) workers.emplace_back(worker);
  worker();
  for (auto& w : workers) w.join();
  progress.Finish();

  // Results: a line per query; failed queries as '# FAILED name: reason' comment lines, which
  // pose-file readers skip.
  const std::string tmp = o.out_path + ".tmp";
  {
    std::ofstream out(tmp);
    if (!out) return Fail(FailedPreconditionError("cannot write '" + o.out_path + "'"));
    out << std::setprecision(17);
    for (size_t i = 0; i < outcomes.size(); ++i) {
      const auto& name = (*queries)[i].name;
      const QueryOutcome& oc = outcomes[i];
      if (!oc.status.ok()) {
        out << "# FAILED " << name << ": " << oc.status.ToString() << "\n";
      } else if (!oc.result.success) {
        out << "# FAILED " << name << ": " << oc.result.failure_reason << "\n";
      } else {
        const auto& q = oc.result.cam_from_world_rotation;
        const auto& t = oc.result.cam_from_world_translation;
        out << name << " " << q.w() << " " << q.x() << " " << q.y() << " " << q.z() << " "
            << t.x() << " " << t.y() << " " << t.z() << "\n";
      }
    }
    if (!out.flush()) return Fail(FailedPreconditionError("cannot write '" + o.out_path + "'"));
  }
  std::rename(tmp.c_str(), o.out_path.c_str());

  if (!o.diagnostics_path.empty()) {
    std::ofstream diag(o.diagnostics_path);
    if (!diag) return Fail(FailedPreconditionError("cannot write '" + o.diagnostics_path + "'"));
    for (size_t i = 0; i < outcomes.size(); ++i) {
      nlohmann::json j;
      j["name"] = (*queries)[i].name;
      if (!outcomes[i].status.ok()) {
        j["success"] = false;
        j["error"] = outcomes[i].status.ToString();
      } else {
        j.update(LocalizationResultToJson(outcomes[i].result, true));
      }
      diag << j.dump() << "\n";
    }
  }

  size_t localized = 0;
  std::vector<double> totals;
  for (const auto& oc : outcomes) {
    if (oc.status.ok() && oc.result.success) ++localized;
    if (oc.status.ok()) totals.push_back(oc.result.pose.total_ms);
  }
  std::sort(totals.begin(), totals.end());
  const double median = totals.empty() ? 0.0 : totals[totals.size() / 2];
  std::printf("localized %zu / %zu queries (median %.1f ms per query) -> %s\n", localized,
              outcomes.size(), median, o.out_path.c_str());
  for (size_t i = 0; i < outcomes.size(); ++i) {
    const QueryOutcome& oc = outcomes[i];
    if (!oc.status.ok()) {
      std::printf("  %s: error: %s\n", (*queries)[i].name.c_str(), oc.status.ToString().c_str());
    } else if (!oc.result.success) {
      std::printf("  %s: not localized: %s\n", (*queries)[i].name.c_str(), oc.result.failure_reason.c_str());
    }
  }
  return 0;
}

}  // namespace cpfloc
