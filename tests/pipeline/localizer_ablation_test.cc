// The ablation and beyond-the-paper switches run end to end and still localize the castle
// queries; their errors are printed for docs/BENCHMARKS.md.
#include <gtest/gtest.h>

#include <cctype>
#include <ostream>

#include "pipeline/castle_test_data.h"

namespace cpfloc::testing {
namespace {

struct Ablation {
  const char* name;
  void (*apply)(LocalizerOptions&);
};

const Ablation kAblations[] = {
    {"baseline voting", [](LocalizerOptions& o) { o.cascade.baseline_voting = true; }},
    {"baseline voting, tau 11",
     [](LocalizerOptions& o) {
       o.cascade.baseline_voting = true;
       o.cascade.hamming_threshold = 11;  // the paper's best baseline (Sec. 4.4)
     }},
    {"without QSR", [](LocalizerOptions& o) { o.cascade.spatial_reconfiguration = false; }},
    {"without PFL", [](LocalizerOptions& o) { o.pose.principal_focal_length = false; }},
    {"without refinement", [](LocalizerOptions& o) { o.pose.refine_final_pose = false; }},
    {"LO-RANSAC", [](LocalizerOptions& o) { o.pose.local_optimization = true; }},
};

// gtest prints the parameter in test listings.
void PrintTo(const Ablation& ablation, std::ostream* os) { *os << ablation.name; }

class AblationTest : public CastleTest, public ::testing::WithParamInterface<Ablation> {};

TEST_P(AblationTest, LocalizesEveryCastleQueryInBothFocalModes) {
  const Ablation& ablation = GetParam();
  for (const FocalMode mode : {FocalMode::kKnown, FocalMode::kUnknown}) {
    LocalizerOptions options = localizer_->options();
    options.focal_mode = mode;
    ablation.apply(options);
    ASSERT_TRUE(options.Validate().ok());
    const auto results = LocalizeAll(*localizer_, queries_, options);
    EvaluateAndPrint(std::string(ablation.name) +
                         (mode == FocalMode::kKnown ? ", known focal" : ", unknown focal"),
                     queries_, results, references_);
    for (size_t i = 0; i < results.size(); ++i) {
      EXPECT_TRUE(results[i].success) << queries_[i].entry.name << ": " << results[i].failure_reason;
      EXPECT_GE(results[i].num_inliers, 12u) << queries_[i].entry.name;
    }
  }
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
