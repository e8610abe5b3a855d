// `cpfloc localize`: a query list through the localizer, results in the benchmark format.
#pragma once

#include <string>
#include <vector>

#include "pipeline/localizer_options.h"

namespace cpfloc {

struct LocalizeCommandOptions {
  std::string model_path;
  std::string queries_path;   // hloc list: name [MODEL w h params...]
  std::string features_path;  // COLMAP-schema database or folder of images
  std::string out_path;       // name qw qx qy qz tx ty tz (world->camera)
  std::string diagnostics_path;  // optional JSON lines, one per query
  std::string priors_path;       // optional: name x y z radius_m [qw qx qy qz max_deg]
  bool no_prior_fallback = false;  // a failed prior-restricted attempt is not retried globally
  std::string preset = "dubrovnik";
  std::string focal = "known";  // known | unknown
  int threads = 1;
  bool verify_checksums = true;  // --no-verify-checksums skips the CRC pass (trusted files)
  // Ablations and beyond-the-paper switches.
  bool baseline_voting = false;
  bool no_qsr = false;
  bool no_pfl = false;
  bool local_optimization = false;
  bool no_refine = false;        // the paper's plain final RANSAC pose
  bool center_principal_point = false;  // unknown focal: ignore the list's principal point
  // Unknown focal (0: unset): a focal prior (px, relative 1-sigma) and a focal range (px).
  double focal_prior_px = 0.0;
  double focal_prior_relative_sigma = 0.0;
  double min_focal_px = 0.0;
  double max_focal_px = 0.0;
  uint32_t coarse_probes = 0;  // 0: the preset's
  std::vector<std::string> parameters;  // NAME=VALUE overrides, applied after the preset
};

int RunLocalizeCommand(const LocalizeCommandOptions& options);

// The LocalizerOptions a LocalizeCommandOptions describes (preset + switches).
StatusOr<LocalizerOptions> MakeLocalizerOptions(const LocalizeCommandOptions& options);

}  // namespace cpfloc
