#include "filtering/cascade_options.h"

#include <array>
#include <cmath>
#include <string>

namespace cpfloc {
namespace {

constexpr std::array<std::string_view, 4> kPresetNames = {"dubrovnik", "robotcar", "aachen",
                                                          "sf0"};
constexpr uint32_t kMaxQsrBinsPerAxis = 64;

Status FieldError(const char* field, const std::string& value, const std::string& limit) {
  return InvalidArgumentError(std::string("cascade options: ") + field + " = " + value +
                              ", must be " + limit);
}

std::string Num(double v) {
  std::string s = std::to_string(v);
  while (s.size() > 1 && s.back() == '0') s.pop_back();
  if (!s.empty() && s.back() == '.') s.pop_back();
  return s;
}

}  // namespace

Status CascadeOptions::Validate() const {
  if (matching_threads < 1 || matching_threads > 16) {
    return FieldError("matching_threads", std::to_string(matching_threads), "in [1, 16]");
  }
  if (signature_bits != 64 && signature_bits != 128) {
    return FieldError("signature_bits", std::to_string(signature_bits), "64 or 128");
  }
  if (hamming_threshold > signature_bits) {
    return FieldError("hamming_threshold", std::to_string(hamming_threshold),
                      "<= signature_bits (" + std::to_string(signature_bits) + ")");
  }
  if (baseline_hamming_threshold > signature_bits) {
    return FieldError("baseline_hamming_threshold", std::to_string(baseline_hamming_threshold),
                      "<= signature_bits (" + std::to_string(signature_bits) + ")");
  }
  if (!std::isfinite(image_distance_threshold) || image_distance_threshold < 0) {
    return FieldError("image_distance_threshold", Num(image_distance_threshold),
                      "finite and >= 0 (0 disables the rule)");
  }
  if (!std::isfinite(image_ratio_threshold) || image_ratio_threshold < 0) {
    return FieldError("image_ratio_threshold", Num(image_ratio_threshold), "finite and >= 0");
  }
  if (!std::isfinite(gaussian_sigma) || gaussian_sigma <= 0) {
    return FieldError("gaussian_sigma", Num(gaussian_sigma), "finite and > 0");
  }
  if (!std::isfinite(confidence_threshold) || confidence_threshold <= 0) {
    return FieldError("confidence_threshold", Num(confidence_threshold), "finite and > 0");
  }
  if (min_votes < 1) return FieldError("min_votes", std::to_string(min_votes), ">= 1");
  if (top_k < 1) return FieldError("top_k", std::to_string(top_k), ">= 1");
  if (top_k1 < top_k) {
    return FieldError("top_k1", std::to_string(top_k1),
                      ">= top_k (" + std::to_string(top_k) + ")");
  }
  if (qsr_budget < 1) return FieldError("qsr_budget", std::to_string(qsr_budget), ">= 1");
  if (qsr_bins_x < 1 || qsr_bins_x > kMaxQsrBinsPerAxis) {
    return FieldError("qsr_bins_x", std::to_string(qsr_bins_x),
                      "in [1, " + std::to_string(kMaxQsrBinsPerAxis) + "]");
  }
  if (qsr_bins_y < 1 || qsr_bins_y > kMaxQsrBinsPerAxis) {
    return FieldError("qsr_bins_y", std::to_string(qsr_bins_y),
                      "in [1, " + std::to_string(kMaxQsrBinsPerAxis) + "]");
  }
  if (!std::isfinite(inferred_ratio) || inferred_ratio < 0) {
    return FieldError("inferred_ratio", Num(inferred_ratio), "finite and >= 0");
  }
  return Status::Ok();
}

CascadeOptions CascadeOptions::Dubrovnik() { return CascadeOptions(); }

CascadeOptions CascadeOptions::Aachen() {
  CascadeOptions o;
  o.hamming_threshold = 16;
  o.top_k1 = 50;
  return o;
}

CascadeOptions CascadeOptions::Sf0() {
  CascadeOptions o;
  o.signature_bits = 128;
  o.gaussian_sigma = 32.0;  // B / 4
  o.hamming_threshold = 32;
  o.confidence_threshold = 0.4;
  return o;
}

StatusOr<CascadeOptions> CascadeOptions::PresetByName(std::string_view name) {
  if (name == "dubrovnik" || name == "robotcar") return Dubrovnik();
  if (name == "aachen") return Aachen();
  if (name == "sf0") return Sf0();
  std::string known;
  for (std::string_view n : kPresetNames) {
    if (!known.empty()) known += ", ";
    known += n;
  }
  return InvalidArgumentError("preset '" + std::string(name) + "' is unknown; known presets: " +
                       known);
}

std::span<const std::string_view> CascadeOptions::PresetNames() { return kPresetNames; }

}  // namespace cpfloc
