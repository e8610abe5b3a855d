// `cpfloc eval`: accuracy of result files against reference poses, with optional plots.
#pragma once

#include <string>
#include <vector>

namespace cpfloc {

struct EvalCommandOptions {
  std::vector<std::string> results_paths;      // one or more results files (one curve each)
  std::vector<std::string> labels;             // per results file (default: the file name)
  std::vector<std::string> diagnostics_paths;  // per results file, optional (inliers, latency)
  std::string reference_path;                  // name qw qx qy qz tx ty tz
  std::string queries_path;                    // optional query list: the set evaluated
  std::string model_path;                      // optional: its memory is reported
  bool json = false;
  bool per_query = true;
  size_t min_inliers = 12;
  std::string plots_dir;       // cumulative curve (and overlays) as PNG
  std::string overlay_query;   // a query name: match overlay of the first results' diagnostics
  std::string features_path;   // overlay: where the query's keypoints come from
  std::string images_dir;      // overlay: folder holding the query image
};

int RunEvalCommand(const EvalCommandOptions& options);

}  // namespace cpfloc
