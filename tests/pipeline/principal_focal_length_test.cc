// METHOD.md step 9, the principal focal length: which hypothesis PFL picks.
#include "pipeline/principal_focal_length.h"

#include <gtest/gtest.h>

#include <vector>

namespace cpfloc {
namespace {

PoseHypothesis H(size_t inliers, double focal) {
  PoseHypothesis h;
  h.num_inliers = inliers;
  h.focal = focal;
  h.cam_from_world.translation.x() = focal;  // tells the hypotheses apart beyond their focal
  return h;
}

TEST(PrincipalFocalHypothesisTest, MedianFocalOfTheQualifyingHypotheses) {
  // epsilon = 50: > 35 qualifies. Qualifying focals 1500, 1400, 1450, 1300, 1420 -> median 1420.
  const std::vector<PoseHypothesis> hypotheses = {H(50, 1500), H(48, 1400), H(46, 1450),
                                                  H(40, 1300), H(36, 1420), H(30, 900)};
  const PoseHypothesis* pick = PrincipalFocalHypothesis(hypotheses, 0.7, 10);
  ASSERT_NE(pick, nullptr);
  EXPECT_EQ(pick->focal, 1420);
  EXPECT_EQ(pick, &hypotheses[4]);  // one of the hypotheses, not a copy or a blend
}

TEST(PrincipalFocalHypothesisTest, QualifiesOnlyStrictlyAboveRatioTimesBest) {
  // epsilon = 100, 0.7 epsilon = 70: 70 is out (the paper's "more than"), 71 in.
  // In: 100 (f 1000), 71 (f 3000) -> even count of two: the one with more inliers.
  std::vector<PoseHypothesis> hypotheses = {H(100, 1000), H(71, 3000), H(70, 2000)};
  EXPECT_EQ(PrincipalFocalHypothesis(hypotheses, 0.7, 10)->focal, 1000);
  // 70 in (0.69 * 100 = 69): three in, focals 1000, 2000, 3000 -> 2000.
  EXPECT_EQ(PrincipalFocalHypothesis(hypotheses, 0.69, 10)->focal, 2000);
}

TEST(PrincipalFocalHypothesisTest, AtMostTenByInlierCount) {
  // 14 qualifying (all > 0.7 * 100). The top 10 by inliers are 100 ... 91 with focals
  // 1000 + 10 k (k = 0..9); the four weakest (90 ... 87) carry huge focals that would drag a
  // median over all 14 upwards. Top-10 focals 1000..1090: the middle pair 1040 (96 inliers)
  // and 1050 (95): more inliers -> 1040.
  std::vector<PoseHypothesis> hypotheses;
  for (int k = 0; k < 10; ++k) hypotheses.push_back(H(100 - k, 1000 + 10 * k));
  for (int k = 0; k < 4; ++k) hypotheses.push_back(H(90 - k, 9000 + k));
  const PoseHypothesis* pick = PrincipalFocalHypothesis(hypotheses, 0.7, 10);
  ASSERT_NE(pick, nullptr);
  EXPECT_EQ(pick->focal, 1040);
  // max_hypotheses 3: the top 3 (1000, 1010, 1020) -> 1010.
  EXPECT_EQ(PrincipalFocalHypothesis(hypotheses, 0.7, 3)->focal, 1010);
}

TEST(PrincipalFocalHypothesisTest, TiesKeepTheListOrder) {
  // An inlier tie at the top-1 cut: the earlier in the list stays.
  const std::vector<PoseHypothesis> tied = {H(90, 1100), H(90, 1200)};
  EXPECT_EQ(PrincipalFocalHypothesis(tied, 0.7, 1)->focal, 1100);
  const std::vector<PoseHypothesis> reordered = {H(90, 1200), H(90, 1100)};
  EXPECT_EQ(PrincipalFocalHypothesis(reordered, 0.7, 1)->focal, 1200);
  // Even count with equal inliers in the middle pair: the lower focal.
  const std::vector<PoseHypothesis> pair = {H(90, 1300), H(90, 1100)};
  EXPECT_EQ(PrincipalFocalHypothesis(pair, 0.7, 10)->focal, 1100);
  // Equal focals keep the list order: the middle of three is the second listed.
  const std::vector<PoseHypothesis> same = {H(80, 1000), H(90, 1000), H(85, 1000)};
  EXPECT_EQ(PrincipalFocalHypothesis(same, 0.7, 10), &same[1]);
}

TEST(PrincipalFocalHypothesisTest, EvenCountRules) {
  // Focals 1000 (90), 1100 (80), 1200 (95), 1300 (85): middle pair 1100 (80) and 1200 (95).
  std::vector<PoseHypothesis> hypotheses = {H(90, 1000), H(80, 1100), H(95, 1200), H(85, 1300)};
  EXPECT_EQ(PrincipalFocalHypothesis(hypotheses, 0.7, 10)->focal, 1200);  // more inliers
  EXPECT_EQ(PrincipalFocalHypothesis(hypotheses, 0.7, 10, EvenMedian::kLower)->focal, 1100);
}

TEST(PrincipalFocalHypothesisTest, NoneQualifying) {
  EXPECT_EQ(PrincipalFocalHypothesis({}, 0.7, 10), nullptr);
  const std::vector<PoseHypothesis> zero = {H(0, 1000), H(0, 2000)};
  EXPECT_EQ(PrincipalFocalHypothesis(zero, 0.7, 10), nullptr);
  // Ratio 1: nothing is more than epsilon itself.
  const std::vector<PoseHypothesis> some = {H(50, 1000), H(40, 2000)};
  EXPECT_EQ(PrincipalFocalHypothesis(some, 1.0, 10), nullptr);
  EXPECT_EQ(PrincipalFocalHypothesis(some, 0.7, 0), nullptr);
  // A single hypothesis is its own median.
  const std::vector<PoseHypothesis> one = {H(12, 1234)};
  EXPECT_EQ(PrincipalFocalHypothesis(one, 0.7, 10)->focal, 1234);
}

// The situation PFL is for (paper Sec. 3.3): few correct matches, and a co-planar degenerate
// sample puts the camera far away with an unrealistic focal and the most inliers. The other top
// hypotheses agree on a realistic focal near 1400 px: PFL picks one of them; the most-inlier
// rule (and "without PFL") would take the 9,000 px one.
TEST(PrincipalFocalHypothesisTest, DegenerateMostInlierHypothesisIsNotPicked) {
  const std::vector<PoseHypothesis> hypotheses = {
      H(31, 9000),  // degenerate: most inliers, unrealistic focal
      H(28, 1402), H(27, 1395), H(27, 1410), H(26, 1388), H(25, 1420),
      H(25, 1399), H(24, 1405), H(23, 1380), H(22, 6500),  // 22 > 0.7 * 31 = 21.7
      H(21, 1401)};                                         // not > 21.7: out
  const PoseHypothesis* most_inliers = &hypotheses[0];
  const PoseHypothesis* pick = PrincipalFocalHypothesis(hypotheses, 0.7, 10);
  ASSERT_NE(pick, nullptr);
  EXPECT_NE(pick, most_inliers);
  EXPECT_NEAR(pick->focal, 1400, 10);
  // Sorted top-10 focals: 1380 1388 1395 1399 1402 1405 1410 1420 6500 9000 -> middle pair
  // 1402 (28) and 1405 (24): more inliers -> 1402; lower median -> 1402 as well.
  EXPECT_EQ(pick->focal, 1402);
  EXPECT_EQ(PrincipalFocalHypothesis(hypotheses, 0.7, 10, EvenMedian::kLower)->focal, 1402);
}

}  // namespace
}  // namespace cpfloc
