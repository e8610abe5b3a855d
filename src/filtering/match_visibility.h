// The images that see each pool match's point, gathered once per query (speed only: voting, the
// visibility selection and the two-step selection read the same lists in the same order).
//
// Read per match, the visibility graph costs two dependent random reads into arrays of tens of
// MB at city scale (offsets, then image ids), and three stages read them, each for its own
// subset of the pool. Gathered once in point order (a radix sort of the pool's point ids), those
// reads ascend through memory; the stages then read a few hundred KB laid out by match.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <utility>
#include <vector>

#include "matching/match.h"
#include "model/views.h"

namespace cpfloc {

class MatchVisibility {
 public:
  // Calls f(image) for every image that sees match `match`'s point, in the visibility graph's
  // order (none for a point id beyond the model).
  template <typename F>
  void ForEachImage(size_t match, F&& f) const {
    for (uint32_t i = offsets_[match], e = offsets_[match + 1]; i < e; ++i) f(images_[i]);
  }
  size_t num_matches() const { return offsets_.empty() ? 0 : offsets_.size() - 1; }

  // Gathers the lists of every match of `pool`. `point_order`: the pool's keys already sorted by
  // point (SortMatchesByPoint's form, e.g. kept from the ratio test's sort); empty, or of another
  // size than the pool: sorted here.
  void Gather(std::span<const Match> pool, const VisibilityView& visibility,
              std::span<const uint64_t> point_order = {});

 private:
  std::vector<uint32_t> offsets_;  // pool.size() + 1, into images_
  std::vector<uint32_t> images_;
  // Gather's buffers when it sorts the keys itself (no point_order handed in).
  std::vector<uint64_t> keys_;
  std::vector<uint64_t> sorted_;
  std::vector<std::pair<uint32_t, uint32_t>> ranges_;  // per sorted key: its list in the graph
};

}  // namespace cpfloc
