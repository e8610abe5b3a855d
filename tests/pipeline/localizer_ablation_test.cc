// Every ablation and deviation switch, end to end on the castle queries, in both focal modes:
// each run beside a reference run (the same options without the switch) and each must show that
// the switch changed what it switches (a diagnostic that differs), or, where the switch cannot
// act (PFL with a known focal, the authors' image distance rule at tau = 19), that nothing
// changed at all. Their errors are printed for docs/BENCHMARKS.md.
#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <ostream>

#include "pipeline/castle_test_data.h"
#include "pipeline/principal_focal_length.h"

namespace cpfloc::testing {
namespace {

using Results = std::vector<LocalizationResult>;

// What makes two runs of one query the same run.
bool SameRun(const LocalizationResult& a, const LocalizationResult& b) {
  return a.success == b.success && a.num_inliers == b.num_inliers &&
         a.cascade.num_matches == b.cascade.num_matches &&
         a.cascade.num_ratio_test_passed == b.cascade.num_ratio_test_passed &&
         a.cascade.num_pool == b.cascade.num_pool &&
         a.cascade.num_visibility_confident == b.cascade.num_visibility_confident &&
         a.cascade.selected_per_bin == b.cascade.selected_per_bin &&
         a.pose.auxiliary_inliers == b.pose.auxiliary_inliers &&
         a.pose.principal_focal_length == b.pose.principal_focal_length &&
         a.pose.num_geometry_filtered == b.pose.num_geometry_filtered &&
         a.cam_from_world_translation == b.cam_from_world_translation &&
         a.focal_length == b.focal_length;
}

struct Ablation {
  const char* name;
  void (*context)(LocalizerOptions&);  // applied to both runs; nullptr: none
  void (*apply)(LocalizerOptions&);    // the switch
  // For one query: whether the switch visibly changed what it switches. Per-query invariants
  // of the switch are EXPECTed inside.
  bool (*changed)(const LocalizationResult& reference, const LocalizationResult& switched,
                  FocalMode mode);
  bool inert_with_known_focal = false;  // known focal: the runs must be identical
  bool inert = false;                   // in both modes: the runs must be identical
  bool must_localize = true;            // every castle query localized with the switch
  // 0: the fixture's castle model. Else a castle model of this vocabulary density, for a switch
  // whose effect on six queries is a matter of chance (the vocabulary it was observed on).
  uint32_t model_descriptors_per_word = 0;
};

void FixedIterations(LocalizerOptions& o) { o.pose.ransac_confidence = 1.0; }

bool HasRepeatedHypothesis(const PoseDiagnostics& p) {
  for (size_t i = 0; i < p.pfl_hypothesis_focals.size(); ++i) {
    for (size_t j = i + 1; j < p.pfl_hypothesis_focals.size(); ++j) {
      if (p.pfl_hypothesis_inliers[i] == p.pfl_hypothesis_inliers[j] &&
          p.pfl_hypothesis_focals[i] == p.pfl_hypothesis_focals[j]) {
        return true;
      }
    }
  }
  return false;
}

const Ablation kAblations[] = {
    {"baseline voting",
     nullptr,
     [](LocalizerOptions& o) { o.cascade.baseline_voting = true; },
     [](const LocalizationResult& ref, const LocalizationResult& sw, FocalMode) {
       // No ratio test, no two-step; tau 11 (the paper's best baseline) instead of 19.
       EXPECT_EQ(sw.cascade.num_ratio_test_passed, sw.cascade.num_matches);
       EXPECT_EQ(sw.cascade.num_vfc_inferred, 0u);
       EXPECT_LT(sw.cascade.num_matches, ref.cascade.num_matches);
       return sw.cascade.num_matches < ref.cascade.num_matches;
     }},
    {"baseline voting, tau 19",
     nullptr,
     [](LocalizerOptions& o) {
       o.cascade.baseline_voting = true;
       o.cascade.baseline_hamming_threshold = 19;
     },
     [](const LocalizationResult& ref, const LocalizationResult& sw, FocalMode) {
       EXPECT_EQ(sw.cascade.num_matches, ref.cascade.num_matches);
       EXPECT_EQ(sw.cascade.num_ratio_test_passed, sw.cascade.num_matches);
       return ref.cascade.num_ratio_test_passed < ref.cascade.num_matches;
     }},
    {"without QSR",
     nullptr,
     [](LocalizerOptions& o) { o.cascade.spatial_reconfiguration = false; },
     [](const LocalizationResult& ref, const LocalizationResult& sw, FocalMode) {
       // The same numbers of VFC / VFC-I, chosen by score: the bins they fall in differ.
       EXPECT_EQ(sw.cascade.num_selected_vfc, ref.cascade.num_selected_vfc);
       EXPECT_EQ(sw.cascade.num_selected_vfc_inferred, ref.cascade.num_selected_vfc_inferred);
       return sw.cascade.selected_per_bin != ref.cascade.selected_per_bin;
     }},
    {"without PFL",
     nullptr,
     [](LocalizerOptions& o) { o.pose.principal_focal_length = false; },
     [](const LocalizationResult& ref, const LocalizationResult& sw, FocalMode) {
       EXPECT_TRUE(sw.pose.pfl_hypothesis_focals.empty());
       return !ref.pose.pfl_hypothesis_focals.empty() && sw.pose.pfl_hypothesis_focals.empty();
     },
     /*inert_with_known_focal=*/true},
    {"step 10 on the visibility pool M^{d(k1)} (the paper's)",
     nullptr,
     [](LocalizerOptions& o) { o.pose.geometry_filter_whole_pool = false; },
     [](const LocalizationResult& ref, const LocalizationResult& sw, FocalMode) {
       // Step 9 is the same; step 10 filters a subset of the whole pool under the same aux pose.
       EXPECT_EQ(sw.pose.auxiliary_inliers, ref.pose.auxiliary_inliers);
       EXPECT_EQ(sw.pose.principal_focal_length, ref.pose.principal_focal_length);
       EXPECT_LE(sw.pose.num_geometry_filtered, ref.pose.num_geometry_filtered);
       EXPECT_LE(sw.pose.num_geometry_filtered, sw.cascade.num_visibility_pool);
       EXPECT_LE(ref.pose.num_geometry_filtered, ref.cascade.num_pool);
       // Castle's 24 map images are all within k1 = 100: the visibility pool is the whole pool
       // (the change is tested where it acts, MethodRunnerTest.WholePoolStepTen...).
       EXPECT_EQ(ref.cascade.num_visibility_pool, ref.cascade.num_pool);
       return sw.pose.num_geometry_filtered < ref.pose.num_geometry_filtered;
     },
     /*inert_with_known_focal=*/true, /*inert=*/true},
    {"without refinement",
     nullptr,
     [](LocalizerOptions& o) { o.pose.refine_final_pose = false; },
     [](const LocalizationResult& ref, const LocalizationResult& sw, FocalMode) {
       EXPECT_FALSE(sw.pose.refined);
       return ref.pose.refined && !sw.pose.refined;
     }},
    {"LO-RANSAC",
     nullptr,
     [](LocalizerOptions& o) { o.pose.local_optimization = true; },
     [](const LocalizationResult& ref, const LocalizationResult& sw, FocalMode) {
       EXPECT_EQ(ref.pose.auxiliary_lo_runs + ref.pose.final_lo_runs, 0u);
       return sw.pose.auxiliary_lo_runs + sw.pose.final_lo_runs > 0;
     }},
    {"ratio test as the paper",
     nullptr,
     [](LocalizerOptions& o) { o.cascade.ratio_test_offset = false; },
     [](const LocalizationResult& ref, const LocalizationResult& sw, FocalMode) {
       EXPECT_EQ(sw.cascade.num_matches, ref.cascade.num_matches);
       return sw.cascade.num_ratio_test_passed != ref.cascade.num_ratio_test_passed ||
              sw.cascade.num_pool != ref.cascade.num_pool;
     }},
    {"fixed iterations",
     nullptr,
     FixedIterations,
     [](const LocalizationResult& ref, const LocalizationResult& sw, FocalMode) {
       EXPECT_EQ(sw.pose.auxiliary_iterations, 1000u);
       EXPECT_EQ(sw.pose.final_iterations, 1000u);
       return ref.pose.auxiliary_iterations < 1000 || ref.pose.final_iterations < 1000;
     }},
    {"most inliers instead of MSAC",
     // Fixed iterations draw the same samples in both runs; without PFL the aux pose is the
     // best hypothesis, so ranking by inliers can only raise its inlier count.
     [](LocalizerOptions& o) {
       FixedIterations(o);
       o.pose.principal_focal_length = false;
     },
     [](LocalizerOptions& o) { o.pose.msac_scoring = false; },
     [](const LocalizationResult& ref, const LocalizationResult& sw, FocalMode) {
       EXPECT_GE(sw.pose.auxiliary_inliers, ref.pose.auxiliary_inliers);
       return sw.pose.auxiliary_inliers != ref.pose.auxiliary_inliers ||
              sw.pose.principal_focal_length != ref.pose.principal_focal_length ||
              sw.cam_from_world_translation != ref.cam_from_world_translation;
     }},
    {"no de-duplication",
     // A 20-match selection and 1000 samples draw the same sample again (C(20, 4) = 4845).
     [](LocalizerOptions& o) {
       FixedIterations(o);
       o.cascade.qsr_budget = 20;
     },
     [](LocalizerOptions& o) { o.pose.deduplicate_hypotheses = false; },
     [](const LocalizationResult& ref, const LocalizationResult& sw, FocalMode) {
       EXPECT_FALSE(HasRepeatedHypothesis(ref.pose));
       return HasRepeatedHypothesis(sw.pose);
     },
     /*inert_with_known_focal=*/true, /*inert=*/false, /*must_localize=*/false},
    // It acts only where the PFL count is even and the upper middle hypothesis has more inliers
    // than the lower: on one castle query with the vocabulary of 50 descriptors per word, on none
    // with the default 100 (nor on castle-P19; on 1 of 32 south_building queries). The rule itself
    // is PrincipalFocalLengthTest's.
    {"lower median of an even PFL count",
     nullptr,
     [](LocalizerOptions& o) { o.pose.pfl_lower_median = true; },
     [](const LocalizationResult& ref, const LocalizationResult& sw, FocalMode) {
       // The chosen focal is the lower median of the reported hypotheses.
       std::vector<PoseHypothesis> hypotheses;
       for (size_t i = 0; i < sw.pose.pfl_hypothesis_focals.size(); ++i) {
         PoseHypothesis h;
         h.focal = sw.pose.pfl_hypothesis_focals[i];
         h.num_inliers = sw.pose.pfl_hypothesis_inliers[i];
         hypotheses.push_back(h);
       }
       const PoseHypothesis* lower = PrincipalFocalHypothesis(hypotheses, 0.7, 10, EvenMedian::kLower);
       EXPECT_NE(lower, nullptr);
       if (lower != nullptr) {
         EXPECT_EQ(sw.pose.principal_focal_length, lower->focal);
       }
       return sw.pose.principal_focal_length != ref.pose.principal_focal_length;
     },
     /*inert_with_known_focal=*/true, /*inert=*/false, /*must_localize=*/true,
     /*model_descriptors_per_word=*/50},
    {"map's coarse probes (4)",
     nullptr,
     [](LocalizerOptions& o) { o.coarse_probes = 4; },
     [](const LocalizationResult& ref, const LocalizationResult& sw, FocalMode) {
       return sw.cascade.num_matches != ref.cascade.num_matches;
     }},
    {"fixed alpha (the paper's; no lowering)",
     nullptr,
     [](LocalizerOptions& o) { o.cascade.min_feature_confident = 0; },
     [](const LocalizationResult& ref, const LocalizationResult& sw, FocalMode) {
       // Every castle query has more than 100 matches at alpha: the lowering never acts there.
       EXPECT_GE(ref.cascade.num_feature_confident, 100u);
       EXPECT_EQ(ref.cascade.effective_confidence_threshold, 0.8);
       EXPECT_EQ(sw.cascade.effective_confidence_threshold, 0.8);
       return false;
     },
     /*inert_with_known_focal=*/true, /*inert=*/true},
    {"alpha lowered from the start to keep 3000 matches",
     nullptr,
     [](LocalizerOptions& o) {
       o.cascade.min_feature_confident = 3000;
       o.lower_alpha_on_failure_only = false;
     },
     [](const LocalizationResult& ref, const LocalizationResult& sw, FocalMode) {
       EXPECT_FALSE(sw.cascade.lowered_alpha_retry);
       if (ref.cascade.num_feature_confident >= 3000) return false;
       EXPECT_LT(sw.cascade.effective_confidence_threshold, 0.8);
       EXPECT_GE(sw.cascade.num_feature_confident, std::min<size_t>(3000, sw.cascade.num_pool));
       return sw.cascade.num_feature_confident > ref.cascade.num_feature_confident;
     }},
    {"image distance rule, authors' 24",
     nullptr,
     [](LocalizerOptions& o) { o.cascade.image_distance_threshold = 24; },
     [](const LocalizationResult&, const LocalizationResult& sw, FocalMode) {
       EXPECT_EQ(sw.cascade.num_top_k_skipped, 0u);  // every vote has h <= tau = 19
       return false;
     },
     /*inert_with_known_focal=*/true, /*inert=*/true},
    {"image distance rule, 8",
     nullptr,
     [](LocalizerOptions& o) { o.cascade.image_distance_threshold = 8; },
     [](const LocalizationResult& ref, const LocalizationResult& sw, FocalMode) {
       EXPECT_EQ(ref.cascade.num_top_k_skipped, 0u);
       for (const ImageVote& image : sw.cascade.top_k_images) {
         EXPECT_LE(image.mean_hamming_distance, 8.0);
       }
       return sw.cascade.num_top_k_skipped > 0;
     },
     false, false, /*must_localize=*/false},
    {"paper preset",
     nullptr,
     [](LocalizerOptions& o) {
       const FocalMode mode = o.focal_mode;
       o = LocalizerOptions::PaperPreset();
       o.focal_mode = mode;
     },
     [](const LocalizationResult& ref, const LocalizationResult& sw, FocalMode) {
       EXPECT_FALSE(sw.pose.refined);
       EXPECT_EQ(sw.pose.auxiliary_iterations, 1000u);
       EXPECT_EQ(sw.pose.final_iterations, 1000u);
       return sw.cascade.num_matches != ref.cascade.num_matches && !sw.pose.refined;
     }},
};

// gtest prints the parameter in test listings.
void PrintTo(const Ablation& ablation, std::ostream* os) { *os << ablation.name; }

class AblationTest : public CastleTest, public ::testing::WithParamInterface<Ablation> {};

TEST_P(AblationTest, ChangesWhatItSwitchesAndStillLocalizesInBothFocalModes) {
  const Ablation& ablation = GetParam();
  const Localizer* localizer = localizer_.get();
  std::unique_ptr<Localizer> pinned;
  if (ablation.model_descriptors_per_word != 0) {
    const std::string name = "castle_d" + std::to_string(ablation.model_descriptors_per_word);
    const MapModel* map =
        GetMapModel(name, {castle_dir_}, {.descriptors_per_word = ablation.model_descriptors_per_word});
    ASSERT_NE(map, nullptr);
    auto created = Localizer::Create(map->model, localizer_->options());
    ASSERT_TRUE(created.ok()) << created.status().ToString();
    pinned = std::move(created).value();
    localizer = pinned.get();
  }
  for (const FocalMode mode : {FocalMode::kKnown, FocalMode::kUnknown}) {
    const std::string label =
        std::string(ablation.name) + (mode == FocalMode::kKnown ? ", known focal" : ", unknown focal");
    SCOPED_TRACE(label);
    LocalizerOptions reference_options = localizer_->options();
    reference_options.focal_mode = mode;
    if (ablation.context != nullptr) ablation.context(reference_options);
    LocalizerOptions options = reference_options;
    ablation.apply(options);
    ASSERT_TRUE(options.Validate().ok());
    const Results reference = LocalizeAll(*localizer, queries_, reference_options);
    const Results switched = LocalizeAll(*localizer, queries_, options);
    EvaluateAndPrint(label, queries_, switched, references_);
    ASSERT_EQ(switched.size(), queries_.size());
    const bool inert = ablation.inert || (mode == FocalMode::kKnown && ablation.inert_with_known_focal);
    size_t num_changed = 0;
    for (size_t i = 0; i < switched.size(); ++i) {
      SCOPED_TRACE(queries_[i].entry.name);
      if (ablation.must_localize) {
        EXPECT_TRUE(switched[i].success) << switched[i].failure_reason;
        EXPECT_GE(switched[i].num_inliers, 12u);
      }
      if (inert) {
        EXPECT_TRUE(SameRun(reference[i], switched[i]));
        if (ablation.inert) ablation.changed(reference[i], switched[i], mode);
        continue;
      }
      if (!reference[i].success || !switched[i].success) continue;
      num_changed += ablation.changed(reference[i], switched[i], mode) ? 1 : 0;
    }
    if (!inert) {
      EXPECT_GT(num_changed, 0u) << "the switch changed nothing on any query";
    }
  }
}

// More matches than any castle query's pool holds: as min_feature_confident it lowers alpha for
// every query (to its pool's lowest score), whatever the vocabulary.
constexpr uint32_t kAboveEveryPool = 100000;

// lower_alpha_on_failure_only: the lowered alpha runs only after the paper's alpha failed to
// localize, on the same pool (steps 1-4 not repeated).
TEST_F(CastleTest, LowersAlphaOnlyAfterAFailedPassAtAlpha) {
  for (const FocalMode mode : {FocalMode::kKnown, FocalMode::kUnknown}) {
    LocalizerOptions options = localizer_->options();
    options.focal_mode = mode;
    options.cascade.min_feature_confident = kAboveEveryPool;
    const Results localized = LocalizeAll(*localizer_, queries_, options);
    options.pose.min_inliers = 1000000;  // no pass can localize
    const Results failed = LocalizeAll(*localizer_, queries_, options);
    for (size_t i = 0; i < queries_.size(); ++i) {
      SCOPED_TRACE(queries_[i].entry.name);
      ASSERT_LT(localized[i].cascade.num_feature_confident, kAboveEveryPool);
      // The pass at alpha localized: no second pass.
      EXPECT_TRUE(localized[i].success);
      EXPECT_FALSE(localized[i].cascade.lowered_alpha_retry);
      EXPECT_EQ(localized[i].cascade.effective_confidence_threshold, 0.8);
      // Both passes failed; the answer is the second's, at the lowered alpha, on the same pool.
      EXPECT_FALSE(failed[i].success);
      EXPECT_TRUE(failed[i].cascade.lowered_alpha_retry);
      EXPECT_LT(failed[i].cascade.effective_confidence_threshold, 0.8);
      EXPECT_EQ(failed[i].cascade.num_pool, localized[i].cascade.num_pool);
      EXPECT_GE(failed[i].cascade.num_feature_confident,
                std::min<size_t>(kAboveEveryPool, failed[i].cascade.num_pool));
    }
  }
}

// Options that force the lowered-alpha retry to be reached and make every RANSAC draw exactly
// its cap (ransac_confidence = 1): the first pass's step 9 draws 200 samples, the retry's
// `retry_aux_iterations`.
LocalizerOptions FixedCountRetryOptions(LocalizerOptions options, FocalMode mode,
                                        uint32_t retry_aux_iterations) {
  options.focal_mode = mode;
  options.cascade.min_feature_confident = kAboveEveryPool;
  options.pose.ransac_confidence = 1.0;
  options.pose.auxiliary_ransac_iterations = 200;
  options.lowered_alpha_auxiliary_ransac_iterations = retry_aux_iterations;
  return options;
}

// lowered_alpha_auxiliary_ransac_iterations caps step 9 of the retry only; with fixed iteration
// counts (ransac_confidence = 1) each pass draws exactly its cap.
TEST_F(CastleTest, LoweredAlphaRetryHasItsOwnAuxiliaryIterationCap) {
  for (const FocalMode mode : {FocalMode::kKnown, FocalMode::kUnknown}) {
    LocalizerOptions options = FixedCountRetryOptions(localizer_->options(), mode, 700);
    ASSERT_TRUE(options.Validate().ok());
    const Results localized = LocalizeAll(*localizer_, queries_, options);
    options.pose.min_inliers = 1000000;  // no pass can localize: the answer is the retry's
    const Results retried = LocalizeAll(*localizer_, queries_, options);
    options.lowered_alpha_auxiliary_ransac_iterations = 0;  // the first pass's cap
    const Results same_cap = LocalizeAll(*localizer_, queries_, options);
    for (size_t i = 0; i < queries_.size(); ++i) {
      SCOPED_TRACE(queries_[i].entry.name);
      ASSERT_FALSE(localized[i].cascade.lowered_alpha_retry);
      EXPECT_EQ(localized[i].pose.auxiliary_iterations, 200u);
      ASSERT_TRUE(retried[i].cascade.lowered_alpha_retry);
      EXPECT_EQ(retried[i].pose.auxiliary_iterations, 700u);
      ASSERT_TRUE(same_cap[i].cascade.lowered_alpha_retry);
      EXPECT_EQ(same_cap[i].pose.auxiliary_iterations, 200u);
    }
  }
  LocalizerOptions options;
  options.lowered_alpha_auxiliary_ransac_iterations = 1'000'001;
  const Status status = options.Validate();
  EXPECT_FALSE(status.ok());
  EXPECT_NE(status.message().find("lowered_alpha_auxiliary_ransac_iterations is 1000001"),
            std::string::npos);
}

// lowered_alpha_focal_grid_step: with an unknown focal the retry's step 9 also runs the focal
// grid (its own sample cap, reported apart from P4Pf's); never in the first pass, never with a
// known focal, never at step 0; validation names the field.
TEST_F(CastleTest, LoweredAlphaRetryRunsTheFocalGridOnlyForAnUnknownFocal) {
  for (const FocalMode mode : {FocalMode::kKnown, FocalMode::kUnknown}) {
    LocalizerOptions options = FixedCountRetryOptions(localizer_->options(), mode, 300);
    options.lowered_alpha_focal_grid_iterations = 150;
    ASSERT_EQ(options.lowered_alpha_focal_grid_step, 1.2);  // on by default
    const Results localized = LocalizeAll(*localizer_, queries_, options);
    options.pose.min_inliers = 1000000;  // no pass can localize: the answer is the retry's
    const Results retried = LocalizeAll(*localizer_, queries_, options);
    options.lowered_alpha_focal_grid_step = 0.0;
    const Results p4pf_only = LocalizeAll(*localizer_, queries_, options);
    const bool unknown = mode == FocalMode::kUnknown;
    for (size_t i = 0; i < queries_.size(); ++i) {
      SCOPED_TRACE(queries_[i].entry.name);
      ASSERT_FALSE(localized[i].cascade.lowered_alpha_retry);
      EXPECT_EQ(localized[i].pose.auxiliary_focal_grid_iterations, 0u);
      EXPECT_FALSE(localized[i].pose.auxiliary_focal_grid);
      ASSERT_TRUE(retried[i].cascade.lowered_alpha_retry);
      EXPECT_EQ(retried[i].pose.auxiliary_iterations, 300u);
      EXPECT_EQ(retried[i].pose.auxiliary_focal_grid_iterations, unknown ? 150u : 0u);
      EXPECT_EQ(p4pf_only[i].pose.auxiliary_focal_grid_iterations, 0u);
      EXPECT_FALSE(p4pf_only[i].pose.auxiliary_focal_grid);
      // The grid's pose is taken only when it has more inliers than P4Pf's.
      if (retried[i].pose.auxiliary_focal_grid) {
        EXPECT_GT(retried[i].pose.auxiliary_inliers, p4pf_only[i].pose.auxiliary_inliers);
      } else {
        EXPECT_EQ(retried[i].pose.auxiliary_inliers, p4pf_only[i].pose.auxiliary_inliers);
      }
    }
  }
  EXPECT_EQ(LocalizerOptions::PaperPreset().lowered_alpha_focal_grid_step, 0.0);
  LocalizerOptions options;
  options.lowered_alpha_focal_grid_step = 0.9;
  Status status = options.Validate();
  EXPECT_FALSE(status.ok());
  EXPECT_NE(status.message().find("lowered_alpha_focal_grid_step is 0.9"), std::string::npos);
  options.lowered_alpha_focal_grid_step = 1.2;
  options.lowered_alpha_focal_grid_iterations = 0;
  status = options.Validate();
  EXPECT_FALSE(status.ok());
  EXPECT_NE(status.message().find("lowered_alpha_focal_grid_iterations is 0"), std::string::npos);
  PoseStageOptions pose;
  pose.focal_grid_step = 11.0;
  pose.focal_grid_iterations = 10;
  status = pose.Validate();
  EXPECT_FALSE(status.ok());
  EXPECT_NE(status.message().find("focal_grid_step is 11"), std::string::npos);
}

std::string AblationName(const ::testing::TestParamInfo<Ablation>& info) {
  std::string name;
  for (const char* c = info.param.name; *c != '\0'; ++c) {
    if (std::isalnum(static_cast<unsigned char>(*c))) name += *c;
  }
  return name;
}

INSTANTIATE_TEST_SUITE_P(Switches, AblationTest, ::testing::ValuesIn(kAblations), AblationName);

}  // namespace
}  // namespace cpfloc::testing
