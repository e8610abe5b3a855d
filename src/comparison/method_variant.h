// A localization method as data: a name, an engine (the CPF localizer or the full-descriptor
// baseline), a preset and NAME=VALUE overrides (pipeline/option_overrides.h), so that benchmarks
// compare variants without code: "no_qsr cpf dubrovnik spatial_reconfiguration=false".
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "pipeline/localizer_options.h"
#include "util/status.h"

namespace cpfloc {

enum class MethodEngine {
  kCpf,              // pipeline/localizer.h on the compact model
  kFullDescriptors,  // baseline/full_descriptor_localizer.h (Active-Search-style, 128-byte means)
};

struct MethodVariant {
  std::string name;  // unique in a set; [A-Za-z0-9_.+-] only (file names, table columns)
  MethodEngine engine = MethodEngine::kCpf;
  std::string preset = "dubrovnik";    // LocalizerOptions::Preset
  std::vector<std::string> overrides;  // NAME=VALUE, applied after the preset, in order
};

// Options of one variant in one focal mode: the preset, the focal mode, then the overrides.
// Besides the LocalizerOptions names, a full_descriptors variant takes `baseline_ratio` (Lowe's
// ratio, FullDescriptorOptions::ratio). Errors name the variant and the override.
struct ResolvedMethodOptions {
  LocalizerOptions localizer;
  double baseline_ratio = 0.8;  // full_descriptors only
};
StatusOr<ResolvedMethodOptions> ResolveMethodOptions(const MethodVariant& variant, FocalMode focal);

// One line: `name engine preset [NAME=VALUE ...]`, whitespace-separated; engine is `cpf` or
// `full_descriptors`. The overrides are checked here (names and values), so a typo fails before
// any work.
StatusOr<MethodVariant> ParseMethodVariant(std::string_view line);
// A file of such lines; '#' starts a comment, blank lines are skipped. Errors name the file and
// line; duplicate names are refused.
StatusOr<std::vector<MethodVariant>> ReadMethodVariants(const std::string& path);
StatusOr<std::vector<MethodVariant>> ParseMethodVariants(std::string_view text,
                                                         const std::string& source_name);

const char* MethodEngineName(MethodEngine engine);
std::string FormatMethodVariant(const MethodVariant& variant);  // the line ParseMethodVariant reads

// The paper's Table 6 on the default preset, in its row order: baseline voting, without QSR,
// without PFL, full method (`cpfloc ablation`).
std::vector<MethodVariant> Table6Variants();

}  // namespace cpfloc
