// Several localization methods (MethodVariant) on the same queries in one process: one localizer
// per (variant, focal mode), queries interleaved method by method so that every method meets the
// same machine load, each method's results evaluated against the reference poses.
// `cpfloc compare`, `cpfloc ablation` and `cpfloc methods` run on this.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "baseline/full_descriptor_localizer.h"
#include "baseline/full_descriptor_model.h"
#include "colmap/pose_file.h"
#include "colmap/query_list.h"
#include "comparison/method_variant.h"
#include "eval/evaluation.h"
#include "model/model.h"
#include "pipeline/localizer.h"
#include "pipeline/query.h"
#include "util/status.h"

namespace cpfloc {

// Queries with their features loaded, and their reference poses.
struct QuerySet {
  std::vector<colmap::QueryEntry> entries;
  std::vector<Query> queries;  // entries[i]'s features
  std::vector<colmap::NamedPose> references;
};

// Errors name the file (list, features, poses) or the query that cannot be loaded.
StatusOr<QuerySet> LoadQuerySet(const std::string& queries_path, const std::string& features_path,
                                const std::string& reference_path);

// One variant in one focal mode, ready to localize.
class MethodLocalizer {
 public:
  // `baseline` is needed by full_descriptors variants only (an error names the variant when it
  // is missing). coarse_probes and the signature bits are fixed per localizer, so every variant
  // gets its own.
  static StatusOr<std::unique_ptr<MethodLocalizer>> Create(
      const MethodVariant& variant, FocalMode focal, std::shared_ptr<const Model> model,
      std::shared_ptr<const FullDescriptorModel> baseline);

  StatusOr<LocalizationResult> Localize(const QueryView& query) const;

  const MethodVariant& variant() const { return variant_; }
  FocalMode focal() const { return focal_; }
  const LocalizerOptions& options() const { return options_; }
  // The memory of the representation this method localizes in: the compact model file, or the
  // baseline's arrays (FullDescriptorMemory::total_bytes).
  uint64_t model_bytes() const { return model_bytes_; }

 private:
  MethodLocalizer() = default;
  MethodVariant variant_;
  FocalMode focal_ = FocalMode::kAuto;
  LocalizerOptions options_;
  uint64_t model_bytes_ = 0;
  std::unique_ptr<Localizer> cpf_;
  std::unique_ptr<FullDescriptorLocalizer> full_descriptors_;
};

struct MethodOutcome {
  const MethodLocalizer* method = nullptr;
  std::vector<LocalizationResult> results;  // one per query of the set, in its order
  eval::EvaluationReport report;            // label = the variant's name
};

// Localizes every query with every method (query-major: all methods on query 0, then query 1,
// ..., the method going first rotating from query to query, so that latencies compare alike),
// then evaluates each method. A malformed query is an error naming it and the method.
StatusOr<std::vector<MethodOutcome>> RunMethods(const std::vector<const MethodLocalizer*>& methods,
                                                const QuerySet& set);

// `<dir>/<slug>.txt` results (the `cpfloc localize` format) and `<dir>/<slug>.jsonl` diagnostics.
Status WriteMethodOutputs(const QuerySet& set, const MethodOutcome& outcome, const std::string& dir,
                          const std::string& slug);

const char* FocalModeName(FocalMode focal);  // "known", "unknown", "auto"
StatusOr<FocalMode> ParseFocalMode(const std::string& text);

}  // namespace cpfloc
