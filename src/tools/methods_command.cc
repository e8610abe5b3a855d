#include "tools/methods_command.h"

#include <spdlog/spdlog.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>

#include "baseline/full_descriptor_model.h"
#include "build/build_options.h"
#include "comparison/curve_record.h"
#include "comparison/curve_report.h"
#include "comparison/method_runner.h"
#include "comparison/query_degradation.h"
#include "comparison/stage_analysis.h"
#include "model/model.h"
#include "synth/descriptor_source.h"
#include "util/timer.h"

namespace cpfloc {
namespace {

int Fail(const char* command, const Status& status) {
  std::fprintf(stderr, "cpfloc %s: %s\n", command, status.ToString().c_str());
  return 1;
}

StatusOr<std::vector<MethodVariant>> CollectVariants(const MethodsCommandOptions& o) {
  std::vector<MethodVariant> variants;
  for (const std::string& path : o.method_files) {
    CPFLOC_ASSIGN_OR_RETURN(std::vector<MethodVariant> from_file, ReadMethodVariants(path));
    variants.insert(variants.end(), from_file.begin(), from_file.end());
  }
  for (const std::string& line : o.method_lines) {
    CPFLOC_ASSIGN_OR_RETURN(MethodVariant variant, ParseMethodVariant(line));
    variants.push_back(std::move(variant));
  }
  if (variants.empty()) return InvalidArgumentError("give --methods FILE or --method LINE");
  for (size_t a = 0; a < variants.size(); ++a) {
    for (size_t b = a + 1; b < variants.size(); ++b) {
      if (variants[a].name == variants[b].name) {
        return InvalidArgumentError("method name '" + variants[a].name + "' given twice");
      }
    }
  }
  return variants;
}

struct Setting {
  double value = 0;
  QuerySet set;
};

// The settings of the run: each --query-dir (values paired by order), the degradations of one
// query set, or one query set.
StatusOr<std::vector<Setting>> LoadSettings(const MethodsCommandOptions& o) {
  std::vector<Setting> settings;
  std::vector<std::array<std::string, 3>> sources;
  for (const std::string& dir : o.query_dirs) {
    sources.push_back({dir + "/queries_with_intrinsics.txt", dir + "/query_features.db",
                       dir + "/reference_poses.txt"});
  }
  if (!o.queries_path.empty() || !o.features_path.empty() || !o.reference_path.empty()) {
    if (o.queries_path.empty() || o.features_path.empty() || o.reference_path.empty()) {
      return InvalidArgumentError("--queries, --features and --reference go together");
    }
    sources.push_back({o.queries_path, o.features_path, o.reference_path});
  }
  if (sources.empty()) return InvalidArgumentError("give --query-dir DIR or --queries/--features/--reference");
  if (!o.degrade.empty()) {
    if (sources.size() != 1) {
      return InvalidArgumentError("--degrade works on one query set; " + std::to_string(sources.size()) + " given");
    }
    if (o.degrade != "keep_fraction" && o.degrade != "added_per_keypoint") {
      return InvalidArgumentError("--degrade is '" + o.degrade + "'; use keep_fraction or added_per_keypoint");
    }
    if (o.values.empty()) return InvalidArgumentError("--degrade needs --values");
    if (o.degrade == "keep_fraction" && o.fixed_keep_fraction != 1.0) {
      return InvalidArgumentError("--keep-fraction is fixed while --degrade keep_fraction sweeps it; give one");
    }
    if (o.degrade == "added_per_keypoint" && o.fixed_added_per_keypoint != 0.0) {
      return InvalidArgumentError(
          "--added-per-keypoint is fixed while --degrade added_per_keypoint sweeps it; give one");
    }
    std::unique_ptr<synth::DescriptorSource> distractors;
    if (o.degrade == "added_per_keypoint" || o.fixed_added_per_keypoint != 0.0) {
      if (o.distractors_path.empty()) {
        return InvalidArgumentError("added keypoints (--degrade added_per_keypoint or --added-per-keypoint) need --distractors DATABASE");
      }
      CPFLOC_ASSIGN_OR_RETURN(synth::DescriptorSource source,
                              synth::LoadDescriptorSource(o.distractors_path, o.degradation_seed));
      distractors = std::make_unique<synth::DescriptorSource>(std::move(source));
    }
    const auto& s = sources.front();
    CPFLOC_ASSIGN_OR_RETURN(const QuerySet base, LoadQuerySet(s[0], s[1], s[2]));
    for (double value : o.values) {
      QueryDegradation degradation;
      degradation.seed = o.degradation_seed;
      degradation.keep_fraction = o.fixed_keep_fraction;
      degradation.added_per_keypoint = o.fixed_added_per_keypoint;
      (o.degrade == "keep_fraction" ? degradation.keep_fraction : degradation.added_per_keypoint) = value;
      CPFLOC_RETURN_IF_ERROR(degradation.Validate().WithContext("--values"));
      Setting setting;
      setting.value = value;
      setting.set.entries = base.entries;
      setting.set.references = base.references;
      for (size_t i = 0; i < base.queries.size(); ++i) {
        CPFLOC_ASSIGN_OR_RETURN(Query q, DegradeQuery(base.queries[i], degradation, distractors.get(), i));
        setting.set.queries.push_back(std::move(q));
      }
      settings.push_back(std::move(setting));
    }
    return settings;
  }
  if (!o.values.empty() && o.values.size() != sources.size()) {
    return InvalidArgumentError(std::to_string(o.values.size()) + " --values for " +
                                std::to_string(sources.size()) + " query sets; give one per set");
  }
  for (size_t i = 0; i < sources.size(); ++i) {
    Setting setting;
    setting.value = o.values.empty() ? 0.0 : o.values[i];
    CPFLOC_ASSIGN_OR_RETURN(setting.set, LoadQuerySet(sources[i][0], sources[i][1], sources[i][2]));
    settings.push_back(std::move(setting));
  }
  return settings;
}

// Stage analysis of one CPF method over a query set (its localization results given).
StatusOr<StageSummary> AnalyzeStages(StageAnalyzer& analyzer, const QuerySet& set,
                                     const MethodOutcome& outcome, size_t min_inliers) {
  std::map<std::string, const colmap::NamedPose*> references;
  for (const auto& pose : set.references) references[pose.name] = &pose;
  std::vector<StageAnalysis> analyses;
  for (size_t i = 0; i < set.queries.size(); ++i) {
    const auto it = references.find(set.entries[i].name);
    if (it == references.end()) {
      return InvalidArgumentError("query " + set.entries[i].name + " has no reference pose");
    }
    CPFLOC_ASSIGN_OR_RETURN(StageAnalysis analysis,
                            analyzer.Analyze(set.queries[i].view(), it->second->cam_from_world_rotation,
                                             it->second->cam_from_world_translation, outcome.results[i]));
    analyses.push_back(analysis);
  }
  return SummarizeStages(analyses, min_inliers);
}

Status RunMethodsSweep(const MethodsCommandOptions& o) {
  CPFLOC_ASSIGN_OR_RETURN(const std::vector<MethodVariant> variants, CollectVariants(o));
  std::vector<FocalMode> focals;
  for (const std::string& name : o.focal_modes) {
    CPFLOC_ASSIGN_OR_RETURN(const FocalMode focal, ParseFocalMode(name));
    focals.push_back(focal);
  }
  if (focals.empty()) return InvalidArgumentError("--focal: give known and/or unknown");
  if (o.model_path.empty()) return InvalidArgumentError("--model is required");
  CPFLOC_ASSIGN_OR_RETURN(std::shared_ptr<const Model> model, Model::Open(o.model_path));
  std::shared_ptr<const FullDescriptorModel> baseline;
  for (const MethodVariant& variant : variants) {
    if (variant.engine != MethodEngine::kFullDescriptors || baseline != nullptr) continue;
    if (o.sparse_dir.empty() || o.database_path.empty()) {
      return InvalidArgumentError("method '" + variant.name +
                                  "' needs the full-descriptor baseline: give --sparse and --database");
    }
    Timer timer;
    CPFLOC_ASSIGN_OR_RETURN(const ModelContent content, ReadModelContent(*model));
    BuildOptions build;
    build.sparse_dir = o.sparse_dir;
    build.database_path = o.database_path;
    CPFLOC_ASSIGN_OR_RETURN(FullDescriptorModel full, BuildFullDescriptorModel(build, content));
    baseline = std::make_shared<const FullDescriptorModel>(std::move(full));
    spdlog::info("full-descriptor baseline built in {:.1f} s", timer.ElapsedSeconds());
  }
  std::vector<std::unique_ptr<MethodLocalizer>> methods;
  std::vector<std::unique_ptr<StageAnalyzer>> analyzers;  // per method; null when not analysed
  std::vector<const MethodLocalizer*> method_pointers;
  for (FocalMode focal : focals) {
    for (const MethodVariant& variant : variants) {
      CPFLOC_ASSIGN_OR_RETURN(auto method, MethodLocalizer::Create(variant, focal, model, baseline));
      std::unique_ptr<StageAnalyzer> analyzer;
      if (o.stage_analysis && variant.engine == MethodEngine::kCpf) {
        CPFLOC_ASSIGN_OR_RETURN(analyzer, StageAnalyzer::Create(model, method->options(), o.correct_threshold_px));
      }
      method_pointers.push_back(method.get());
      methods.push_back(std::move(method));
      analyzers.push_back(std::move(analyzer));
    }
  }
  CPFLOC_ASSIGN_OR_RETURN(const std::vector<Setting> settings, LoadSettings(o));
  for (const Setting& setting : settings) {
    const CurveSetting label{o.scene, o.knob, setting.value};
    spdlog::info("{} {} = {:g}: {} queries x {} methods", o.scene, o.knob.empty() ? "setting" : o.knob,
                 setting.value, setting.set.queries.size(), method_pointers.size());
    CPFLOC_ASSIGN_OR_RETURN(const std::vector<MethodOutcome> outcomes, RunMethods(method_pointers, setting.set));
    std::vector<CurveRecord> records;
    std::map<std::string, std::vector<eval::EvaluationReport>> reports_by_focal;
    for (size_t m = 0; m < outcomes.size(); ++m) {
      std::optional<StageSummary> stages;
      if (analyzers[m] != nullptr) {
        CPFLOC_ASSIGN_OR_RETURN(stages, AnalyzeStages(*analyzers[m], setting.set, outcomes[m],
                                                      methods[m]->options().pose.min_inliers));
      }
      records.push_back(MakeCurveRecord(label, outcomes[m], stages));
      reports_by_focal[records.back().focal].push_back(outcomes[m].report);
      if (!o.out_dir.empty()) {
        char value[32];
        std::snprintf(value, sizeof(value), "%g", setting.value);
        const std::string dir = o.out_dir + "/" + o.scene + "/" + (o.knob.empty() ? "setting" : o.knob) +
                                "=" + value + "/" + records.back().focal;
        std::error_code ec;
        std::filesystem::create_directories(dir, ec);
        if (ec) return FailedPreconditionError("cannot create '" + dir + "': " + ec.message());
        CPFLOC_RETURN_IF_ERROR(WriteMethodOutputs(setting.set, outcomes[m], dir, records.back().method));
      }
    }
    for (const auto& [focal, reports] : reports_by_focal) {
      std::printf("%s, %s = %g, focal %s:\n%s", o.scene.c_str(), o.knob.empty() ? "setting" : o.knob.c_str(),
                  setting.value, focal.c_str(), eval::RenderComparisonTable(reports).c_str());
    }
    if (o.stage_analysis) {
      for (FocalMode focal : focals) {
        const std::string stages = RenderStageTable(records, setting.value, FocalModeName(focal));
        if (!stages.empty()) std::printf("median correct / total per stage, focal %s:\n%s", FocalModeName(focal), stages.c_str());
      }
    }
    std::fflush(stdout);
    if (!o.records_path.empty()) CPFLOC_RETURN_IF_ERROR(AppendCurveRecords(records, o.records_path));
  }
  return Status::Ok();
}

}  // namespace

int RunMethodsCommand(const MethodsCommandOptions& options) {
  const Status status = RunMethodsSweep(options);
  return status.ok() ? 0 : Fail("methods", status);
}

int RunCurvesCommand(const CurvesCommandOptions& o) {
  std::vector<CurveRecord> records;
  for (const std::string& path : o.records_paths) {
    auto read = ReadCurveRecords(path);
    if (!read.ok()) return Fail("curves", read.status());
    records.insert(records.end(), read->begin(), read->end());
  }
  const auto markdown = WriteCurveReport(records, o.out_dir);
  if (!markdown.ok()) return Fail("curves", markdown.status());
  std::printf("%s", markdown->c_str());
  std::printf("plots, curves.md and curves.tsv written to %s\n", o.out_dir.c_str());
  return 0;
}

}  // namespace cpfloc
