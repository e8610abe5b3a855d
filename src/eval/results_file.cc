#include "eval/results_file.h"

#include <charconv>
#include <cmath>
#include <fstream>
#include <sstream>
#include <unordered_map>

namespace cpfloc::eval {
namespace {

constexpr double kUnitNormTolerance = 1e-3;
constexpr std::string_view kFailedPrefix = "# FAILED ";

std::string_view Trim(std::string_view s) {
  const size_t begin = s.find_first_not_of(" \t\r");
  if (begin == std::string_view::npos) return {};
  const size_t end = s.find_last_not_of(" \t\r");
  return s.substr(begin, end - begin + 1);
}

std::vector<std::string_view> SplitWhitespace(std::string_view s) {
  std::vector<std::string_view> tokens;
  size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && (s[i] == ' ' || s[i] == '\t')) ++i;
    const size_t begin = i;
    while (i < s.size() && s[i] != ' ' && s[i] != '\t') ++i;
    if (i > begin) tokens.push_back(s.substr(begin, i - begin));
  }
  return tokens;
}

bool ParseFiniteDouble(std::string_view token, double* value) {
  const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), *value);
  return ec == std::errc() && end == token.data() + token.size() && std::isfinite(*value);
}

}  // namespace

StatusOr<std::vector<ResultEntry>> ParseResults(const std::string& contents,
                                                const std::string& path) {
  std::vector<ResultEntry> entries;
  std::unordered_map<std::string, size_t> first_line_of;
  std::istringstream stream(contents);
  std::string raw;
  size_t line_number = 0;
  auto error = [&](const std::string& message) {
    return InvalidArgumentError(path + ":" + std::to_string(line_number) + ": " + message);
  };
  static const char* kFieldNames[] = {"qw", "qx", "qy", "qz", "tx", "ty", "tz"};
  while (std::getline(stream, raw)) {
    ++line_number;
    const std::string_view line = Trim(raw);
    if (line.empty()) continue;
    ResultEntry entry;
    entry.line = line_number;
    if (line.substr(0, kFailedPrefix.size()) == kFailedPrefix) {
      const std::string_view rest = line.substr(kFailedPrefix.size());
      const size_t colon = rest.find(':');
      const std::string_view name = Trim(rest.substr(0, colon));
      if (name.empty() || name.find_first_of(" \t") != std::string_view::npos) {
        return error("'# FAILED' line without a query name (expected '# FAILED name: reason')");
      }
      entry.name = std::string(name);
      entry.localized = false;
      if (colon != std::string_view::npos) entry.failure_reason = std::string(Trim(rest.substr(colon + 1)));
    } else if (line[0] == '#') {
      continue;
    } else {
      const auto tokens = SplitWhitespace(line);
      if (tokens.size() != 8) {
        return error(std::to_string(tokens.size()) +
                     " fields; expected 8: name qw qx qy qz tx ty tz");
      }
      double v[7];
      for (int k = 0; k < 7; ++k) {
        if (!ParseFiniteDouble(tokens[k + 1], &v[k])) {
          return error(std::string(kFieldNames[k]) + " of '" + std::string(tokens[0]) + "' is '" +
                       std::string(tokens[k + 1]) + "', not a finite number");
        }
      }
      const double norm = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2] + v[3] * v[3]);
      if (std::abs(norm - 1.0) > kUnitNormTolerance) {
        return error("quaternion of '" + std::string(tokens[0]) + "' has norm " +
                     std::to_string(norm) + ", not 1 (tolerance " +
                     std::to_string(kUnitNormTolerance) + ")");
      }
      entry.name = std::string(tokens[0]);
      entry.localized = true;
      entry.cam_from_world_rotation = Eigen::Quaterniond(v[0], v[1], v[2], v[3]).normalized();
      entry.cam_from_world_translation = Eigen::Vector3d(v[4], v[5], v[6]);
    }
    const auto [it, inserted] = first_line_of.emplace(entry.name, line_number);
    if (!inserted) {
      return error("query '" + entry.name + "' appears twice (first on line " +
                   std::to_string(it->second) + ")");
    }
    entries.push_back(std::move(entry));
  }
  // Nothing to score is almost always a run that died before writing its results; "0 / 0
  // localized" would pass for a result.
  if (entries.empty()) {
    return InvalidArgumentError("results file '" + path +
                                "' has no results: no pose line (name qw qx qy qz tx ty tz) and "
                                "no '# FAILED name: reason' line");
  }
  return entries;
}

StatusOr<std::vector<ResultEntry>> ReadResultsFile(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  if (!file) return NotFoundError("cannot open results file '" + path + "'");
  std::ostringstream contents;
  contents << file.rdbuf();
  if (file.bad()) return DataLossError("error reading results file '" + path + "'");
  return ParseResults(contents.str(), path);
}

}  // namespace cpfloc::eval
