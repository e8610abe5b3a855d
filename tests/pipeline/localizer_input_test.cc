// Malformed queries and options are InvalidArgument errors naming the field (never a crash),
// against the real castle model.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "pipeline/castle_test_data.h"

namespace cpfloc::testing {
namespace {

using ::testing::HasSubstr;

class LocalizerInputTest : public CastleTest {
 protected:
  // A copy of the first castle query to break.
  Query Valid() const { return queries_.at(0).query; }

  // Localize must fail with InvalidArgument whose message contains every one of `needles`.
  void ExpectInvalid(const Query& query, const LocalizerOptions& options,
                     std::initializer_list<const char*> needles) const {
    const auto result = localizer_->Localize(query.view(), options);
    ASSERT_FALSE(result.ok()) << "expected an error";
    EXPECT_EQ(result.status().code(), StatusCode::kInvalidArgument) << result.status().ToString();
    for (const char* needle : needles) {
      EXPECT_THAT(result.status().message(), HasSubstr(needle));
    }
  }
  void ExpectInvalid(const Query& query, std::initializer_list<const char*> needles) const {
    ExpectInvalid(query, localizer_->options(), needles);
  }
};

TEST_F(LocalizerInputTest, TheUnmodifiedQueryLocalizes) {
  const auto result = localizer_->Localize(Valid().view());
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  EXPECT_TRUE(result->success);
}

TEST_F(LocalizerInputTest, FeatureArraysThatDoNotMatchAreRejected) {
  Query none = Valid();
  none.keypoints_xy.clear();
  none.descriptors.clear();
  ExpectInvalid(none, {"no features"});

  Query short_descriptors = Valid();
  short_descriptors.descriptors.resize(short_descriptors.descriptors.size() - 128);
  ExpectInvalid(short_descriptors, {"descriptors", "128"});

  Query extra_descriptor_bytes = Valid();
  extra_descriptor_bytes.descriptors.push_back(7);
  ExpectInvalid(extra_descriptor_bytes, {"descriptors"});

  Query odd_coordinates = Valid();
  odd_coordinates.keypoints_xy.push_back(10.0f);
  ExpectInvalid(odd_coordinates, {"keypoints", "2 (x, y)"});
}

TEST_F(LocalizerInputTest, NonFiniteCoordinatesAreRejectedNamingTheKeypoint) {
  for (const float bad : {std::numeric_limits<float>::quiet_NaN(),
                          std::numeric_limits<float>::infinity(),
                          -std::numeric_limits<float>::infinity()}) {
    Query x_bad = Valid();
    x_bad.keypoints_xy[2 * 17] = bad;
    ExpectInvalid(x_bad, {"keypoint 17", "non-finite"});
    Query y_bad = Valid();
    y_bad.keypoints_xy[2 * 42 + 1] = bad;
    ExpectInvalid(y_bad, {"keypoint 42", "non-finite"});
  }
}

TEST_F(LocalizerInputTest, KeypointsOutsideTheImageAreRejectedButTheBorderIsInside) {
  const Query valid = Valid();
  Query right = valid;
  right.keypoints_xy[2 * 3] = static_cast<float>(valid.image_width) + 0.5f;
  ExpectInvalid(right, {"keypoint 3", "outside", "1600x1067"});
  Query above = valid;
  above.keypoints_xy[2 * 4 + 1] = -0.25f;
  ExpectInvalid(above, {"keypoint 4", "outside"});
  Query below = valid;
  below.keypoints_xy[2 * 5 + 1] = static_cast<float>(valid.image_height) + 1.0f;
  ExpectInvalid(below, {"keypoint 5", "outside"});

  // (0, 0) and (width, height) are corners of the image in COLMAP's convention: accepted, and
  // the spatial bins must not overflow on them.
  Query border = valid;
  border.keypoints_xy[0] = 0.0f;
  border.keypoints_xy[1] = 0.0f;
  border.keypoints_xy[2] = static_cast<float>(valid.image_width);
  border.keypoints_xy[3] = static_cast<float>(valid.image_height);
  for (const FocalMode mode : {FocalMode::kKnown, FocalMode::kUnknown}) {
    LocalizerOptions options = localizer_->options();
    options.focal_mode = mode;
    const auto result = localizer_->Localize(border.view(), options);
    ASSERT_TRUE(result.ok()) << result.status().ToString();
    EXPECT_TRUE(result->success) << result->failure_reason;
  }
}

TEST_F(LocalizerInputTest, ImageSizeAndFeatureCountLimitsAreEnforced) {
  Query zero_width = Valid();
  zero_width.image_width = 0;
  ExpectInvalid(zero_width, {"image size", "0x1067"});
  Query zero_height = Valid();
  zero_height.image_height = 0;
  ExpectInvalid(zero_height, {"image size", "1600x0"});

  LocalizerOptions small_images = localizer_->options();
  small_images.max_image_dimension = 1000;
  ExpectInvalid(Valid(), small_images, {"image size", "1000"});

  const Query valid = Valid();
  LocalizerOptions few_features = localizer_->options();
  few_features.max_features = static_cast<uint32_t>(valid.keypoints_xy.size() / 2 - 1);
  ExpectInvalid(valid, few_features,
                {"features", std::to_string(few_features.max_features).c_str()});
}

TEST_F(LocalizerInputTest, BadIntrinsicsAreRejectedInKnownAndUnknownFocalModes) {
  LocalizerOptions known = localizer_->options();
  known.focal_mode = FocalMode::kKnown;
  // Unknown focal with the list's principal point still reads (and validates) the intrinsics.
  LocalizerOptions unknown = localizer_->options();
  unknown.focal_mode = FocalMode::kUnknown;
  for (const LocalizerOptions& options : {known, unknown}) {
    Query too_few = Valid();
    too_few.intrinsics->params.pop_back();  // SIMPLE_RADIAL needs f, cx, cy, k
    ExpectInvalid(too_few, options, {"intrinsics", "SIMPLE_RADIAL"});

    Query too_many = Valid();
    too_many.intrinsics->params.push_back(0.0);
    ExpectInvalid(too_many, options, {"intrinsics"});

    Query negative_focal = Valid();
    negative_focal.intrinsics->params[0] = -1434.85;
    ExpectInvalid(negative_focal, options, {"intrinsics", "focal"});

    Query nan_focal = Valid();
    nan_focal.intrinsics->params[0] = std::nan("");
    ExpectInvalid(nan_focal, options, {"intrinsics"});

    Query unknown_model = Valid();
    unknown_model.intrinsics->colmap_model_id = 99;
    ExpectInvalid(unknown_model, options, {"intrinsics", "99"});
  }
}

TEST_F(LocalizerInputTest, KnownFocalWithoutIntrinsicsIsRejectedAndAutoFallsBackToUnknown) {
  Query no_intrinsics = Valid();
  no_intrinsics.intrinsics.reset();
  LocalizerOptions known = localizer_->options();
  known.focal_mode = FocalMode::kKnown;
  ExpectInvalid(no_intrinsics, known, {"known", "intrinsics"});

  LocalizerOptions automatic = localizer_->options();
  automatic.focal_mode = FocalMode::kAuto;
  const auto result = localizer_->Localize(no_intrinsics.view(), automatic);
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  EXPECT_TRUE(result->success) << result->failure_reason;
  EXPECT_FALSE(result->pose.focal_known);
}

// Descriptors must be RootSIFT: an all-zero row is no descriptor, and plain L2-normalised SIFT
// (COLMAP's other normalisation, the same norm) is refused rather than matched badly.
TEST_F(LocalizerInputTest, DescriptorsThatAreNotRootSiftAreRefused) {
  Query blank = Valid();
  std::fill(blank.descriptors.begin(), blank.descriptors.end(), uint8_t{0});
  ExpectInvalid(blank, {"descriptors are all zeros"});
  // A few all-zero rows occur in real extractions (south_building query P1180175 has one): they
  // are left out of matching and counted, the rest localizes.
  Query blank_rows = Valid();
  const std::vector<uint32_t> zero_rows = {0, 17, 1000};
  for (uint32_t row : zero_rows) std::fill_n(blank_rows.descriptors.begin() + 128 * row, 128, uint8_t{0});
  const auto with_blanks = localizer_->Localize(blank_rows.view());
  ASSERT_TRUE(with_blanks.ok()) << with_blanks.status().ToString();
  EXPECT_TRUE(with_blanks->success) << with_blanks->failure_reason;
  EXPECT_EQ(with_blanks->cascade.num_zero_descriptors, 3u);
  for (uint32_t row : zero_rows) {
    EXPECT_EQ(std::count(with_blanks->inlier_query_indices.begin(),
                         with_blanks->inlier_query_indices.end(), row), 0);
  }
  const auto without_blanks = localizer_->Localize(Valid().view());
  ASSERT_TRUE(without_blanks.ok());
  EXPECT_EQ(without_blanks->cascade.num_zero_descriptors, 0u);
  EXPECT_LT(with_blanks->cascade.num_matches, without_blanks->cascade.num_matches);

  Query sift = Valid();
  for (size_t row = 0; row < sift.descriptors.size() / 128; ++row) {
    double squared[128], norm = 0.0;  // RootSIFT back to L2-normalised SIFT
    for (int i = 0; i < 128; ++i) {
      const double v = sift.descriptors[row * 128 + i] / 512.0;
      squared[i] = v * v;
      norm += squared[i] * squared[i];
    }
    for (int i = 0; i < 128; ++i) {
      sift.descriptors[row * 128 + i] =
          static_cast<uint8_t>(std::min(255.0, std::round(512.0 * squared[i] / std::sqrt(norm))));
    }
  }
  ExpectInvalid(sift, {"L2-normalised SIFT, not RootSIFT", "of 256 sampled rows", "7.6"});
  // Zero rows do not count in the vote either way.
  Query sift_with_blanks = sift;
  std::fill_n(sift_with_blanks.descriptors.begin(), 128 * 600, uint8_t{0});
  ExpectInvalid(sift_with_blanks, {"L2-normalised SIFT, not RootSIFT"});
  // The same check guards the full-descriptor baseline's queries (one ValidateQuery).
  EXPECT_FALSE(ValidateQuery(sift.view(), 100000, 100000).ok());
  // Below 32 descriptors the kind is not voted on (too few rows for the vote).
  Query few_sift = sift;
  few_sift.keypoints_xy.resize(2 * 31);
  few_sift.descriptors.resize(128 * 31);
  EXPECT_TRUE(ValidateQuery(few_sift.view(), 100000, 100000).ok());
}

// Well-formed but hopeless queries are a successful call with success == false and a reason.
TEST_F(LocalizerInputTest, DegenerateQueriesFailGracefully) {
  const Query valid = Valid();
  Query few = valid;  // five features: too few matches for any pose
  few.keypoints_xy.resize(2 * 5);
  few.descriptors.resize(5 * 128);
  Query one_spot = valid;  // every keypoint at the same pixel: no pose geometry
  for (size_t i = 0; i < one_spot.keypoints_xy.size(); i += 2) {
    one_spot.keypoints_xy[i] = 800.0f;
    one_spot.keypoints_xy[i + 1] = 500.0f;
  }
  Query shuffled = valid;  // descriptors of other keypoints: matches without geometry
  std::rotate(shuffled.descriptors.begin(), shuffled.descriptors.begin() + 128 * 1000,
              shuffled.descriptors.end());
  for (const FocalMode mode : {FocalMode::kKnown, FocalMode::kUnknown}) {
    LocalizerOptions options = localizer_->options();
    options.focal_mode = mode;
    for (const Query* query : {&few, &one_spot, &shuffled}) {
      const auto result = localizer_->Localize(query->view(), options);
      ASSERT_TRUE(result.ok()) << result.status().ToString();
      EXPECT_FALSE(result->success);
      EXPECT_FALSE(result->failure_reason.empty());
    }
  }
}

TEST(LocalizerOptionsTest, PresetsAreKnownByNameAndAnUnknownNameListsTheKnownOnes) {
  for (const char* name : {"dubrovnik", "robotcar", "aachen", "sf0"}) {
    const auto preset = LocalizerOptions::Preset(name);
    ASSERT_TRUE(preset.ok()) << name << ": " << preset.status().ToString();
    EXPECT_TRUE(preset->Validate().ok()) << name;
  }
  EXPECT_EQ(LocalizerOptions::Preset("aachen")->cascade.hamming_threshold, 16u);
  EXPECT_EQ(LocalizerOptions::Preset("sf0")->cascade.signature_bits, 128u);

  const auto unknown = LocalizerOptions::Preset("dubrovnic");
  ASSERT_FALSE(unknown.ok());
  // An unknown preset is a bad argument (of a request or the command line), not a missing model.
  EXPECT_EQ(unknown.status().code(), StatusCode::kInvalidArgument) << unknown.status().ToString();
  EXPECT_THAT(unknown.status().message(), HasSubstr("'dubrovnic'"));
  EXPECT_THAT(unknown.status().message(), HasSubstr("dubrovnik, robotcar, aachen, sf0"));
}

// Each broken field, through Validate, Localizer::Create and a per-request Localize.
struct BadOption {
  const char* field;
  void (*apply)(LocalizerOptions&);
};
const BadOption kBadOptions[] = {
    {"min_inliers", [](LocalizerOptions& o) { o.pose.min_inliers = 3; }},
    {"auxiliary_ransac_iterations", [](LocalizerOptions& o) { o.pose.auxiliary_ransac_iterations = 0; }},
    {"final_ransac_iterations", [](LocalizerOptions& o) { o.pose.final_ransac_iterations = 2'000'000; }},
    {"final_inlier_threshold_px", [](LocalizerOptions& o) { o.pose.final_inlier_threshold_px = -4; }},
    {"geometry_filter_threshold_px",
     [](LocalizerOptions& o) { o.pose.geometry_filter_threshold_px = std::nan(""); }},
    {"auxiliary_inlier_threshold_px",
     [](LocalizerOptions& o) { o.pose.auxiliary_inlier_threshold_px = INFINITY; }},
    {"pfl_num_hypotheses", [](LocalizerOptions& o) { o.pose.pfl_num_hypotheses = 0; }},
    {"pfl_inlier_ratio", [](LocalizerOptions& o) { o.pose.pfl_inlier_ratio = 1.5; }},
    {"max_focal_factor", [](LocalizerOptions& o) { o.pose.max_focal_factor = 0.1; }},
    {"min_focal_factor", [](LocalizerOptions& o) { o.pose.min_focal_factor = 0; }},
    {"ransac_confidence", [](LocalizerOptions& o) { o.pose.ransac_confidence = 0; }},
    {"coarse_probes", [](LocalizerOptions& o) { o.coarse_probes = 0; }},
    {"max_features", [](LocalizerOptions& o) { o.max_features = 0; }},
    {"top_k1", [](LocalizerOptions& o) { o.cascade.top_k1 = o.cascade.top_k - 1; }},
    {"hamming_threshold", [](LocalizerOptions& o) { o.cascade.hamming_threshold = 65; }},
    {"qsr_budget", [](LocalizerOptions& o) { o.cascade.qsr_budget = 0; }},
    {"gaussian_sigma", [](LocalizerOptions& o) { o.cascade.gaussian_sigma = 0; }},
    {"signature_bits", [](LocalizerOptions& o) { o.cascade.signature_bits = 96; }},
    {"focal_prior_relative_sigma", [](LocalizerOptions& o) { o.pose.focal_prior_px = 1400; }},
    {"focal_prior_px", [](LocalizerOptions& o) {
       o.pose.focal_prior_px = -1;
       o.pose.focal_prior_relative_sigma = 0.05;
     }},
    {"min_focal_px", [](LocalizerOptions& o) { o.pose.min_focal_px = -3; }},
    {"max_focal_px", [](LocalizerOptions& o) {
       o.pose.min_focal_px = 900;
       o.pose.max_focal_px = 800;
     }},
};

TEST(LocalizerOptionsTest, ValidateNamesTheBadField) {
  EXPECT_TRUE(LocalizerOptions().Validate().ok());
  for (const BadOption& bad : kBadOptions) {
    LocalizerOptions options;
    bad.apply(options);
    const Status status = options.Validate();
    EXPECT_EQ(status.code(), StatusCode::kInvalidArgument) << bad.field;
    EXPECT_THAT(status.message(), HasSubstr(bad.field));
  }
}

TEST_F(LocalizerInputTest, InvalidOptionsAreRejectedByCreateAndPerRequest) {
  for (const BadOption& bad : kBadOptions) {
    LocalizerOptions options;
    bad.apply(options);
    const auto created = Localizer::Create(castle_->model, options);
    ASSERT_FALSE(created.ok()) << bad.field;
    EXPECT_EQ(created.status().code(), StatusCode::kInvalidArgument) << bad.field;
    EXPECT_THAT(created.status().message(), HasSubstr(bad.field));
    ExpectInvalid(Valid(), options, {bad.field});
  }
  const auto no_model = Localizer::Create(nullptr);
  ASSERT_FALSE(no_model.ok());
  EXPECT_EQ(no_model.status().code(), StatusCode::kInvalidArgument);
}

// A pixel bound that empties the range the other (factor) bound gives is an error with an
// unknown focal, naming the fields; it does not concern a known focal.
TEST_F(LocalizerInputTest, AnEmptyFocalRangeIsRejectedNamingTheFields) {
  LocalizerOptions options;
  options.pose.max_focal_px = 100.0;  // below min_focal_factor 0.3 x 1600
  ASSERT_TRUE(options.Validate().ok());
  options.focal_mode = FocalMode::kUnknown;
  auto localizer = Localizer::Create(castle_->model, options);
  ASSERT_TRUE(localizer.ok());
  const auto unknown = (*localizer)->Localize(Valid().view());
  ASSERT_FALSE(unknown.ok());
  EXPECT_EQ(unknown.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(unknown.status().message(), HasSubstr("max_focal_px"));
  EXPECT_THAT(unknown.status().message(), HasSubstr("min_focal_factor"));
  options.focal_mode = FocalMode::kKnown;
  const auto known = (*localizer)->Localize(Valid().view(), options);
  ASSERT_TRUE(known.ok()) << known.status().ToString();
  EXPECT_TRUE(known->success);
}

TEST_F(LocalizerInputTest, Sf0PresetNeedsA128BitModel) {
  ASSERT_EQ(castle_->model->signature_bits(), 64u);
  const auto sf0 = LocalizerOptions::Preset("sf0");
  ASSERT_TRUE(sf0.ok());
  const auto created = Localizer::Create(castle_->model, *sf0);
  ASSERT_FALSE(created.ok());
  EXPECT_EQ(created.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(created.status().message(), HasSubstr("signature_bits"));
  EXPECT_THAT(created.status().message(), HasSubstr("128"));
  EXPECT_THAT(created.status().message(), HasSubstr("64"));
  // The same options per request, against the 64-bit localizer.
  ExpectInvalid(Valid(), *sf0, {"signature_bits", "128", "64"});
}

// BUG (src/pipeline/localizer.cc): Localize(query, options) ignores options.coarse_probes. The
// Quantizer is made once in Create() with the Create-time coarse_probes, so a per-request value
// is silently dropped although LocalizerOptions documents it as an option of the localization
// (step 1). Fix: either reject a per-request coarse_probes that differs from the Localizer's
// (InvalidArgument naming coarse_probes, like signature_bits), or pass it to
// Quantizer::AssignBatch per call. Disabled until fixed.
TEST_F(LocalizerInputTest, PerRequestCoarseProbesIsHonouredOrRejected) {
  LocalizerOptions one_probe = localizer_->options();
  one_probe.coarse_probes = 1;
  ASSERT_NE(one_probe.coarse_probes, localizer_->options().coarse_probes);
  auto one_probe_localizer = Localizer::Create(castle_->model, one_probe);
  ASSERT_TRUE(one_probe_localizer.ok()) << one_probe_localizer.status().ToString();
  const Query query = Valid();
  const auto expected = (*one_probe_localizer)->Localize(query.view());
  ASSERT_TRUE(expected.ok());
  const auto per_request = localizer_->Localize(query.view(), one_probe);
  if (!per_request.ok()) {
    EXPECT_THAT(per_request.status().message(), HasSubstr("coarse_probes"));
    return;
  }
  EXPECT_EQ(per_request->cascade.num_matches, expected->cascade.num_matches);
}

}  // namespace
}  // namespace cpfloc::testing
