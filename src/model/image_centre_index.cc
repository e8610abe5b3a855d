#include "model/image_centre_index.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>

#include <Eigen/Geometry>

namespace cpfloc {
namespace {

void Arrange(std::vector<uint32_t>& order, const std::vector<float>& centres, size_t begin,
             size_t end, int depth) {
  while (end - begin > 1) {
    const size_t middle = begin + (end - begin) / 2;
    const int axis = depth % 3;
    std::nth_element(order.begin() + static_cast<ptrdiff_t>(begin),
                     order.begin() + static_cast<ptrdiff_t>(middle),
                     order.begin() + static_cast<ptrdiff_t>(end), [&](uint32_t a, uint32_t b) {
                       const float ca = centres[3ull * a + axis], cb = centres[3ull * b + axis];
                       return ca != cb ? ca < cb : a < b;
                     });
    Arrange(order, centres, begin, middle, depth + 1);
    begin = middle + 1;
    ++depth;
  }
}

// The k-d property of [begin, end): every centre of the left part <= the node along its axis,
// of the right part >= it.
Status CheckNode(const ImageCentreIndexView& index, size_t begin, size_t end, int depth,
                 const std::string& label) {
  while (end - begin > 1) {
    const size_t middle = begin + (end - begin) / 2;
    const int axis = depth % 3;
    const float split = index.centres_xyz[3ull * index.kd_order[middle] + axis];
    for (size_t i = begin; i < end; ++i) {
      const float c = index.centres_xyz[3ull * index.kd_order[i] + axis];
      if ((i < middle && c > split) || (i > middle && c < split)) {
        return InvalidArgumentError(label + ": position " + std::to_string(i) +
                                    " breaks the k-d order of the node at position " +
                                    std::to_string(middle) + " (axis " + std::to_string(axis) + ")");
      }
    }
    CPFLOC_RETURN_IF_ERROR(CheckNode(index, begin, middle, depth + 1, label));
    begin = middle + 1;
    ++depth;
  }
  return Status::Ok();
}

}  // namespace

ImageCentreIndexArrays BuildImageCentreIndex(std::span<const ModelImageInfo> images,
                                             const std::array<double, 3>& origin) {
  ImageCentreIndexArrays arrays;
  arrays.centres_xyz.reserve(3 * images.size());
  for (const ModelImageInfo& image : images) {
    const auto& q = image.cam_from_world_rotation;
    const auto& t = image.cam_from_world_translation;
    const Eigen::Matrix3d rotation = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix();
    const Eigen::Vector3d centre = -rotation.transpose() * Eigen::Vector3d(t[0], t[1], t[2]);
    for (int i = 0; i < 3; ++i) arrays.centres_xyz.push_back(static_cast<float>(centre[i] - origin[i]));
  }
  arrays.kd_order.resize(images.size());
  std::iota(arrays.kd_order.begin(), arrays.kd_order.end(), 0u);
  Arrange(arrays.kd_order, arrays.centres_xyz, 0, arrays.kd_order.size(), 0);
  return arrays;
}

Status ValidateImageCentreIndex(const ImageCentreIndexView& index, uint32_t num_images,
                                const std::string& label) {
  if (index.centres_xyz.size() != 3ull * num_images || index.kd_order.size() != num_images) {
    return InvalidArgumentError(label + ": " + std::to_string(index.centres_xyz.size()) +
                                " centre values and " + std::to_string(index.kd_order.size()) +
                                " ids for " + std::to_string(num_images) +
                                " images (must be 3 and 1 per image)");
  }
  for (size_t i = 0; i < index.centres_xyz.size(); ++i) {
    if (!std::isfinite(index.centres_xyz[i])) {
      return InvalidArgumentError(label + ": centre of image " + std::to_string(i / 3) +
                                  " is not finite");
    }
  }
  std::vector<char> seen(num_images, 0);
  for (size_t i = 0; i < index.kd_order.size(); ++i) {
    const uint32_t image = index.kd_order[i];
    if (image >= num_images || seen[image]) {
      return InvalidArgumentError(label + ": id " + std::to_string(image) + " at position " +
                                  std::to_string(i) + (image >= num_images ? " is >= the " +
                                  std::to_string(num_images) + " images" : " appears twice"));
    }
    seen[image] = 1;
  }
  return CheckNode(index, 0, index.kd_order.size(), 0, label);
}

}  // namespace cpfloc
