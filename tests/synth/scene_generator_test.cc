#include "synth/scene_generator.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>

#include <gtest/gtest.h>

#include "colmap/database.h"
#include "colmap/reconstruction_io.h"
#include "synth/descriptor_source.h"
#include "synth/random.h"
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

// Scattered groups: the same prototypes, members spread over the city instead of one façade.
TEST_F(SceneGeneratorTest, ScatteredRepeatedStructureSpreadsTheMembers) {
  SynthOptions options = SmallOptions();
  options.repeated_structure_fraction = 0.3;
  options.repeated_group_size = 5;
  auto side_by_side = GenerateScene(options);
  options.repeated_layout = RepeatedLayout::kScattered;
  auto scattered = GenerateScene(options);
  ASSERT_TRUE(side_by_side.ok() && scattered.ok());
  EXPECT_EQ(side_by_side->prototypes, scattered->prototypes);
  // Member 1 to member 2 of each group, or (offset 5) a point of one group to one of the next.
  auto median_distance = [](const SyntheticScene& scene, uint64_t offset) {
    std::vector<double> distances;
    const auto& points = scene.reconstruction.points3D;
    for (uint64_t g = 0; g + 1 < scene.num_grouped_points / 5; ++g) {
      distances.push_back((points.at(g * 5 + 1).xyz - points.at(g * 5 + 1 + offset).xyz).norm());
    }
    std::sort(distances.begin(), distances.end());
    return distances[distances.size() / 2];
  };
  const double unrelated = median_distance(*scattered, 5);
  EXPECT_LT(median_distance(*side_by_side, 1), 0.2 * unrelated);
  EXPECT_NEAR(median_distance(*scattered, 1), unrelated, 0.3 * unrelated);
}

// `cpfloc synth --queries-only` pairs new queries with a map written before: the query knobs must
// not move the points or change their descriptor prototypes.
TEST_F(SceneGeneratorTest, QueryKnobsLeaveThePointsAndPrototypesUnchanged) {
  SynthOptions options = SmallOptions();
  auto base = GenerateScene(options);
  options.outlier_fraction = 0.9;
  options.features_per_query = 700;
  options.num_queries = 5;
  auto changed = GenerateScene(options);
  ASSERT_TRUE(base.ok() && changed.ok());
  EXPECT_EQ(base->prototypes, changed->prototypes);
  ASSERT_EQ(base->reconstruction.points3D.size(), changed->reconstruction.points3D.size());
  for (const auto& [id, point] : base->reconstruction.points3D) {
    ASSERT_EQ(point.xyz, changed->reconstruction.points3D.at(id).xyz) << id;
  }
  for (const SyntheticQuery& query : changed->queries) {
    EXPECT_EQ(query.keypoints.num_keypoints, 700u);
    EXPECT_NEAR(double(query.true_correspondences.size()) / 700, 0.1, 0.01);
  }
  // The queries' own fraction goes beyond the map's limit and leaves the map as it was.
  options = SmallOptions();
  options.query_outlier_fraction = 0.99;
  options.features_per_query = 4000;
  auto cluttered = GenerateScene(options);
  ASSERT_TRUE(cluttered.ok()) << cluttered.status().ToString();
  EXPECT_EQ(base->prototypes, cluttered->prototypes);
  for (const auto& [id, image] : base->reconstruction.images) {
    EXPECT_EQ(image.points2D.size(), cluttered->reconstruction.images.at(id).points2D.size()) << id;
  }
  for (const SyntheticQuery& query : cluttered->queries) {
    EXPECT_EQ(query.true_correspondences.size(), 40u) << query.name;
  }
  options.query_outlier_fraction = 0.9995;
  auto too_many = GenerateScene(options);
  ASSERT_FALSE(too_many.ok());
  EXPECT_NE(too_many.status().message().find("query_outlier_fraction"), std::string::npos);
}

// The knob makes confusable descriptors: a query's observation of a group member is about as close
// to the other members' prototypes as to its own, while an ungrouped point's observation is far
// closer to its own prototype than to any other point's.
TEST_F(SceneGeneratorTest, RepeatedStructureObservationsAreConfusable) {
  SynthOptions options = SmallOptions();
  options.repeated_structure_fraction = 0.5;
  options.repeated_group_size = 4;
  auto scene = GenerateScene(options);
  ASSERT_TRUE(scene.ok());
  const uint8_t* prototypes = scene->prototypes.data();
  const uint64_t num_points = scene->prototypes.size() / 128;
  double grouped_own = 0, grouped_other = 0, single_own = 0, single_other = 0;
  int grouped = 0, single = 0;
  for (const SyntheticQuery& query : scene->queries) {
    for (size_t c = 0; c < query.true_correspondences.size(); c += 5) {  // a sample
      const TrueCorrespondence& t = query.true_correspondences[c];
      const uint64_t p = t.point3D_id - 1;
      const uint8_t* observation = query.descriptors.data.data() + 128ull * t.keypoint_idx;
      const double own = MeanL2(observation, prototypes + 128 * p);
      double nearest_other = 1e9;
      if (p < scene->num_grouped_points) {
        const uint64_t first = p / 4 * 4;
        for (uint64_t m = first; m < first + 4; ++m) {
          if (m != p) nearest_other = std::min(nearest_other, MeanL2(observation, prototypes + 128 * m));
        }
        grouped_own += own;
        grouped_other += nearest_other;
        ++grouped;
      } else if (single < 60) {
        for (uint64_t m = 0; m < num_points; ++m) {
          if (m != p) nearest_other = std::min(nearest_other, MeanL2(observation, prototypes + 128 * m));
        }
        single_own += own;
        single_other += nearest_other;
        ++single;
      }
    }
  }
  ASSERT_GT(grouped, 50);
  ASSERT_GT(single, 50);
  EXPECT_LT(grouped_other / grouped, 1.3 * grouped_own / grouped);
  EXPECT_GT(single_other / single, 2.0 * single_own / single);
}

// Keypoints in no track take real descriptors of the outlier source, unchanged; tracked ones do not.
TEST_F(SceneGeneratorTest, OutlierKeypointsTakeTheOutlierSourceDescriptors) {
  const std::string dir = testing::MakeTempDir("cpfloc-synth-outliers");
  const std::string db_path = dir + "/other.db";
  std::set<std::string> rows;  // the 128 bytes of each row
  {
    auto database = colmap::FeatureDatabase::Create(db_path);
    ASSERT_TRUE(database.ok()) << database.status().ToString();
    colmap::Descriptors descriptors;
    descriptors.num_descriptors = 40;
    descriptors.data.resize(40 * 128);
    Rng rng(99);
    for (int i = 0; i < 40; ++i) {
      GenerateRootSiftLike(rng, descriptors.data.data() + 128 * i);
      rows.insert(std::string(descriptors.data.begin() + 128 * i, descriptors.data.begin() + 128 * (i + 1)));
    }
    ASSERT_TRUE((*database)->WriteImage({1, "other.jpg", 1}).ok());
    ASSERT_TRUE((*database)->WriteDescriptors(1, descriptors).ok());
  }
  SynthOptions options = SmallOptions();
  options.outlier_descriptor_source_db = db_path;
  auto scene = GenerateScene(options);
  ASSERT_TRUE(scene.ok()) << scene.status().ToString();
  auto row_of = [](const std::vector<uint8_t>& data, size_t i) {
    return std::string(data.begin() + 128 * i, data.begin() + 128 * (i + 1));
  };
  size_t outliers = 0;
  for (const SyntheticQuery& query : scene->queries) {
    std::set<uint32_t> tracked;
    for (const TrueCorrespondence& t : query.true_correspondences) tracked.insert(t.keypoint_idx);
    for (uint32_t k = 0; k < query.keypoints.num_keypoints; ++k) {
      const bool from_source = rows.count(row_of(query.descriptors.data, k)) > 0;
      EXPECT_EQ(from_source, tracked.count(k) == 0) << query.name << " keypoint " << k;
      outliers += !tracked.count(k);
    }
  }
  EXPECT_GT(outliers, 1000u);
  auto features = MapImageFeatures(*scene, 3);
  ASSERT_TRUE(features.ok());
  const colmap::Image& image = scene->reconstruction.images.at(3);
  for (size_t j = 0; j < image.points2D.size(); ++j) {
    EXPECT_EQ(rows.count(row_of(features->descriptors.data, j)) > 0, image.points2D[j].point3D_id < 0) << j;
  }
  options.outlier_descriptor_source_db = dir + "/missing.db";
  auto missing = GenerateScene(options);
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("outlier_descriptor_source_db"), std::string::npos);
  std::filesystem::remove_all(dir);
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
