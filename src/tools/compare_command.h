// `cpfloc compare`: the compact model (CPF) beside the full-descriptor baseline on the same
// queries, memory and accuracy side by side (the paper's Table 5 plus accuracy).
// `cpfloc ablation`: baseline voting, without QSR, without PFL and the full method on the same
// queries (the paper's Table 6 layout).
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "baseline/full_descriptor_model.h"
#include "eval/evaluation.h"
#include "util/status.h"

namespace cpfloc {

struct CompareCommandOptions {
  std::string model_path;     // prebuilt compact model; else built from sparse + database
  std::string sparse_dir;     // COLMAP reconstruction (the baseline always needs it)
  std::string database_path;  // its feature database
  std::string queries_path;   // query list (with intrinsics for --focal known)
  std::string features_path;  // query features DB or image folder
  std::string reference_path; // reference poses
  std::string out_dir;        // optional: results + diagnostics files of every method (and the built model)
  std::string preset = "dubrovnik";
  std::string focal = "known";
  uint32_t num_words = 0;     // when building: 0 = automatic
  double ratio = 0.8;         // baseline: Lowe's ratio
  bool json = false;
};

struct ComparisonReport {
  std::string model_path;
  uint64_t compact_bytes = 0;        // the compact model file's size
  FullDescriptorMemory baseline_memory;
  double memory_ratio = 0;           // baseline bytes / compact bytes
  // The inverted files alone (the part the representations differ in): CPF's signatures +
  // entry point ids + word offsets sections vs the baseline's descriptors + ids + offsets.
  uint64_t compact_inverted_file_bytes = 0;
  uint64_t baseline_inverted_file_bytes = 0;
  uint64_t num_entries = 0;          // (point, word) entries, the same in both
  uint32_t num_points = 0;
  eval::EvaluationReport compact;
  eval::EvaluationReport baseline;
};

StatusOr<ComparisonReport> RunComparison(const CompareCommandOptions& options);
int RunCompareCommand(const CompareCommandOptions& options);

// Ablation: the same inputs (model or sparse + database; queries, features, reference, preset,
// focal; --out-dir for result files). The baseline's ratio is unused.
StatusOr<std::vector<eval::EvaluationReport>> RunAblation(const CompareCommandOptions& options);
int RunAblationCommand(const CompareCommandOptions& options);

// One option set of a comparison: the command's preset (or `preset` when not empty), then
// NAME=VALUE overrides (pipeline/option_overrides.h) — a line of the hard benchmarks' method file.
struct OptionVariant {
  std::string label;
  std::string slug;    // file names under --out-dir
  std::string preset;  // empty: the command's --preset
  std::vector<std::string> overrides;
};

// `cpfloc deviations`: our default, the `paper` preset, and each deviation of the default from
// the paper switched back alone (ratio +1, early stopping, MSAC, de-duplication, refinement,
// query probes, the authors' lower median and image distance rule), in each focal mode of
// --focal ("both": known then unknown), in one process. docs/BENCHMARKS.md, "Deviations from
// the paper, measured".
std::vector<OptionVariant> PaperDeviationVariants();
struct DeviationReport {
  std::string focal;
  std::vector<eval::EvaluationReport> variants;  // in PaperDeviationVariants() order
};
StatusOr<std::vector<DeviationReport>> RunDeviations(const CompareCommandOptions& options);
int RunDeviationsCommand(const CompareCommandOptions& options);

}  // namespace cpfloc
