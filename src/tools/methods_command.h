// `cpfloc methods`: several method variants (comparison/method_variant.h) on the same queries in
// one process, in one or more focal modes and one or more settings (query sets, or degraded
// versions of one query set), as curve records (JSON lines) and tables.
// `cpfloc curves`: curve records -> one PNG per knob, markdown tables, TSV.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace cpfloc {

struct MethodsCommandOptions {
  std::vector<std::string> method_files;  // --methods FILE (lines: name engine preset [NAME=VALUE...])
  std::vector<std::string> method_lines;  // --method "LINE"
  std::string model_path;                 // compact model
  std::string sparse_dir;                 // map reconstruction + database: the full-descriptor
  std::string database_path;              // baseline is built from them when a method needs it
  // Query sets: --query-dir DIR (queries_with_intrinsics.txt, query_features.db,
  // reference_poses.txt inside), repeatable; or one set by explicit paths.
  std::vector<std::string> query_dirs;
  std::string queries_path, features_path, reference_path;
  std::vector<std::string> focal_modes = {"known"};
  // Labels of the records: the scene, the knob, and its value per setting (one per query set,
  // or one per degradation).
  std::string scene = "scene";
  std::string knob;
  std::vector<double> values;
  // Degradations of one query set: "keep_fraction" or "added_per_keypoint" (values = the
  // parameter; distractor descriptors from --distractors DB).
  std::string degrade;
  // The other degradation, held fixed while --degrade sweeps one (e.g. keep 6 % of the keypoints
  // and sweep the added distractors): 1 and 0 leave it off.
  double fixed_keep_fraction = 1.0;
  double fixed_added_per_keypoint = 0.0;
  std::string distractors_path;
  uint64_t degradation_seed = 1;
  bool stage_analysis = false;      // per-stage correct-match counts of the CPF methods
  double correct_threshold_px = 4;  // a match is correct within this of the reference projection
  std::string records_path;         // curve records appended here (JSON lines)
  std::string out_dir;              // per setting / focal / method results and diagnostics
};

int RunMethodsCommand(const MethodsCommandOptions& options);

struct CurvesCommandOptions {
  std::vector<std::string> records_paths;
  std::string out_dir;
};

int RunCurvesCommand(const CurvesCommandOptions& options);

}  // namespace cpfloc
