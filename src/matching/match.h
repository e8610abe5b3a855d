// One 2D-3D match m = {q <-> p} of METHOD.md step 2 and the scores later stages attach to it.
#pragma once

#include <cstdint>

namespace cpfloc {

struct Match {
  uint32_t query_index = 0;       // q: index of the query descriptor / keypoint
  uint32_t point_id = 0;          // p: 3D point id of the model
  uint32_t hamming_distance = 0;  // h(s_q, s_p), step 2
  double image_ratio = 0;         // t(m), image-side ratio, step 3 / Eq. 1
  double model_ratio = 0;         // t'(m), model-side ratio, step 3 / Eq. 2
  double bilateral_score = 0;     // T(m) = t'(m) if t(m) >= phi else 0, step 3 / Eq. 3
  double score = 0;               // E(m) = T(m) w(h), step 4 / Eq. 5
  double updated_score = 0;       // E'(m), step 7 / Eq. 8 (equals E(m) unless promoted)
};

}  // namespace cpfloc
