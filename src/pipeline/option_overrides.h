// Named overrides of LocalizerOptions ("hamming_threshold=16"), for the command line and for
// per-request overrides. Every paper parameter has a name here; values are range-checked by
// LocalizerOptions::Validate after all overrides are applied.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "pipeline/localizer_options.h"
#include "util/status.h"

namespace cpfloc {

// InvalidArgument naming the parameter when the name is unknown or the value does not parse.
Status ApplyOptionOverride(std::string_view name, std::string_view value, LocalizerOptions* options);
// "name=value"
Status ApplyOptionOverride(std::string_view assignment, LocalizerOptions* options);

// The names accepted, with a one-line description each.
std::vector<std::pair<std::string, std::string>> OptionOverrideNames();

}  // namespace cpfloc
