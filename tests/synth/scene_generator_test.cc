#include "synth/scene_generator.h"

#include <algorithm>
#include <cmath>
#include <set>

#include <gtest/gtest.h>

#include "colmap/database.h"
#include "colmap/reconstruction_io.h"
#include "test_support/datasets.h"
#include "util/descriptor.h"
#include "util/progress.h"

namespace cpfloc::synth {
namespace {

SynthOptions SmallOptions() {
  SynthOptions options;
  options.num_points = 4000;
  options.num_images = 24;
  options.num_queries = 3;
  options.features_per_query = 1500;
  options.seed = 17;
  return options;
}

class SceneGeneratorTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { Progress::SetQuiet(true); }
};

Eigen::Vector2d ProjectWith(const SyntheticScene& scene, const Eigen::Quaterniond& rotation,
                            const Eigen::Vector3d& translation, const Eigen::Vector3d& xyz,
                            double* depth) {
  const Eigen::Vector3d in_camera = rotation * xyz + translation;
  *depth = in_camera.z();
  Eigen::Vector2d pixel(-1, -1);
  scene.camera.Project(in_camera, &pixel);
  return pixel;
}

void ExpectSameScene(const SyntheticScene& a, const SyntheticScene& b) {
  ASSERT_EQ(a.reconstruction.images.size(), b.reconstruction.images.size());
  ASSERT_EQ(a.reconstruction.points3D.size(), b.reconstruction.points3D.size());
  for (const auto& [id, image] : a.reconstruction.images) {
    const colmap::Image& other = b.reconstruction.images.at(id);
    EXPECT_EQ(image.name, other.name);
    EXPECT_EQ(image.cam_from_world_rotation.coeffs(), other.cam_from_world_rotation.coeffs());
    EXPECT_EQ(image.cam_from_world_translation, other.cam_from_world_translation);
    ASSERT_EQ(image.points2D.size(), other.points2D.size());
    for (size_t j = 0; j < image.points2D.size(); ++j) {
      ASSERT_EQ(image.points2D[j].xy, other.points2D[j].xy);
      ASSERT_EQ(image.points2D[j].point3D_id, other.points2D[j].point3D_id);
    }
  }
  for (const auto& [id, point] : a.reconstruction.points3D) {
    const colmap::Point3D& other = b.reconstruction.points3D.at(id);
    ASSERT_EQ(point.xyz, other.xyz);
    ASSERT_EQ(point.track.size(), other.track.size());
    for (size_t t = 0; t < point.track.size(); ++t) {
      ASSERT_EQ(point.track[t].image_id, other.track[t].image_id);
      ASSERT_EQ(point.track[t].point2D_idx, other.track[t].point2D_idx);
    }
  }
  EXPECT_EQ(a.prototypes, b.prototypes);
  ASSERT_EQ(a.queries.size(), b.queries.size());
  for (size_t q = 0; q < a.queries.size(); ++q) {
    EXPECT_EQ(a.queries[q].cam_from_world_translation, b.queries[q].cam_from_world_translation);
    EXPECT_EQ(a.queries[q].keypoints.data, b.queries[q].keypoints.data);
    EXPECT_EQ(a.queries[q].descriptors.data, b.queries[q].descriptors.data);
  }
  for (uint32_t id : {1u, 7u}) {
    auto fa = MapImageFeatures(a, id);
    auto fb = MapImageFeatures(b, id);
    ASSERT_TRUE(fa.ok() && fb.ok());
    EXPECT_EQ(fa->keypoints.data, fb->keypoints.data);
    EXPECT_EQ(fa->descriptors.data, fb->descriptors.data);
  }
}

TEST_F(SceneGeneratorTest, SameSeedSameSceneWhateverTheThreads) {
  SynthOptions options = SmallOptions();
  options.num_threads = 1;
  auto a = GenerateScene(options);
  options.num_threads = 3;
  auto b = GenerateScene(options);
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  ExpectSameScene(*a, *b);
}

TEST_F(SceneGeneratorTest, DifferentSeedDifferentScene) {
  SynthOptions options = SmallOptions();
  auto a = GenerateScene(options);
  options.seed += 1;
  auto b = GenerateScene(options);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_NE(a->reconstruction.images.at(1).cam_from_world_translation,
            b->reconstruction.images.at(1).cam_from_world_translation);
  EXPECT_NE(a->reconstruction.points3D.at(1).xyz, b->reconstruction.points3D.at(1).xyz);
  EXPECT_NE(a->prototypes, b->prototypes);
}

TEST_F(SceneGeneratorTest, ObservationsReprojectWithinTheNoiseAndIndexTheirKeypoints) {
  SynthOptions options = SmallOptions();
  options.keypoint_noise_px = 0.7;
  auto scene = GenerateScene(options);
  ASSERT_TRUE(scene.ok()) << scene.status().ToString();
  // Noise is truncated at 3 sigma per axis; keypoints are stored as float.
  const double bound = 3.0 * std::sqrt(2.0) * options.keypoint_noise_px + 1e-3;
  double max_error = 0.0;
  for (const auto& [id, point] : scene->reconstruction.points3D) {
    for (const colmap::TrackElement& element : point.track) {
      const colmap::Image& image = scene->reconstruction.images.at(element.image_id);
      ASSERT_LT(element.point2D_idx, image.points2D.size());
      const colmap::Point2D& observation = image.points2D[element.point2D_idx];
      ASSERT_EQ(observation.point3D_id, static_cast<int64_t>(id));
      double depth = 0.0;
      const Eigen::Vector2d projection = ProjectWith(*scene, image.cam_from_world_rotation,
                                                     image.cam_from_world_translation, point.xyz, &depth);
      ASSERT_GT(depth, 0.5);
      max_error = std::max(max_error, (projection - observation.xy).norm());
      EXPECT_TRUE(scene->camera.IsInside(observation.xy, 0.0));
    }
  }
  EXPECT_LE(max_error, bound);
  EXPECT_GT(max_error, 0.5 * options.keypoint_noise_px);  // the noise is really there
}

TEST_F(SceneGeneratorTest, TrackLengthsHaveTheRequestedMean) {
  for (double mean : {3.0, 5.0, 7.0}) {
    SynthOptions options = SmallOptions();
    options.num_images = 40;  // room for long tracks
    options.mean_track_length = mean;
    options.num_queries = 0;
    auto scene = GenerateScene(options);
    ASSERT_TRUE(scene.ok()) << scene.status().ToString();
    double sum = 0.0;
    size_t longest = 0;
    for (const auto& [id, point] : scene->reconstruction.points3D) {
      ASSERT_GE(point.track.size(), 2u);
      std::set<uint32_t> images;
      for (const auto& element : point.track) images.insert(element.image_id);
      ASSERT_EQ(images.size(), point.track.size()) << "an image observes point " << id << " twice";
      sum += point.track.size();
      longest = std::max(longest, point.track.size());
    }
    const double actual = sum / scene->reconstruction.points3D.size();
    EXPECT_NEAR(actual, mean, 0.1 * mean);
    EXPECT_GT(longest, static_cast<size_t>(mean) + 2) << "no long tail";
  }
}

TEST_F(SceneGeneratorTest, OutlierKeypointsHaveTheRequestedFraction) {
  SynthOptions options = SmallOptions();
  options.outlier_fraction = 0.4;
  auto scene = GenerateScene(options);
  ASSERT_TRUE(scene.ok());
  size_t untracked = 0, total = 0;
  for (const auto& [id, image] : scene->reconstruction.images) {
    for (const auto& point2D : image.points2D) untracked += point2D.point3D_id < 0;
    total += image.points2D.size();
  }
  EXPECT_NEAR(static_cast<double>(untracked) / total, 0.4, 0.01);
  for (const SyntheticQuery& query : scene->queries) {
    EXPECT_EQ(query.keypoints.num_keypoints, options.features_per_query);
    EXPECT_NEAR(1.0 - double(query.true_correspondences.size()) / query.keypoints.num_keypoints, 0.4, 0.01);
  }
}

TEST_F(SceneGeneratorTest, QueryReferencePosesReprojectTrueCorrespondencesExactly) {
  SynthOptions options = SmallOptions();
  options.keypoint_noise_px = 0.0;
  auto scene = GenerateScene(options);
  ASSERT_TRUE(scene.ok()) << scene.status().ToString();
  ASSERT_EQ(scene->queries.size(), 3u);
  std::set<uint32_t> ids;
  for (const SyntheticQuery& query : scene->queries) {
    EXPECT_GT(query.image_id, options.num_images);
    ids.insert(query.image_id);
    ASSERT_EQ(query.keypoints.cols, 6u);
    ASSERT_EQ(query.descriptors.num_descriptors, query.keypoints.num_keypoints);
    ASSERT_GT(query.true_correspondences.size(), 500u);
    for (const TrueCorrespondence& c : query.true_correspondences) {
      double depth = 0.0;
      const Eigen::Vector2d projection =
          ProjectWith(*scene, query.cam_from_world_rotation, query.cam_from_world_translation,
                      scene->reconstruction.points3D.at(c.point3D_id).xyz, &depth);
      ASSERT_GT(depth, 0.5);
      const Eigen::Vector2d keypoint(query.keypoints.x(c.keypoint_idx), query.keypoints.y(c.keypoint_idx));
      ASSERT_LT((projection - keypoint).norm(), 1e-3);  // float storage only
    }
    // Near a map camera, but not one of them.
    const colmap::Image& reference = scene->reconstruction.images.at(query.reference_image_id);
    const Eigen::Vector3d center = -(query.cam_from_world_rotation.inverse() * query.cam_from_world_translation);
    const Eigen::Vector3d reference_center =
        -(reference.cam_from_world_rotation.inverse() * reference.cam_from_world_translation);
    EXPECT_LT((center - reference_center).norm(), 4.0);
    for (const auto& [id, image] : scene->reconstruction.images) {
      const Eigen::Vector3d map_center =
          -(image.cam_from_world_rotation.inverse() * image.cam_from_world_translation);
      EXPECT_GT((center - map_center).norm() + image.cam_from_world_rotation.angularDistance(query.cam_from_world_rotation), 0.05);
    }
  }
  EXPECT_EQ(ids.size(), 3u);
}

TEST_F(SceneGeneratorTest, DefaultScaleQueriesHaveOverAThousandTrueCorrespondences) {
  auto scene = GenerateScene(SynthOptions());
  ASSERT_TRUE(scene.ok()) << scene.status().ToString();
  EXPECT_EQ(scene->reconstruction.points3D.size(), 20000u);
  EXPECT_EQ(scene->reconstruction.images.size(), 60u);
  ASSERT_EQ(scene->queries.size(), 10u);
  for (const SyntheticQuery& query : scene->queries) {
    EXPECT_GE(query.true_correspondences.size(), 1000u) << query.name;
  }
  for (const auto& [id, image] : scene->reconstruction.images) {
    size_t observed = 0;
    for (const auto& point2D : image.points2D) observed += point2D.point3D_id >= 0;
    EXPECT_GT(observed, 100u) << "image " << id << " sees almost nothing";
  }
}

// A 5x query focal: same map, the query moved back along its axis, exact projections with the
// query camera, and about as many true correspondences as at the map focal (same footprint).
TEST_F(SceneGeneratorTest, LongQueryFocalKeepsTheMapAndTheFootprint) {
  SynthOptions options = SmallOptions();
  options.keypoint_noise_px = 0.0;
  auto wide = GenerateScene(options);
  options.query_focal_length_px = 5.0 * options.focal_length_px;
  auto narrow = GenerateScene(options);
  ASSERT_TRUE(wide.ok() && narrow.ok());
  EXPECT_EQ(narrow->query_camera.focal, options.query_focal_length_px);
  EXPECT_EQ(narrow->camera.focal, options.focal_length_px);
  ASSERT_EQ(wide->reconstruction.points3D.size(), narrow->reconstruction.points3D.size());
  for (const auto& [id, point] : wide->reconstruction.points3D) {
    ASSERT_EQ(point.xyz, narrow->reconstruction.points3D.at(id).xyz);
  }
  ASSERT_EQ(wide->queries.size(), narrow->queries.size());
  for (size_t q = 0; q < wide->queries.size(); ++q) {
    const SyntheticQuery& a = wide->queries[q];
    const SyntheticQuery& b = narrow->queries[q];
    EXPECT_LT(a.cam_from_world_rotation.angularDistance(b.cam_from_world_rotation), 1e-12);
    const Eigen::Vector3d center_a = -(a.cam_from_world_rotation.inverse() * a.cam_from_world_translation);
    const Eigen::Vector3d center_b = -(b.cam_from_world_rotation.inverse() * b.cam_from_world_translation);
    // Moved straight back along the optical axis, by several metres.
    const Eigen::Vector3d axis = a.cam_from_world_rotation.inverse() * Eigen::Vector3d::UnitZ();
    EXPECT_LT(((center_a - center_b) - (center_a - center_b).dot(axis) * axis).norm(), 1e-6);
    EXPECT_GT((center_a - center_b).dot(axis), 5.0);
    EXPECT_GT(b.true_correspondences.size(), a.true_correspondences.size() / 2) << a.name;
    for (const TrueCorrespondence& c : b.true_correspondences) {
      const Eigen::Vector3d in_camera = b.cam_from_world_rotation *
                                            narrow->reconstruction.points3D.at(c.point3D_id).xyz +
                                        b.cam_from_world_translation;
      Eigen::Vector2d projection;
      ASSERT_TRUE(narrow->query_camera.Project(in_camera, &projection));
      const Eigen::Vector2d keypoint(b.keypoints.x(c.keypoint_idx), b.keypoints.y(c.keypoint_idx));
      ASSERT_LT((projection - keypoint).norm(), 1e-3);
    }
  }
}

TEST_F(SceneGeneratorTest, MapImageFeaturesFollowPoints2D) {
  auto scene = GenerateScene(SmallOptions());
  ASSERT_TRUE(scene.ok());
  const colmap::Image& image = scene->reconstruction.images.at(5);
  auto features = MapImageFeatures(*scene, 5);
  ASSERT_TRUE(features.ok()) << features.status().ToString();
  ASSERT_EQ(features->keypoints.num_keypoints, image.points2D.size());
  ASSERT_EQ(features->keypoints.cols, 6u);
  ASSERT_EQ(features->descriptors.data.size(), image.points2D.size() * 128);
  for (uint32_t j = 0; j < features->keypoints.num_keypoints; ++j) {
    ASSERT_EQ(features->keypoints.x(j), static_cast<float>(image.points2D[j].xy.x()));
    ASSERT_EQ(features->keypoints.y(j), static_cast<float>(image.points2D[j].xy.y()));
    const float* row = features->keypoints.data.data() + j * 6;
    const double scale = std::hypot(row[2], row[4]);
    ASSERT_GE(scale, 0.99);
    ASSERT_NEAR(row[2], row[5], 1e-5);  // a similarity (scale + rotation), as SIFT gives
  }
  EXPECT_EQ(DetectDescriptorKind(features->descriptors.data, features->descriptors.num_descriptors),
            DescriptorKind::kRootSift);
  EXPECT_FALSE(MapImageFeatures(*scene, 999).ok());
}

double MeanL2(const uint8_t* a, const uint8_t* b) {
  double sum = 0.0;
  for (int i = 0; i < 128; ++i) sum += (double(a[i]) - b[i]) * (double(a[i]) - b[i]);
  return std::sqrt(sum);
}

TEST_F(SceneGeneratorTest, RepeatedStructureMembersShareAPrototype) {
  SynthOptions options = SmallOptions();
  options.repeated_structure_fraction = 0.3;
  options.repeated_group_size = 5;
  auto scene = GenerateScene(options);
  ASSERT_TRUE(scene.ok());
  ASSERT_EQ(scene->num_grouped_points, 1200u);
  const uint8_t* p = scene->prototypes.data();
  double within = 0.0, across = 0.0;
  int n = 0;
  for (uint64_t g = 0; g + 1 < scene->num_grouped_points / 5; ++g, ++n) {
    within += MeanL2(p + (g * 5) * 128, p + (g * 5 + 1) * 128);
    across += MeanL2(p + (g * 5) * 128, p + (g * 5 + 5) * 128);
  }
  within /= n;
  across /= n;
  EXPECT_LT(within, 0.5 * across);
  // Members stand side by side on one façade.
  const auto& points = scene->reconstruction.points3D;
  EXPECT_LT((points.at(1).xyz - points.at(2).xyz).norm(), 10.0);
}

TEST_F(SceneGeneratorTest, InvalidOptionsAreRejected) {
  SynthOptions options = SmallOptions();
  options.mean_track_length = 1.0;
  auto scene = GenerateScene(options);
  ASSERT_FALSE(scene.ok());
  EXPECT_NE(scene.status().message().find("mean_track_length"), std::string::npos);
}

// Within-track descriptor spread of the synthetic map vs the real castle tracks (uint8 L2).
double MeanWithinTrackDistance(const colmap::Reconstruction& reconstruction,
                               const std::map<uint32_t, std::vector<uint8_t>>& descriptors) {
  double sum = 0.0;
  size_t pairs = 0;
  for (const auto& [id, point] : reconstruction.points3D) {
    for (size_t a = 0; a < point.track.size(); ++a) {
      for (size_t b = a + 1; b < point.track.size(); ++b) {
        const auto& ea = point.track[a];
        const auto& eb = point.track[b];
        sum += MeanL2(descriptors.at(ea.image_id).data() + ea.point2D_idx * 128,
                      descriptors.at(eb.image_id).data() + eb.point2D_idx * 128);
        ++pairs;
      }
    }
  }
  return sum / pairs;
}

TEST_F(SceneGeneratorTest, DescriptorSpreadMatchesRealCastleTracks) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  auto castle = colmap::ReadReconstruction(dataset + "/map");
  ASSERT_TRUE(castle.ok()) << castle.status().ToString();
  auto database = colmap::FeatureDatabase::OpenReadOnly(dataset + "/map/database.db");
  ASSERT_TRUE(database.ok()) << database.status().ToString();
  std::map<uint32_t, std::vector<uint8_t>> real;
  for (const auto& [id, image] : castle->images) {
    auto d = (*database)->ReadDescriptors(id);
    ASSERT_TRUE(d.ok());
    real[id] = d->data;
  }
  const double real_spread = MeanWithinTrackDistance(*castle, real);

  for (bool real_prototypes : {false, true}) {
    SynthOptions options = SmallOptions();
    options.num_queries = 0;
    if (real_prototypes) options.descriptor_source_db = dataset + "/map/database.db";
    auto scene = GenerateScene(options);
    ASSERT_TRUE(scene.ok()) << scene.status().ToString();
    std::map<uint32_t, std::vector<uint8_t>> synthetic;
    for (const auto& [id, image] : scene->reconstruction.images) synthetic[id] = MapImageFeatures(*scene, id)->descriptors.data;
    const double synthetic_spread = MeanWithinTrackDistance(scene->reconstruction, synthetic);
    EXPECT_NEAR(synthetic_spread, real_spread, 0.2 * real_spread)
        << "real prototypes: " << real_prototypes;
  }
}

}  // namespace
}  // namespace cpfloc::synth
