// The multi-method harness on a small synthetic scene: every variant of the shipped methods file
// runs on the same queries in both focal modes, each switch changes what it names, the stage
// analysis agrees with the localizer's own diagnostics, and a degraded query set localizes less.
#include "comparison/method_runner.h"

#include <cstdlib>
#include <filesystem>
#include <map>

#include <gtest/gtest.h>

#include "build/model_builder.h"
#include "comparison/curve_record.h"
#include "comparison/query_degradation.h"
#include "comparison/stage_analysis.h"
#include "synth/scene_generator.h"
#include "synth/synth_writer.h"
#include "test_support/datasets.h"
#include "util/progress.h"

namespace cpfloc {
namespace {

struct Scene {
  std::string dir;
  std::shared_ptr<const Model> model;
  std::shared_ptr<const FullDescriptorModel> baseline;
  QuerySet queries;
  ~Scene() {
    model.reset();
    std::error_code ec;
    if (!dir.empty()) std::filesystem::remove_all(dir, ec);
  }
};

// Generated, written and built once per process.
const Scene* SmallScene() {
  static std::unique_ptr<Scene> scene = []() -> std::unique_ptr<Scene> {
    Progress::SetQuiet(true);
    auto s = std::make_unique<Scene>();
    s->dir = testing::MakeTempDir("cpfloc-comparison");
    synth::SynthOptions options;
    options.num_points = 8000;
    options.num_images = 30;
    options.num_queries = 8;
    options.features_per_query = 2000;
    options.seed = 11;
    const std::string data = s->dir + "/scene";
    if (Status st = synth::RunSynth(options, data); !st.ok()) { ADD_FAILURE() << st.ToString(); return nullptr; }
    BuildOptions build;
    build.sparse_dir = data + "/map";
    build.database_path = data + "/map/database.db";
    build.out_path = s->dir + "/model.cpfm";
    if (auto report = BuildModel(build); !report.ok()) { ADD_FAILURE() << report.status().ToString(); return nullptr; }
    auto model = Model::Open(build.out_path);
    if (!model.ok()) { ADD_FAILURE() << model.status().ToString(); return nullptr; }
    s->model = *model;
    auto content = ReadModelContent(*s->model);
    if (!content.ok()) { ADD_FAILURE() << content.status().ToString(); return nullptr; }
    auto baseline = BuildFullDescriptorModel(build, *content);
    if (!baseline.ok()) { ADD_FAILURE() << baseline.status().ToString(); return nullptr; }
    s->baseline = std::make_shared<const FullDescriptorModel>(std::move(baseline).value());
    auto queries = LoadQuerySet(data + "/queries/queries_with_intrinsics.txt",
                                data + "/queries/query_features.db", data + "/queries/reference_poses.txt");
    if (!queries.ok()) { ADD_FAILURE() << queries.status().ToString(); return nullptr; }
    s->queries = std::move(queries).value();
    return s;
  }();
  return scene.get();
}

std::vector<MethodVariant> ShippedMethods() {
  const char* source = std::getenv("CPFLOC_SOURCE_DIR");
  if (source == nullptr) return {};
  auto variants = ReadMethodVariants(std::string(source) + "/configs/hard_benchmark_methods.txt");
  return variants.ok() ? *variants : std::vector<MethodVariant>{};
}

class MethodRunnerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    scene_ = SmallScene();
    ASSERT_NE(scene_, nullptr);
    variants_ = ShippedMethods();
    ASSERT_FALSE(variants_.empty());
  }

  std::vector<std::unique_ptr<MethodLocalizer>> MakeMethods(const std::vector<FocalMode>& focals) {
    std::vector<std::unique_ptr<MethodLocalizer>> methods;
    for (FocalMode focal : focals) {
      for (const MethodVariant& v : variants_) {
        auto method = MethodLocalizer::Create(v, focal, scene_->model, scene_->baseline);
        EXPECT_TRUE(method.ok()) << method.status().ToString();
        if (method.ok()) methods.push_back(std::move(method).value());
      }
    }
    return methods;
  }

  static std::vector<const MethodLocalizer*> Pointers(const std::vector<std::unique_ptr<MethodLocalizer>>& methods) {
    std::vector<const MethodLocalizer*> pointers;
    for (const auto& m : methods) pointers.push_back(m.get());
    return pointers;
  }

  const Scene* scene_ = nullptr;
  std::vector<MethodVariant> variants_;
};

const MethodOutcome& Outcome(const std::vector<MethodOutcome>& outcomes, const std::string& name,
                             FocalMode focal) {
  for (const MethodOutcome& o : outcomes) {
    if (o.method->variant().name == name && o.method->focal() == focal) return o;
  }
  ADD_FAILURE() << "no outcome " << name;
  return outcomes.front();
}

TEST_F(MethodRunnerTest, EveryVariantRunsOnTheSameQueriesAndSwitchesWhatItNames) {
  const auto methods = MakeMethods({FocalMode::kKnown, FocalMode::kUnknown});
  ASSERT_EQ(methods.size(), 2 * variants_.size());
  auto outcomes = RunMethods(Pointers(methods), scene_->queries);
  ASSERT_TRUE(outcomes.ok()) << outcomes.status().ToString();
  const size_t n = scene_->queries.queries.size();
  for (const MethodOutcome& o : *outcomes) {
    ASSERT_EQ(o.results.size(), n);
    EXPECT_EQ(o.report.num_queries, n);
    EXPECT_EQ(o.report.label, o.method->variant().name);
    const CurveRecord record = MakeCurveRecord({"small", "none", 0}, o, std::nullopt);
    EXPECT_EQ(record.num_localized, o.report.num_localized);
    EXPECT_LE(record.num_within, record.num_localized);
  }
  for (FocalMode focal : {FocalMode::kKnown, FocalMode::kUnknown}) {
    const MethodOutcome& full = Outcome(*outcomes, "full", focal);
    EXPECT_GE(full.report.num_localized, n - 1) << "the small scene is easy";
    const MethodOutcome& voting = Outcome(*outcomes, "baseline_voting", focal);
    const MethodOutcome& no_qsr = Outcome(*outcomes, "without_qsr", focal);
    const MethodOutcome& plain = Outcome(*outcomes, "paper_plain", focal);
    const MethodOutcome& descriptors = Outcome(*outcomes, "full_descriptors", focal);
    EXPECT_GT(descriptors.method->model_bytes(), full.method->model_bytes());
    size_t selections_differ = 0, full_passed = 0, full_matches = 0;
    for (size_t i = 0; i < n; ++i) {
      // Baseline voting skips the ratio test; the full method's rejects some matches.
      EXPECT_EQ(voting.results[i].cascade.num_ratio_test_passed, voting.results[i].cascade.num_matches);
      full_passed += full.results[i].cascade.num_ratio_test_passed;
      full_matches += full.results[i].cascade.num_matches;
      // Without QSR the same numbers of VFC / VFC-I are taken by score alone.
      EXPECT_EQ(no_qsr.results[i].cascade.num_selected, full.results[i].cascade.num_selected);
      selections_differ += no_qsr.results[i].pose.auxiliary_inliers != full.results[i].pose.auxiliary_inliers;
      // The paper's plain configuration: no refinement, all 1000 final iterations.
      if (plain.results[i].success) {
        EXPECT_EQ(plain.results[i].pose.refinement_ms, 0.0);
        EXPECT_EQ(plain.results[i].pose.final_iterations, 1000u);
      }
      EXPECT_EQ(descriptors.results[i].cascade.num_selected, 0u);  // no cascade in the baseline
    }
    EXPECT_GT(selections_differ, 0u) << "QSR off changed no auxiliary pose";
    EXPECT_LT(full_passed, full_matches) << "the ratio test rejected nothing";
  }
  // PFL keeps hypotheses to take the median focal of; without PFL there is one best hypothesis.
  const MethodOutcome& pfl = Outcome(*outcomes, "full", FocalMode::kUnknown);
  const MethodOutcome& no_pfl = Outcome(*outcomes, "without_pfl", FocalMode::kUnknown);
  for (size_t i = 0; i < n; ++i) {
    EXPECT_GT(pfl.results[i].pose.pfl_hypothesis_focals.size(), 1u);
    EXPECT_TRUE(no_pfl.results[i].pose.pfl_hypothesis_focals.empty());
    EXPECT_FALSE(pfl.results[i].pose.focal_known);
    EXPECT_TRUE(Outcome(*outcomes, "full", FocalMode::kKnown).results[i].pose.focal_known);
  }
}

TEST_F(MethodRunnerTest, StageAnalysisAgreesWithTheLocalizerDiagnostics) {
  const auto methods = MakeMethods({FocalMode::kKnown});
  auto outcomes = RunMethods(Pointers(methods), scene_->queries);
  ASSERT_TRUE(outcomes.ok()) << outcomes.status().ToString();
  std::map<std::string, const colmap::NamedPose*> references;
  for (const auto& pose : scene_->queries.references) references[pose.name] = &pose;
  for (const MethodOutcome& o : *outcomes) {
    if (o.method->variant().engine != MethodEngine::kCpf) continue;
    auto analyzer = StageAnalyzer::Create(scene_->model, o.method->options());
    ASSERT_TRUE(analyzer.ok()) << analyzer.status().ToString();
    std::vector<StageAnalysis> analyses;
    for (size_t i = 0; i < o.results.size(); ++i) {
      const colmap::NamedPose& reference = *references.at(scene_->queries.entries[i].name);
      auto a = (*analyzer)->Analyze(scene_->queries.queries[i].view(), reference.cam_from_world_rotation,
                                    reference.cam_from_world_translation, o.results[i]);
      ASSERT_TRUE(a.ok()) << a.status().ToString();
      const CascadeDiagnostics& d = o.results[i].cascade;
      SCOPED_TRACE(o.method->variant().name + " query " + std::to_string(i));
      EXPECT_EQ(a->matches.total, d.num_matches);
      EXPECT_EQ(a->pool.total, d.num_pool);
      EXPECT_EQ(a->feature_confident.total, d.num_feature_confident);
      EXPECT_EQ(a->visibility_confident.total, d.num_visibility_confident);
      EXPECT_EQ(a->visibility_pool.total, d.num_visibility_pool);
      EXPECT_EQ(a->selection_candidates.total, d.num_vfc + d.num_vfc_inferred);
      EXPECT_EQ(a->selection.total, d.num_selected);
      EXPECT_EQ(a->final_inliers.total, o.results[i].num_inliers);
      // Later stages keep subsets of the earlier ones' correct matches.
      EXPECT_LE(a->pool.correct, a->matches.correct);
      EXPECT_LE(a->feature_confident.correct, a->pool.correct);
      EXPECT_LE(a->visibility_confident.correct, a->visibility_pool.correct);
      EXPECT_LE(a->visibility_pool.correct, a->pool.correct);
      EXPECT_LE(a->selection.correct, a->selection_candidates.correct);
      EXPECT_LE(a->keypoints_with_correct_match, a->matches.correct);
      // A localized query's inliers are correct (the criterion agrees with the pose).
      EXPECT_GT(a->matches.correct, 100u);
      if (o.results[i].success) {
        EXPECT_GE(a->final_inliers.correct, 0.95 * a->final_inliers.total);
      }
      analyses.push_back(*a);
    }
    const StageSummary summary = SummarizeStages(analyses, 12);
    ASSERT_EQ(summary.stage_names.size(), 8u);
    // Every query of the easy scene has far more than 12 keypoints with a correct match.
    EXPECT_EQ(summary.num_queries_matchable, static_cast<int>(analyses.size()));
    EXPECT_EQ(SummarizeStages(analyses, 1000000).num_queries_matchable, 0);
    EXPECT_EQ(summary.stage_names.front(), "matches");
    EXPECT_EQ(summary.stage_names.back(), "final_inliers");
  }
}

TEST_F(MethodRunnerTest, FewerKeypointsLocalizeLess) {
  const auto methods = MakeMethods({FocalMode::kKnown});
  QuerySet degraded = scene_->queries;
  QueryDegradation degradation;
  degradation.keep_fraction = 0.012;  // 2,000 -> 24 keypoints, half of them outliers
  for (size_t i = 0; i < degraded.queries.size(); ++i) {
    auto q = DegradeQuery(scene_->queries.queries[i], degradation, nullptr, i);
    ASSERT_TRUE(q.ok());
    degraded.queries[i] = std::move(q).value();
  }
  auto easy = RunMethods(Pointers(methods), scene_->queries);
  auto hard = RunMethods(Pointers(methods), degraded);
  ASSERT_TRUE(easy.ok() && hard.ok());
  size_t easy_total = 0, hard_total = 0;
  for (size_t m = 0; m < methods.size(); ++m) {
    EXPECT_LE((*hard)[m].report.num_localized, (*easy)[m].report.num_localized) << methods[m]->variant().name;
    easy_total += (*easy)[m].report.num_localized;
    hard_total += (*hard)[m].report.num_localized;
  }
  EXPECT_LT(hard_total, easy_total);
  EXPECT_LT((*hard)[0].report.num_localized, (*hard)[0].report.num_queries) << "24 keypoints still localize all";
}

// coarse_probes is fixed per Localizer: a variant that changes it gets its own and quantizes
// differently (issue 11's "probes 2 vs 4" is such a variant).
TEST_F(MethodRunnerTest, CoarseProbesVariantGetsItsOwnLocalizer) {
  auto two = MethodLocalizer::Create({"probes2", MethodEngine::kCpf, "dubrovnik", {}}, FocalMode::kKnown,
                                     scene_->model, nullptr);
  auto four = MethodLocalizer::Create({"probes4", MethodEngine::kCpf, "dubrovnik", {"coarse_probes=4"}},
                                      FocalMode::kKnown, scene_->model, nullptr);
  ASSERT_TRUE(two.ok() && four.ok());
  EXPECT_EQ((*four)->options().coarse_probes, 4u);
  auto outcomes = RunMethods({two->get(), four->get()}, scene_->queries);
  ASSERT_TRUE(outcomes.ok()) << outcomes.status().ToString();
  size_t differ = 0;
  for (size_t i = 0; i < scene_->queries.queries.size(); ++i) {
    differ += (*outcomes)[0].results[i].cascade.num_matches != (*outcomes)[1].results[i].cascade.num_matches;
  }
  EXPECT_GT(differ, 0u);
}

// Step 10 on the whole pool M (ours) against the paper's M^{d(k1)}: with k1 = 4 of the scene's
// 30 images the visibility pool leaves matches out; the aux pose is the same, so the whole pool
// keeps a superset under it, and at least as many queries localize.
TEST_F(MethodRunnerTest, WholePoolStepTenKeepsASupersetOfTheVisibilityPoolsMatches) {
  auto whole = MethodLocalizer::Create({"whole", MethodEngine::kCpf, "dubrovnik", {"top_k=4", "top_k1=4"}},
                                       FocalMode::kKnown, scene_->model, nullptr);
  auto paper = MethodLocalizer::Create(
      {"paper_step10", MethodEngine::kCpf, "dubrovnik", {"top_k=4", "top_k1=4", "geometry_filter_whole_pool=0"}},
      FocalMode::kKnown, scene_->model, nullptr);
  ASSERT_TRUE(whole.ok() && paper.ok());
  ASSERT_TRUE((*whole)->options().pose.geometry_filter_whole_pool);
  ASSERT_FALSE((*paper)->options().pose.geometry_filter_whole_pool);
  auto outcomes = RunMethods({whole->get(), paper->get()}, scene_->queries);
  ASSERT_TRUE(outcomes.ok()) << outcomes.status().ToString();
  size_t more = 0;
  for (size_t i = 0; i < scene_->queries.queries.size(); ++i) {
    const LocalizationResult& w = (*outcomes)[0].results[i];
    const LocalizationResult& p = (*outcomes)[1].results[i];
    SCOPED_TRACE(scene_->queries.entries[i].name);
    ASSERT_LT(p.cascade.num_visibility_pool, p.cascade.num_pool);  // k1 = 4 leaves matches out
    EXPECT_EQ(w.pose.auxiliary_inliers, p.pose.auxiliary_inliers);
    EXPECT_GE(w.pose.num_geometry_filtered, p.pose.num_geometry_filtered);
    EXPECT_LE(p.pose.num_geometry_filtered, p.cascade.num_visibility_pool);
    more += w.pose.num_geometry_filtered > p.pose.num_geometry_filtered;
  }
  EXPECT_GT(more, 0u);
  EXPECT_GE((*outcomes)[0].report.num_localized, (*outcomes)[1].report.num_localized);
}

TEST_F(MethodRunnerTest, FullDescriptorsNeedTheBaselineModel) {
  const MethodVariant full{"fd", MethodEngine::kFullDescriptors, "dubrovnik", {}};
  auto method = MethodLocalizer::Create(full, FocalMode::kKnown, scene_->model, nullptr);
  ASSERT_FALSE(method.ok());
  EXPECT_NE(method.status().message().find("'fd'"), std::string::npos) << method.status().ToString();
}

}  // namespace
}  // namespace cpfloc
