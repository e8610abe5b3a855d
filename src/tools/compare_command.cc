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

StatusOr<std::vector<eval::EvaluationReport>> RunAblation(const CompareCommandOptions& o) {
  CPFLOC_ASSIGN_OR_RETURN(const auto work, MakeWorkDir(o.out_dir));
  CPFLOC_ASSIGN_OR_RETURN(const std::shared_ptr<const Model> model, OpenOrBuildModel(o, *work));
  const std::string out_dir = work->temporary ? std::string() : work->path;
  std::vector<MethodVariant> variants = Table6Variants();
  for (MethodVariant& variant : variants) variant.preset = o.preset;
  return RunVariants(o, variants, {"baseline voting", "without QSR", "without PFL", "full method"},
                     {"ablation_baseline_voting", "ablation_no_qsr", "ablation_no_pfl", "ablation_full"},
                     model, nullptr, out_dir);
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
