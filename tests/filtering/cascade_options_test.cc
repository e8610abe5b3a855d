#include "filtering/cascade_options.h"

#include <gtest/gtest.h>

namespace cpfloc {
namespace {

TEST(CascadeOptions, DefaultsAreThePapersDubrovnikSettings) {
  const CascadeOptions o;
  EXPECT_EQ(o.signature_bits, 64u);
  EXPECT_EQ(o.hamming_threshold, 19u);
  EXPECT_DOUBLE_EQ(o.image_ratio_threshold, 0.3);
  EXPECT_DOUBLE_EQ(o.gaussian_sigma, 64 / 4.0);
  EXPECT_DOUBLE_EQ(o.confidence_threshold, 0.8);
  EXPECT_EQ(o.min_votes, 3u);
  EXPECT_EQ(o.top_k, 20u);
  EXPECT_EQ(o.top_k1, 100u);
  EXPECT_EQ(o.qsr_budget, 100u);
  EXPECT_EQ(o.qsr_bins_x, 4u);
  EXPECT_EQ(o.qsr_bins_y, 4u);
  EXPECT_DOUBLE_EQ(o.inferred_ratio, 0.33);
  EXPECT_FALSE(o.baseline_voting);
  EXPECT_TRUE(o.spatial_reconfiguration);
  EXPECT_TRUE(o.Validate().ok());
}

TEST(CascadeOptions, PresetsFollowTheMethodTable) {
  for (std::string_view name : CascadeOptions::PresetNames()) {
    auto preset = CascadeOptions::PresetByName(name);
    ASSERT_TRUE(preset.ok()) << name;
    EXPECT_TRUE(preset->Validate().ok()) << name;
    EXPECT_DOUBLE_EQ(preset->gaussian_sigma, preset->signature_bits / 4.0) << name;
  }
  const CascadeOptions aachen = CascadeOptions::PresetByName("aachen").value();
  EXPECT_EQ(aachen.hamming_threshold, 16u);
  EXPECT_EQ(aachen.top_k1, 50u);
  EXPECT_EQ(aachen.top_k, 20u);
  const CascadeOptions sf0 = CascadeOptions::PresetByName("sf0").value();
  EXPECT_EQ(sf0.signature_bits, 128u);
  EXPECT_EQ(sf0.hamming_threshold, 32u);
  EXPECT_DOUBLE_EQ(sf0.confidence_threshold, 0.4);
  EXPECT_EQ(sf0.top_k1, 100u);
  const CascadeOptions dubrovnik = CascadeOptions::PresetByName("dubrovnik").value();
  EXPECT_EQ(dubrovnik.hamming_threshold, CascadeOptions().hamming_threshold);
}

TEST(CascadeOptions, UnknownPresetListsTheKnownOnes) {
  auto preset = CascadeOptions::PresetByName("paris");
  ASSERT_FALSE(preset.ok());
  EXPECT_EQ(preset.status().code(), StatusCode::kInvalidArgument);
  const std::string& message = preset.status().message();
  EXPECT_NE(message.find("'paris'"), std::string::npos) << message;
  for (std::string_view name : CascadeOptions::PresetNames()) {
    EXPECT_NE(message.find(std::string(name)), std::string::npos) << message;
  }
}

void ExpectInvalid(const CascadeOptions& o, const std::string& field, const std::string& value) {
  const Status s = o.Validate();
  ASSERT_EQ(s.code(), StatusCode::kInvalidArgument) << field;
  EXPECT_NE(s.message().find(field + " = " + value), std::string::npos) << s.message();
}

TEST(CascadeOptions, ValidateNamesTheBadFieldAndValue) {
  CascadeOptions o;
  o.signature_bits = 96;
  ExpectInvalid(o, "signature_bits", "96");
  o = CascadeOptions();
  o.hamming_threshold = 65;
  ExpectInvalid(o, "hamming_threshold", "65");
  o = CascadeOptions();
  o.image_ratio_threshold = -0.1;
  ExpectInvalid(o, "image_ratio_threshold", "-0.1");
  o = CascadeOptions();
  o.gaussian_sigma = 0;
  ExpectInvalid(o, "gaussian_sigma", "0");
  o = CascadeOptions();
  o.confidence_threshold = 0;
  ExpectInvalid(o, "confidence_threshold", "0");
  o = CascadeOptions();
  o.min_votes = 0;
  ExpectInvalid(o, "min_votes", "0");
  o = CascadeOptions();
  o.top_k = 0;
  ExpectInvalid(o, "top_k", "0");
  o = CascadeOptions();
  o.top_k1 = 10;
  ExpectInvalid(o, "top_k1", "10");
  o = CascadeOptions();
  o.qsr_budget = 0;
  ExpectInvalid(o, "qsr_budget", "0");
  o = CascadeOptions();
  o.qsr_bins_x = 0;
  ExpectInvalid(o, "qsr_bins_x", "0");
  o = CascadeOptions();
  o.qsr_bins_y = 65;
  ExpectInvalid(o, "qsr_bins_y", "65");
  o = CascadeOptions();
  o.inferred_ratio = -1;
  ExpectInvalid(o, "inferred_ratio", "-1");
  // B = 128 allows tau up to 128.
  o = CascadeOptions::Sf0();
  o.hamming_threshold = 128;
  EXPECT_TRUE(o.Validate().ok());
}

}  // namespace
}  // namespace cpfloc
