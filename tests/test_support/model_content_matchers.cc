#include "test_support/model_content_matchers.h"

#include <gtest/gtest.h>

namespace cpfloc::testing {

void ExpectModelArraysEqual(const ModelContent& a, const ModelContent& b) {
  EXPECT_EQ(a.num_words, b.num_words);
  EXPECT_EQ(a.coarse_centroids, b.coarse_centroids);
  EXPECT_EQ(a.coarse_word_offsets, b.coarse_word_offsets);
  EXPECT_EQ(a.word_centroids, b.word_centroids);
  EXPECT_EQ(a.signature_bits, b.signature_bits);
  EXPECT_EQ(a.projection_seed, b.projection_seed);
  EXPECT_EQ(a.projection, b.projection);
  EXPECT_EQ(a.thresholds, b.thresholds);
  EXPECT_EQ(a.word_entry_offsets, b.word_entry_offsets);
  EXPECT_EQ(a.entry_point_ids, b.entry_point_ids);
  EXPECT_EQ(a.entry_signatures, b.entry_signatures);
  EXPECT_EQ(a.origin, b.origin);
  EXPECT_EQ(a.point_offsets_xyz, b.point_offsets_xyz);
  EXPECT_EQ(a.point_colmap_ids, b.point_colmap_ids);
  EXPECT_EQ(a.point_image_offsets, b.point_image_offsets);
  EXPECT_EQ(a.point_image_ids, b.point_image_ids);
  ASSERT_EQ(a.images.size(), b.images.size());
  for (size_t i = 0; i < a.images.size(); ++i) {
    SCOPED_TRACE("image " + std::to_string(i));
    EXPECT_EQ(a.images[i].name, b.images[i].name);
    EXPECT_EQ(a.images[i].colmap_image_id, b.images[i].colmap_image_id);
    EXPECT_EQ(a.images[i].camera_index, b.images[i].camera_index);
    EXPECT_EQ(a.images[i].num_points_seen, b.images[i].num_points_seen);
    EXPECT_EQ(a.images[i].cam_from_world_rotation, b.images[i].cam_from_world_rotation);
    EXPECT_EQ(a.images[i].cam_from_world_translation, b.images[i].cam_from_world_translation);
  }
  ASSERT_EQ(a.cameras.size(), b.cameras.size());
  for (size_t i = 0; i < a.cameras.size(); ++i) {
    EXPECT_EQ(a.cameras[i].colmap_camera_id, b.cameras[i].colmap_camera_id);
    EXPECT_EQ(a.cameras[i].model_id, b.cameras[i].model_id);
    EXPECT_EQ(a.cameras[i].width, b.cameras[i].width);
    EXPECT_EQ(a.cameras[i].height, b.cameras[i].height);
    EXPECT_EQ(a.cameras[i].params, b.cameras[i].params);
  }
}

}  // namespace cpfloc::testing
