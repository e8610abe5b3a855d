#include "comparison/method_variant.h"

#include <cstdlib>
#include <fstream>
#include <set>
#include <sstream>

#include "pipeline/option_overrides.h"

namespace cpfloc {
namespace {

constexpr std::string_view kBaselineRatio = "baseline_ratio";

bool ValidName(std::string_view name) {
  if (name.empty()) return false;
  for (char c : name) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '_' || c == '.' || c == '+' || c == '-';
    if (!ok) return false;
  }
  return true;
}

std::vector<std::string> Tokens(std::string_view line) {
  std::vector<std::string> tokens;
  std::istringstream in{std::string(line)};
  for (std::string token; in >> token;) tokens.push_back(token);
  return tokens;
}

}  // namespace

const char* MethodEngineName(MethodEngine engine) {
  return engine == MethodEngine::kCpf ? "cpf" : "full_descriptors";
}

StatusOr<ResolvedMethodOptions> ResolveMethodOptions(const MethodVariant& variant, FocalMode focal) {
  const std::string context = "method '" + variant.name + "'";
  ResolvedMethodOptions resolved;
  auto preset = LocalizerOptions::Preset(variant.preset);
  if (!preset.ok()) return preset.status().WithContext(context);
  resolved.localizer = std::move(preset).value();
  resolved.localizer.focal_mode = focal;
  for (const std::string& assignment : variant.overrides) {
    const size_t eq = assignment.find('=');
    if (eq != std::string::npos && std::string_view(assignment).substr(0, eq) == kBaselineRatio) {
      if (variant.engine != MethodEngine::kFullDescriptors) {
        return InvalidArgumentError(context + ": baseline_ratio applies to full_descriptors only");
      }
      const std::string value = assignment.substr(eq + 1);
      char* end = nullptr;
      const double ratio = std::strtod(value.c_str(), &end);
      if (value.empty() || end != value.c_str() + value.size() || !(ratio > 0.0 && ratio <= 1.0)) {
        return InvalidArgumentError(context + ": baseline_ratio is '" + value + "'; must be in (0, 1]");
      }
      resolved.baseline_ratio = ratio;
      continue;
    }
    const Status status = ApplyOptionOverride(assignment, &resolved.localizer);
    if (!status.ok()) return status.WithContext(context);
  }
  const Status valid = resolved.localizer.Validate();
  if (!valid.ok()) return valid.WithContext(context);
  return resolved;
}

StatusOr<MethodVariant> ParseMethodVariant(std::string_view line) {
  const std::vector<std::string> tokens = Tokens(line);
  if (tokens.size() < 3) {
    return InvalidArgumentError("method line '" + std::string(line) +
                                "' needs at least: name engine preset [NAME=VALUE ...]");
  }
  MethodVariant variant;
  variant.name = tokens[0];
  if (!ValidName(variant.name)) {
    return InvalidArgumentError("method name '" + variant.name +
                                "' may only hold letters, digits and _ . + -");
  }
  if (tokens[1] == "cpf") {
    variant.engine = MethodEngine::kCpf;
  } else if (tokens[1] == "full_descriptors") {
    variant.engine = MethodEngine::kFullDescriptors;
  } else {
    return InvalidArgumentError("method '" + variant.name + "': engine is '" + tokens[1] +
                                "'; use cpf or full_descriptors");
  }
  variant.preset = tokens[2];
  variant.overrides.assign(tokens.begin() + 3, tokens.end());
  // Check now (either focal mode resolves the same names).
  CPFLOC_ASSIGN_OR_RETURN(const ResolvedMethodOptions checked,
                          ResolveMethodOptions(variant, FocalMode::kAuto));
  (void)checked;
  return variant;
}

StatusOr<std::vector<MethodVariant>> ParseMethodVariants(std::string_view text,
                                                         const std::string& source_name) {
  std::vector<MethodVariant> variants;
  std::set<std::string> names;
  std::istringstream in{std::string(text)};
  int line_number = 0;
  for (std::string line; std::getline(in, line);) {
    ++line_number;
    const size_t hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    if (Tokens(line).empty()) continue;
    const std::string where = source_name + ":" + std::to_string(line_number);
    auto variant = ParseMethodVariant(line);
    if (!variant.ok()) return variant.status().WithContext(where);
    if (!names.insert(variant->name).second) {
      return InvalidArgumentError(where + ": method name '" + variant->name + "' used twice");
    }
    variants.push_back(std::move(variant).value());
  }
  if (variants.empty()) return InvalidArgumentError(source_name + ": no method lines");
  return variants;
}

StatusOr<std::vector<MethodVariant>> ReadMethodVariants(const std::string& path) {
  std::ifstream in(path);
  if (!in) return NotFoundError("cannot read methods file '" + path + "'");
  std::stringstream text;
  text << in.rdbuf();
  return ParseMethodVariants(text.str(), path);
}

std::string FormatMethodVariant(const MethodVariant& variant) {
  std::string line = variant.name + " " + MethodEngineName(variant.engine) + " " + variant.preset;
  for (const std::string& assignment : variant.overrides) line += " " + assignment;
  return line;
}

std::vector<MethodVariant> Table6Variants() {
  const MethodEngine cpf = MethodEngine::kCpf;
  return {
      {"baseline_voting", cpf, "dubrovnik", {"baseline_voting=true"}},
      {"without_qsr", cpf, "dubrovnik", {"spatial_reconfiguration=false"}},
      {"without_pfl", cpf, "dubrovnik", {"principal_focal_length=false"}},
      {"full", cpf, "dubrovnik", {}},
  };
}

}  // namespace cpfloc
