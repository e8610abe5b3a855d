#include "tools/compare_command.h"

#include <spdlog/spdlog.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>

#include "build/model_builder.h"
#include "comparison/method_runner.h"
#include "model/inspect.h"
#include "model/model.h"

namespace cpfloc {
namespace {

// A folder removed when the comparison ends, unless it is the user's --out-dir.
struct WorkDir {
  std::string path;
  bool temporary = false;
  ~WorkDir() {
    std::error_code ec;
    if (temporary) std::filesystem::remove_all(path, ec);
  }
};

StatusOr<std::unique_ptr<WorkDir>> MakeWorkDir(const std::string& out_dir) {
  auto dir = std::make_unique<WorkDir>();
  std::error_code ec;
  if (!out_dir.empty()) {
    dir->path = out_dir;
  } else {
    dir->path = (std::filesystem::temp_directory_path(ec) /
                 ("cpfloc-compare-" + std::to_string(::getpid())))
                    .string();
    dir->temporary = true;
  }
  std::filesystem::create_directories(dir->path, ec);
  if (ec) return FailedPreconditionError("cannot create folder '" + dir->path + "': " + ec.message());
  return dir;
}

BuildOptions MakeBuildOptions(const CompareCommandOptions& o, const std::string& out_path) {
  BuildOptions build;
  build.sparse_dir = o.sparse_dir;
  build.database_path = o.database_path;
  build.out_path = out_path;
  build.num_words = o.num_words;
  return build;
}

// The prebuilt --model, or one built from --sparse / --database into `work`.
StatusOr<std::shared_ptr<const Model>> OpenOrBuildModel(const CompareCommandOptions& o,
                                                        const WorkDir& work) {
  std::string path = o.model_path;
  if (path.empty()) {
    if (o.sparse_dir.empty() || o.database_path.empty()) {
      return InvalidArgumentError("give --model, or --sparse and --database to build one");
    }
    path = work.path + "/model.cpfm";
    spdlog::info("building the compact model into {}", path);
    CPFLOC_ASSIGN_OR_RETURN(const BuildReport report, BuildModel(MakeBuildOptions(o, path)));
    (void)report;
  }
  ModelOpenOptions open_options;
  open_options.verify_checksums = o.model_path.empty() ? false : true;
  return Model::Open(path, open_options);
}

// Runs `variants` (in `o.focal`) on the queries, labels the reports and, with an out dir, writes
// each method's results and diagnostics as `<slug>.txt` / `<slug>.jsonl`.
StatusOr<std::vector<eval::EvaluationReport>> RunVariants(
    const CompareCommandOptions& o, const std::vector<MethodVariant>& variants,
    const std::vector<std::string>& labels, const std::vector<std::string>& slugs,
    std::shared_ptr<const Model> model, std::shared_ptr<const FullDescriptorModel> baseline,
    const std::string& out_dir) {
  CPFLOC_ASSIGN_OR_RETURN(const FocalMode focal, ParseFocalMode(o.focal));
  std::vector<std::unique_ptr<MethodLocalizer>> methods;
  std::vector<const MethodLocalizer*> method_pointers;
  for (const MethodVariant& variant : variants) {
    CPFLOC_ASSIGN_OR_RETURN(auto method, MethodLocalizer::Create(variant, focal, model, baseline));
    method_pointers.push_back(method.get());
    methods.push_back(std::move(method));
  }
  CPFLOC_ASSIGN_OR_RETURN(const QuerySet set, LoadQuerySet(o.queries_path, o.features_path, o.reference_path));
  CPFLOC_ASSIGN_OR_RETURN(std::vector<MethodOutcome> outcomes, RunMethods(method_pointers, set));
  std::vector<eval::EvaluationReport> reports;
  for (size_t m = 0; m < outcomes.size(); ++m) {
    if (!out_dir.empty()) CPFLOC_RETURN_IF_ERROR(WriteMethodOutputs(set, outcomes[m], out_dir, slugs[m]));
    outcomes[m].report.label = labels[m];
    reports.push_back(std::move(outcomes[m].report));
  }
  return reports;
}

int Fail(const char* command, const Status& status) {
  std::fprintf(stderr, "cpfloc %s: %s\n", command, status.ToString().c_str());
  return 1;
}

std::string Percent(double part, double whole) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.1f %%", whole > 0 ? 100.0 * part / whole : 0.0);
  return buffer;
}

}  // namespace

StatusOr<ComparisonReport> RunComparison(const CompareCommandOptions& o) {
  if (o.sparse_dir.empty() || o.database_path.empty()) {
    return InvalidArgumentError(
        "compare needs --sparse and --database: the baseline's descriptors come from them");
  }
  CPFLOC_ASSIGN_OR_RETURN(const auto work, MakeWorkDir(o.out_dir));
  CPFLOC_ASSIGN_OR_RETURN(const std::shared_ptr<const Model> model, OpenOrBuildModel(o, *work));
  CPFLOC_ASSIGN_OR_RETURN(const ModelContent content, ReadModelContent(*model));
  spdlog::info("building the full-descriptor baseline with the model's vocabulary");
  CPFLOC_ASSIGN_OR_RETURN(FullDescriptorModel baseline_model,
                          BuildFullDescriptorModel(MakeBuildOptions(o, ""), content));
  auto baseline_shared = std::make_shared<const FullDescriptorModel>(std::move(baseline_model));

  const std::string out_dir = work->temporary ? std::string() : work->path;
  const MethodVariant cpf{"cpf", MethodEngine::kCpf, o.preset, {}};
  const MethodVariant full{"full_descriptors", MethodEngine::kFullDescriptors, o.preset,
                           {"baseline_ratio=" + std::to_string(o.ratio)}};
  CPFLOC_ASSIGN_OR_RETURN(std::vector<eval::EvaluationReport> reports,
                          RunVariants(o, {cpf, full}, {"CPF (compact model)", "full descriptors (baseline)"},
                                      {"cpf", "full_descriptors"}, model, baseline_shared, out_dir));

  ComparisonReport report;
  report.model_path = o.model_path.empty() ? (work->temporary ? "(temporary)" : work->path + "/model.cpfm")
                                           : o.model_path;
  report.compact_bytes = model->file_size();
  report.baseline_memory = baseline_shared->Memory();
  report.memory_ratio = static_cast<double>(report.baseline_memory.total_bytes()) /
                        static_cast<double>(report.compact_bytes);
  report.num_entries = model->num_entries();
  for (const ModelSectionInfo& section : model->sections()) {
    if (section.name == "entry_signatures" || section.name == "entry_point_ids" ||
        section.name == "word_entry_offsets") {
      report.compact_inverted_file_bytes += section.bytes;
    }
  }
  report.baseline_inverted_file_bytes = report.baseline_memory.descriptor_bytes +
                                        report.baseline_memory.entry_point_id_bytes +
                                        report.baseline_memory.word_offset_bytes;
  report.num_points = model->num_points();
  report.compact = std::move(reports[0]);
  report.baseline = std::move(reports[1]);
  report.compact.model_bytes = report.compact_bytes;
  report.baseline.model_bytes = report.baseline_memory.total_bytes();
  return report;
}

int RunCompareCommand(const CompareCommandOptions& o) {
  const auto report = RunComparison(o);
  if (!report.ok()) return Fail("compare", report.status());
  const ComparisonReport& r = *report;
  const FullDescriptorMemory& b = r.baseline_memory;
  if (o.json) {
    nlohmann::json j;
    j["model"] = r.model_path;
    j["num_points"] = r.num_points;
    j["num_entries"] = r.num_entries;
    j["memory"] = {{"compact_bytes", r.compact_bytes},
                   {"baseline_bytes", b.total_bytes()},
                   {"ratio", r.memory_ratio},
                   {"compact_inverted_file_bytes", r.compact_inverted_file_bytes},
                   {"baseline_inverted_file_bytes", r.baseline_inverted_file_bytes},
                   {"baseline_breakdown",
                    {{"vocabulary", b.vocabulary_bytes},
                     {"descriptors", b.descriptor_bytes},
                     {"entry_point_ids", b.entry_point_id_bytes},
                     {"word_offsets", b.word_offset_bytes},
                     {"points", b.point_bytes}}}};
    j["compact"] = eval::RenderEvaluationJson(r.compact);
    j["baseline"] = eval::RenderEvaluationJson(r.baseline);
    std::printf("%s\n", j.dump(2).c_str());
    return 0;
  }
  std::printf("memory (%u points, %llu (point, word) entries):\n", r.num_points,
              static_cast<unsigned long long>(r.num_entries));
  std::printf("  %-30s %14s %12s\n", "representation", "bytes", "size");
  std::printf("  %-30s %14llu %12s\n", "CPF compact model (file)",
              static_cast<unsigned long long>(r.compact_bytes), FormatBytes(r.compact_bytes).c_str());
  std::printf("  %-30s %14llu %12s\n", "full descriptors (baseline)",
              static_cast<unsigned long long>(b.total_bytes()), FormatBytes(b.total_bytes()).c_str());
  std::printf("    %-28s %14llu %12s\n", "of which descriptors",
              static_cast<unsigned long long>(b.descriptor_bytes), Percent(b.descriptor_bytes, b.total_bytes()).c_str());
  std::printf("  memory ratio baseline / CPF: %.2f (whole representations)\n", r.memory_ratio);
  std::printf("  inverted file alone: CPF %s, baseline %s, ratio %.2f (the vocabulary, the same in both, dominates small maps)\n\n",
              FormatBytes(r.compact_inverted_file_bytes).c_str(),
              FormatBytes(r.baseline_inverted_file_bytes).c_str(),
              r.compact_inverted_file_bytes == 0 ? 0.0
                  : static_cast<double>(r.baseline_inverted_file_bytes) / r.compact_inverted_file_bytes);
  std::printf("%s", eval::RenderComparisonTable({r.compact, r.baseline}).c_str());
  if (!o.out_dir.empty()) std::printf("\nresults and diagnostics written to %s\n", o.out_dir.c_str());
  return 0;
}

namespace {

// OptionVariants (CPF on the compact model, the command's preset unless the variant names one)
// through the methods runner, interleaved query by query, in `focal`.
StatusOr<std::vector<eval::EvaluationReport>> RunOptionVariants(const CompareCommandOptions& o,
                                                                const std::string& focal,
                                                                std::span<const OptionVariant> variants,
                                                                const std::shared_ptr<const Model>& model,
                                                                const std::string& out_dir) {
  CompareCommandOptions in_focal = o;
  in_focal.focal = focal;
  std::vector<MethodVariant> methods;
  std::vector<std::string> labels, slugs;
  for (const OptionVariant& v : variants) {
    methods.push_back({v.slug, MethodEngine::kCpf, v.preset.empty() ? o.preset : v.preset, v.overrides});
    labels.push_back(v.label);
    slugs.push_back(v.slug);
  }
  return RunVariants(in_focal, methods, labels, slugs, model, nullptr, out_dir);
}

}  // namespace

StatusOr<std::vector<eval::EvaluationReport>> RunAblation(const CompareCommandOptions& o) {
  CPFLOC_ASSIGN_OR_RETURN(const auto work, MakeWorkDir(o.out_dir));
  CPFLOC_ASSIGN_OR_RETURN(const std::shared_ptr<const Model> model, OpenOrBuildModel(o, *work));
  const OptionVariant variants[] = {
      {"baseline voting", "ablation_baseline_voting", "", {"baseline_voting=true"}},
      {"without QSR", "ablation_no_qsr", "", {"spatial_reconfiguration=false"}},
      {"without PFL", "ablation_no_pfl", "", {"principal_focal_length=false"}},
      {"full method", "ablation_full", "", {}},
  };
  return RunOptionVariants(o, o.focal, variants, model, work->temporary ? std::string() : work->path);
}

std::vector<OptionVariant> PaperDeviationVariants() {
  // Each deviation of our default from the paper, switched back to the paper alone; the names
  // are those of the method file of scripts/hard_benchmarks.sh (configs/hard_benchmark_methods.txt).
  return {
      {"ours (default)", "ours", "", {}},
      {"paper preset", "paper", "paper", {}},
      {"paper ratio test (no +1)", "paper_ratio_test", "", {"ratio_test_offset=false"}},
      {"fixed alpha (paper's)", "fixed_alpha", "", {"min_feature_confident=0"}},
      {"step 10 on M^d(k1) (paper's)", "step10_visibility_pool", "", {"geometry_filter_whole_pool=false"}},
      {"retry aux cap 1000", "retry_aux_cap_1000", "", {"lowered_alpha_auxiliary_ransac_iterations=0"}},
      {"retry P4Pf only (no focal grid)", "retry_no_focal_grid", "", {"lowered_alpha_focal_grid_step=0"}},
      {"no early stopping", "no_early_stopping", "", {"ransac_confidence=1"}},
      {"most inliers, not MSAC", "most_inliers", "", {"msac_scoring=false"}},
      {"no de-duplication", "no_deduplication", "", {"deduplicate_hypotheses=false"}},
      {"no refinement", "no_refinement", "", {"refine_final_pose=false"}},
      {"query probes 4 (map's)", "query_probes_4", "", {"coarse_probes=4"}},
      {"lower median (authors)", "lower_median", "", {"pfl_lower_median=true"}},
      {"one PFL hyp. per sample", "one_hypothesis_per_sample", "", {"pfl_one_hypothesis_per_sample=true"}},
      {"image distance 24 (authors)", "image_distance_24", "", {"image_distance_threshold=24"}},
      {"paper, every P4Pf root a hyp.", "paper_every_root", "paper", {"pfl_one_hypothesis_per_sample=false"}},
      {"paper, P4Pf on distorted kp.", "paper_distorted_pfl", "paper", {"pfl_undistort_selection=false"}},
      {"P4Pf again, undistorted", "undistorted_pfl", "", {"pfl_undistort_selection=true"}},
      {"paper + our refinement", "paper_refined", "paper", {"refine_final_pose=true"}},
  };
}

StatusOr<std::vector<DeviationReport>> RunDeviations(const CompareCommandOptions& o) {
  std::vector<std::string> focals;
  if (o.focal == "both") {
    focals = {"known", "unknown"};
  } else {
    focals = {o.focal};
  }
  CPFLOC_ASSIGN_OR_RETURN(const auto work, MakeWorkDir(o.out_dir));
  CPFLOC_ASSIGN_OR_RETURN(const std::shared_ptr<const Model> model, OpenOrBuildModel(o, *work));
  const std::vector<OptionVariant> variants = PaperDeviationVariants();
  std::vector<DeviationReport> reports;
  for (const std::string& focal : focals) {
    std::string out_dir;
    if (!work->temporary) {
      out_dir = work->path + "/" + focal;
      std::error_code ec;
      std::filesystem::create_directories(out_dir, ec);
      if (ec) return FailedPreconditionError("cannot create folder '" + out_dir + "': " + ec.message());
    }
    DeviationReport report;
    report.focal = focal;
    CPFLOC_ASSIGN_OR_RETURN(report.variants, RunOptionVariants(o, focal, variants, model, out_dir));
    reports.push_back(std::move(report));
  }
  return reports;
}

int RunDeviationsCommand(const CompareCommandOptions& o) {
  const auto reports = RunDeviations(o);
  if (!reports.ok()) return Fail("deviations", reports.status());
  if (o.json) {
    nlohmann::json j = nlohmann::json::array();
    for (const DeviationReport& d : *reports) {
      nlohmann::json variants = nlohmann::json::array();
      for (const auto& r : d.variants) variants.push_back(eval::RenderEvaluationJson(r));
      j.push_back({{"focal", d.focal}, {"variants", variants}});
    }
    std::printf("%s\n", nlohmann::json{{"preset", o.preset}, {"focal_modes", j}}.dump(2).c_str());
    return 0;
  }
  for (const DeviationReport& d : *reports) {
    std::printf("deviations from the paper (focal %s, preset %s):\n", d.focal.c_str(), o.preset.c_str());
    std::printf("  %-30s %9s %10s   %-26s %9s %10s\n", "variant", "localized", "(.25m,2d)",
                "position q25 / q50 / q75", "rot q50", "median ms");
    for (const auto& r : d.variants) {
      const size_t within = r.within_counts.empty() ? 0 : r.within_counts.front();
      std::printf("  %-30s %4zu / %-3zu %4zu / %-3zu   %8s %8s %8s %9s %10.1f\n", r.label.c_str(),
                  r.num_localized, r.num_queries, within, r.num_queries,
                  eval::FormatMetres(r.position_m.q25).c_str(),
                  eval::FormatMetres(r.position_m.q50).c_str(),
                  eval::FormatMetres(r.position_m.q75).c_str(),
                  eval::FormatDegrees(r.rotation_deg.q50).c_str(), r.median_total_ms);
    }
    std::printf("\n");
  }
  return 0;
}

int RunAblationCommand(const CompareCommandOptions& o) {
  const auto reports = RunAblation(o);
  if (!reports.ok()) return Fail("ablation", reports.status());
  if (o.json) {
    nlohmann::json j = nlohmann::json::array();
    for (const auto& r : *reports) j.push_back(eval::RenderEvaluationJson(r));
    std::printf("%s\n", nlohmann::json{{"focal", o.focal}, {"preset", o.preset}, {"variants", j}}.dump(2).c_str());
    return 0;
  }
  std::printf("ablation (focal %s, preset %s):\n%s", o.focal.c_str(), o.preset.c_str(),
              eval::RenderComparisonTable(*reports).c_str());
  return 0;
}

}  // namespace cpfloc
