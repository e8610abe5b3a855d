// METHOD.md step 9, the principal focal length (PFL, paper Sec. 3.3): of the RANSAC hypotheses
// kept by the auxiliary pose, the top `max_hypotheses` whose inlier count is > ratio * epsilon
// (epsilon = the best count); the auxiliary pose is the one whose focal is the median of theirs.
#pragma once

#include <cstddef>
#include <span>

#include "geometry/absolute_pose_estimators.h"

namespace cpfloc {

// Which hypothesis is "the median" of an even count (the paper does not say).
enum class EvenMedian {
  kMoreInliers,  // of the two middle focals, the one with more inliers (the lower on a tie); ours
  kLower,        // the lower middle focal, as the authors' code
};

// The hypothesis PFL picks, or nullptr when none qualifies (an empty list, all counts 0, a
// ratio of 1, max_hypotheses 0). Qualifying: num_inliers > ratio *
// epsilon (strictly, as the paper writes "more than 0.7 epsilon"). More than `max_hypotheses`
// qualifying: the ones with most inliers (ties: earlier in the list). The median must be one of
// the hypotheses; an even count resolves by `even`. Equal focals keep the list order.
const PoseHypothesis* PrincipalFocalHypothesis(std::span<const PoseHypothesis> hypotheses,
                                               double ratio, size_t max_hypotheses,
                                               EvenMedian even = EvenMedian::kMoreInliers);

}  // namespace cpfloc
