// Maps made of several reconstructions (`cpfloc build --sparse A --database A.db --sparse B
// --database B.db ...`): ids renumbered, the first frame unchanged, the scenes a gap apart,
// positions precise far from the origin, the sources listed in the metadata and by inspect.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <set>

#include "build/build_fixtures.h"
#include "build/model_builder.h"
#include "build/scene_placement.h"
#include "model/inspect.h"
#include "model/model.h"
#include "test_support/datasets.h"
#include "util/progress.h"

namespace cpfloc {
namespace {

using build_testing::ExpectContentMatchesInputs;
using build_testing::MakeScene;
using build_testing::Scene;
using build_testing::SceneOptions;
using build_testing::WriteScene;
using build_testing::WrittenScene;

std::string Absolute(const std::string& path) {
  return std::filesystem::absolute(path).lexically_normal().string();
}

Eigen::Vector3d Centre(const colmap::Image& image) {
  return -(image.cam_from_world_rotation.conjugate() * image.cam_from_world_translation);
}

// Bounding box of the points and camera centres, as the builder places scenes.
Eigen::AlignedBox3d SceneBox(const colmap::Reconstruction& r) {
  Eigen::AlignedBox3d box;
  for (const auto& [id, p] : r.points3D) box.extend(p.xyz);
  for (const auto& [id, image] : r.images) box.extend(Centre(image));
  return box;
}

// What a merge must produce, computed from the inputs and the reported offset: `next`
// translated by `offset` and its ids shifted past those of `merged`, appended to `merged`.
void AppendExpected(const Scene& next, const Eigen::Vector3d& offset, uint64_t point_id_offset,
                    uint32_t image_id_offset, uint32_t camera_id_offset, Scene* merged) {
  for (const auto& [id, camera] : next.reconstruction.cameras) {
    colmap::Camera moved = camera;
    moved.camera_id = id + camera_id_offset;
    merged->reconstruction.cameras[moved.camera_id] = moved;
  }
  for (const auto& [id, image] : next.reconstruction.images) {
    colmap::Image moved = image;
    moved.image_id = id + image_id_offset;
    moved.camera_id = image.camera_id + camera_id_offset;
    moved.cam_from_world_translation =
        image.cam_from_world_translation - image.cam_from_world_rotation * offset;
    for (auto& p : moved.points2D) {
      if (p.point3D_id >= 0) p.point3D_id += static_cast<int64_t>(point_id_offset);
    }
    merged->reconstruction.images[moved.image_id] = std::move(moved);
    merged->descriptors[id + image_id_offset] = next.descriptors.at(id);
  }
  for (const auto& [id, point] : next.reconstruction.points3D) {
    colmap::Point3D moved = point;
    moved.point3D_id = id + point_id_offset;
    moved.xyz = point.xyz + offset;
    for (auto& element : moved.track) element.image_id += image_id_offset;
    merged->reconstruction.points3D[moved.point3D_id] = std::move(moved);
  }
}

// The fixture's cameras stand near (0, 0, 0) whatever its points' coordinate offset; a real
// scene's cameras stand among its points. Moves them by the coordinate offset.
Scene WithCamerasAmongPoints(Scene scene, const SceneOptions& options) {
  const Eigen::Vector3d shift(options.coordinate_offset);
  for (auto& [id, image] : scene.reconstruction.images) {
    image.cam_from_world_translation -= image.cam_from_world_rotation * shift;
  }
  return scene;
}

class MergedBuildTest : public ::testing::Test {
 protected:
  void SetUp() override {
    Progress::SetQuiet(true);
    dir_ = testing::MakeTempDir("cpfloc-merged-build");
    // Georeferenced-like coordinates (512345, 4123456, 250).
    first_ = WithCamerasAmongPoints(MakeScene(), SceneOptions{});
    SceneOptions second_options;
    second_options.seed = 11;
    second_options.num_images = 4;
    second_options.num_points = 200;
    second_options.coordinate_offset[0] = 0;
    second_options.coordinate_offset[1] = 0;
    second_options.coordinate_offset[2] = 0;
    second_ = WithCamerasAmongPoints(MakeScene(second_options), second_options);
    first_written_ = WriteScene(first_, dir_ + "/a");
    second_written_ = WriteScene(second_, dir_ + "/b");
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  BuildOptions Options(double gap_m = 1000.0) const {
    BuildOptions options;
    options.sparse_dir = first_written_.sparse_dir;
    options.database_path = first_written_.database_path;
    options.more_reconstructions = {{second_written_.sparse_dir, second_written_.database_path}};
    options.scene_gap_m = gap_m;
    options.out_path = dir_ + "/merged.cpf";
    options.num_words = 32;
    return options;
  }

  std::string dir_;
  Scene first_, second_;
  WrittenScene first_written_, second_written_;
};

TEST_F(MergedBuildTest, ContentEqualsAnIndependentMergeWithRenumberedIds) {
  const BuildOptions options = Options();
  BuildReport report;
  auto content = BuildModelContent(options, &report);
  ASSERT_TRUE(content.ok()) << content.status().ToString();
  ASSERT_EQ(report.sources.size(), 2u);
  const BuildSourceReport& a = report.sources[0];
  const BuildSourceReport& b = report.sources[1];

  // The first keeps its ids; the second's are shifted past the first's largest.
  EXPECT_EQ(a.point_id_offset, 0u);
  EXPECT_EQ(a.image_id_offset, 0u);
  EXPECT_EQ(a.camera_id_offset, 0u);
  EXPECT_EQ(b.point_id_offset, first_.reconstruction.points3D.rbegin()->first);
  EXPECT_EQ(b.image_id_offset, first_.reconstruction.images.rbegin()->first);
  EXPECT_EQ(b.camera_id_offset, first_.reconstruction.cameras.rbegin()->first);
  EXPECT_EQ(a.first_point, 0u);
  EXPECT_EQ(b.first_point, first_.reconstruction.points3D.size());
  EXPECT_EQ(b.first_image, first_.reconstruction.images.size());
  EXPECT_EQ(b.first_camera, first_.reconstruction.cameras.size());
  EXPECT_EQ(a.num_points + b.num_points, content->num_points());
  EXPECT_EQ(b.num_images, second_.reconstruction.images.size());

  // The first frame is unchanged, the second translated by the reported offset.
  EXPECT_EQ(a.offset, (std::array<double, 3>{0, 0, 0}));
  const Eigen::Vector3d offset(b.offset[0], b.offset[1], b.offset[2]);
  EXPECT_GT(offset.norm(), 0.0);

  // Every array of the model against the merge recomputed from the inputs (images, cameras,
  // points, visibility, |P^d|, each (point, word) entry and its signature).
  Scene expected = first_;
  AppendExpected(second_, offset, b.point_id_offset, b.image_id_offset, b.camera_id_offset,
                 &expected);
  EXPECT_EQ(expected.reconstruction.points3D.size(), content->num_points());  // ids are unique
  EXPECT_EQ(expected.reconstruction.images.size(), content->images.size());
  const uint64_t checked =
      ExpectContentMatchesInputs(*content, expected.reconstruction, expected.descriptors,
                                 static_cast<uint32_t>(options.build_coarse_probes));
  EXPECT_EQ(checked, content->num_entries());
}

TEST_F(MergedBuildTest, FirstReconstructionKeepsItsFrameAndIds) {
  BuildOptions alone = Options();
  alone.more_reconstructions.clear();
  auto single = BuildModelContent(alone, nullptr);
  auto merged = BuildModelContent(Options(), nullptr);
  ASSERT_TRUE(single.ok()) << single.status().ToString();
  ASSERT_TRUE(merged.ok()) << merged.status().ToString();
  ASSERT_GT(merged->images.size(), single->images.size());
  for (size_t i = 0; i < single->images.size(); ++i) {
    EXPECT_EQ(merged->images[i].name, single->images[i].name);
    EXPECT_EQ(merged->images[i].colmap_image_id, single->images[i].colmap_image_id);
    EXPECT_EQ(merged->images[i].cam_from_world_rotation, single->images[i].cam_from_world_rotation);
    EXPECT_EQ(merged->images[i].cam_from_world_translation,
              single->images[i].cam_from_world_translation);
  }
  for (uint32_t p = 0; p < single->num_points(); ++p) {
    EXPECT_EQ(merged->point_colmap_ids[p], single->point_colmap_ids[p]);
    for (int k = 0; k < 3; ++k) {
      const double alone_position = single->origin[k] + single->point_offsets_xyz[3 * p + k];
      const double merged_position = merged->origin[k] + merged->point_offsets_xyz[3 * p + k];
      EXPECT_NEAR(merged_position, alone_position, 1e-4) << "point " << p;
    }
  }
}

TEST_F(MergedBuildTest, ScenesAreAGapApartAndPositionsStaySubMillimetreFarFromTheOrigin) {
  for (const double gap : {1000.0, 3000.0}) {
    BuildReport report;
    auto content = BuildModelContent(Options(gap), &report);
    ASSERT_TRUE(content.ok()) << content.status().ToString();
    const Eigen::Vector3d offset(report.sources[1].offset.data());
    const Eigen::AlignedBox3d first_box = SceneBox(first_.reconstruction);
    const Eigen::AlignedBox3d second_box = SceneBox(second_.reconstruction).translated(offset);
    EXPECT_NEAR(BoxDistance(first_box, second_box), gap, 1e-6 * gap);

    // The origin is the centroid of all points: one scene lies more than gap / 2 from it
    // (1,500+ m at the larger gap). The stored positions (double origin + float offset) stay
    // within half a millimetre of the inputs.
    const Eigen::Vector3d origin(content->origin.data());
    EXPECT_GT(std::max(first_box.exteriorDistance(origin), second_box.exteriorDistance(origin)),
              0.5 * gap);
    double max_error[2] = {0, 0};
    uint32_t point = 0;
    for (int scene = 0; scene < 2; ++scene) {
      const Scene& source = scene == 0 ? first_ : second_;
      const Eigen::Vector3d shift = scene == 0 ? Eigen::Vector3d::Zero() : offset;
      for (const auto& [id, p] : source.reconstruction.points3D) {
        const float* stored = content->point_offsets_xyz.data() + 3ull * point++;
        const Eigen::Vector3d position = origin + Eigen::Vector3d(stored[0], stored[1], stored[2]);
        max_error[scene] = std::max(max_error[scene], (position - (p.xyz + shift)).norm());
      }
    }
    for (int scene = 0; scene < 2; ++scene) {
      EXPECT_LT(max_error[scene], 0.5e-3) << "gap " << gap << ", scene " << scene;
      EXPECT_DOUBLE_EQ(report.sources[scene].max_position_error_m, max_error[scene]);
    }
    std::printf("gap %.0f m: origin %.1f m and %.1f m from the boxes, max position error %.4f / "
                "%.4f mm\n",
                gap, first_box.exteriorDistance(origin), second_box.exteriorDistance(origin),
                1000 * max_error[0], 1000 * max_error[1]);
  }
}

TEST_F(MergedBuildTest, ThreeReconstructionsArePairwiseAGapApart) {
  SceneOptions third_options;
  third_options.seed = 23;
  third_options.num_points = 150;
  third_options.coordinate_offset[0] = -3000;
  const Scene third = WithCamerasAmongPoints(MakeScene(third_options), third_options);
  const WrittenScene third_written = WriteScene(third, dir_ + "/c");
  BuildOptions options = Options(500.0);
  options.more_reconstructions.push_back({third_written.sparse_dir, third_written.database_path});
  BuildReport report;
  auto content = BuildModelContent(options, &report);
  ASSERT_TRUE(content.ok()) << content.status().ToString();
  ASSERT_EQ(report.sources.size(), 3u);
  const Scene* scenes[3] = {&first_, &second_, &third};
  std::vector<Eigen::AlignedBox3d> boxes;
  for (int k = 0; k < 3; ++k) {
    boxes.push_back(SceneBox(scenes[k]->reconstruction)
                        .translated(Eigen::Vector3d(report.sources[k].offset.data())));
  }
  for (int a = 0; a < 3; ++a) {
    for (int b = a + 1; b < 3; ++b) EXPECT_GE(BoxDistance(boxes[a], boxes[b]), 500.0 - 1e-6);
  }
  // Ids stay unique: the third's are shifted past the second's renumbered ones.
  EXPECT_EQ(report.sources[2].image_id_offset,
            report.sources[1].image_id_offset + second_.reconstruction.images.rbegin()->first);
  std::set<uint64_t> point_ids(content->point_colmap_ids.begin(), content->point_colmap_ids.end());
  EXPECT_EQ(point_ids.size(), content->num_points());
  std::set<uint32_t> image_ids;
  for (const auto& image : content->images) image_ids.insert(image.colmap_image_id);
  EXPECT_EQ(image_ids.size(), content->images.size());
}

TEST_F(MergedBuildTest, MetadataAndInspectListTheSources) {
  const BuildOptions options = Options();
  const auto built = BuildModel(options);
  ASSERT_TRUE(built.ok()) << built.status().ToString();
  auto model = Model::Open(options.out_path);
  ASSERT_TRUE(model.ok()) << model.status().ToString();

  const auto metadata = nlohmann::json::parse((*model)->metadata_json());
  ASSERT_EQ(metadata["sources"].size(), 2u);
  EXPECT_EQ(metadata["sources"][0]["sparse_dir"], Absolute(first_written_.sparse_dir));
  EXPECT_EQ(metadata["sources"][1]["sparse_dir"], Absolute(second_written_.sparse_dir));
  EXPECT_EQ(metadata["sources"][1]["database"], Absolute(second_written_.database_path));
  EXPECT_EQ(metadata["sources"][1]["points"], second_.reconstruction.points3D.size());
  EXPECT_EQ(metadata["sources"][1]["images"], second_.reconstruction.images.size());
  EXPECT_EQ(metadata["sources"][1]["offset"], built->sources[1].offset);
  EXPECT_EQ(metadata["options"]["scene_gap_m"], 1000.0);

  const InspectReport report = BuildInspectReport(**model);
  ASSERT_EQ(report.sources.size(), 2u);
  EXPECT_EQ(report.sources[0].num_points, first_.reconstruction.points3D.size());
  EXPECT_EQ(report.sources[1].num_points, second_.reconstruction.points3D.size());
  EXPECT_EQ(report.sources[1].first_point, first_.reconstruction.points3D.size());
  EXPECT_EQ(report.sources[1].offset, built->sources[1].offset);
  const std::string text = RenderInspectText(report);
  EXPECT_NE(text.find("reconstruction"), std::string::npos) << text;
  EXPECT_NE(text.find(Absolute(second_written_.sparse_dir)), std::string::npos) << text;
  const nlohmann::json json = RenderInspectJson(report);
  ASSERT_EQ(json["sources"].size(), 2u);
  EXPECT_EQ(json["sources"][1]["points"], second_.reconstruction.points3D.size());
  EXPECT_EQ(json["sources"][1]["offset"], built->sources[1].offset);
}

TEST_F(MergedBuildTest, OneVocabularyTrainedOverAllReconstructions) {
  BuildReport report;
  auto content = BuildModelContent(Options(), &report);
  ASSERT_TRUE(content.ok()) << content.status().ToString();
  uint64_t descriptors = 0;
  for (const Scene* scene : {&first_, &second_}) {
    for (const auto& [id, p] : scene->reconstruction.points3D) descriptors += p.track.size();
  }
  EXPECT_NE(report.vocabulary_source.find("on " + std::to_string(descriptors) + " descriptors"),
            std::string::npos)
      << report.vocabulary_source;
}

}  // namespace
}  // namespace cpfloc
