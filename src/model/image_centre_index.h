// The spatial index of the database images' camera centres (model format version 2, issue 15):
// a pose prior restricts voting to the images whose centres lie within its radius.
//
// Stored as two optional sections (model/format.h): ICTR, the centres as float offsets from the
// model's origin (the points' local frame), and ISPX, the image ids in the order of an implicit
// balanced k-d tree over those centres: the node of the range [begin, end) is element
// (begin + end) / 2, its split axis is depth % 3 (x, y, z), the left subtree [begin, middle)
// holds centres <= the node's along that axis and the right one (middle, end) centres >= it.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "model/model_content.h"
#include "util/status.h"

namespace cpfloc {

struct ImageCentreIndexView {
  std::span<const float> centres_xyz;  // num_images x 3, local frame
  std::span<const uint32_t> kd_order;  // num_images: image ids in k-d tree order

  bool empty() const { return kd_order.empty(); }
  size_t num_images() const { return kd_order.size(); }
  Eigen::Vector3d centre(uint32_t image) const {
    const float* c = centres_xyz.data() + 3ull * image;
    return {c[0], c[1], c[2]};
  }

  // Calls f(image) for every image whose centre lies within `radius` of `query` (local frame),
  // in no particular order. O(log n + answers) for small radii.
  template <typename F>
  void ForEachWithin(const Eigen::Vector3d& query, double radius, F&& f) const {
    Visit(0, kd_order.size(), 0, query, radius, radius * radius, f);
  }

 private:
  template <typename F>
  void Visit(size_t begin, size_t end, int depth, const Eigen::Vector3d& query, double radius,
             double squared_radius, F& f) const {
    while (begin < end) {
      const size_t middle = begin + (end - begin) / 2;
      const uint32_t image = kd_order[middle];
      const Eigen::Vector3d c = centre(image);
      if ((c - query).squaredNorm() <= squared_radius) f(image);
      const int axis = depth % 3;
      const double delta = query[axis] - c[axis];
      ++depth;
      // Recurse into the near side, loop on the far side only when the ball crosses the plane.
      if (delta <= 0) {
        Visit(begin, middle, depth, query, radius, squared_radius, f);
        if (-delta > radius) return;
        begin = middle + 1;
      } else {
        Visit(middle + 1, end, depth, query, radius, squared_radius, f);
        if (delta > radius) return;
        end = middle;
      }
    }
  }
};

// The index's arrays for `images` (camera centre = -R^T t, minus `origin`).
struct ImageCentreIndexArrays {
  std::vector<float> centres_xyz;
  std::vector<uint32_t> kd_order;
};
ImageCentreIndexArrays BuildImageCentreIndex(std::span<const ModelImageInfo> images,
                                             const std::array<double, 3>& origin);

// Checked at load: sizes, finite centres, kd_order a permutation of [0, num_images) and the k-d
// property at every node. InvalidArgument naming `label` and the first violation.
Status ValidateImageCentreIndex(const ImageCentreIndexView& index, uint32_t num_images,
                                const std::string& label);

}  // namespace cpfloc
