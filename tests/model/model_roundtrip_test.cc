// Write -> open round trips: every array comes back equal and the views show the same data.
#include <gtest/gtest.h>

#include <filesystem>

#include "model/content_views.h"
#include "model/format.h"
#include "model/model.h"
#include "model/model_fixtures.h"
#include "model/model_writer.h"
#include "test_support/datasets.h"
#include "test_support/model_content_matchers.h"

namespace cpfloc {
namespace {

using testing::FixtureOptions;
using testing::MakeFixtureContent;

void ExpectContentEqual(const ModelContent& a, const ModelContent& b) {
  testing::ExpectModelArraysEqual(a, b);
  EXPECT_EQ(a.metadata_json, b.metadata_json);
}

// The views of a loaded model against the content they were written from.
template <typename Views>
void ExpectViewsShowContent(const Views& model, const ModelContent& content) {
  const VocabularyView& vocabulary = model.vocabulary();
  EXPECT_EQ(vocabulary.num_coarse, content.num_coarse());
  EXPECT_EQ(vocabulary.num_words, content.num_words);
  EXPECT_EQ(vocabulary.WordCentroidsAsFloat(), content.word_centroids);
  EXPECT_EQ(vocabulary.CoarseCentroidsAsFloat(), content.coarse_centroids);
  EXPECT_TRUE(std::equal(vocabulary.coarse_word_offsets.begin(),
                         vocabulary.coarse_word_offsets.end(),
                         content.coarse_word_offsets.begin(), content.coarse_word_offsets.end()));

  const HammingEmbeddingView& hamming = model.hamming_embedding();
  EXPECT_EQ(hamming.signature_bits, content.signature_bits);
  EXPECT_EQ(hamming.words_per_signature, content.signature_bits / 64);
  EXPECT_EQ(hamming.thresholds.size(), content.thresholds.size());
  EXPECT_EQ(hamming.projection[5], content.projection[5]);

  // Walk the inverted file word by word, as the matcher does.
  const InvertedFileView& inverted = model.inverted_file();
  const uint32_t wps = content.signature_bits / 64;
  ASSERT_EQ(inverted.words_per_signature, wps);
  for (uint32_t word = 0; word < content.num_words; ++word) {
    ASSERT_EQ(inverted.begin(word), content.word_entry_offsets[word]);
    ASSERT_EQ(inverted.end(word), content.word_entry_offsets[word + 1]);
    for (uint32_t e = inverted.begin(word); e < inverted.end(word); ++e) {
      ASSERT_EQ(inverted.entry_point_ids[e], content.entry_point_ids[e]);
      for (uint32_t w = 0; w < wps; ++w) {
        ASSERT_EQ(inverted.signature(e)[w], content.entry_signatures[size_t{e} * wps + w]);
      }
    }
  }

  const VisibilityView& visibility = model.visibility();
  ASSERT_EQ(visibility.num_points, content.num_points());
  ASSERT_EQ(visibility.num_images, content.images.size());
  for (uint32_t p = 0; p < content.num_points(); ++p) {
    std::vector<uint32_t> seen;
    visibility.ForEachImage(p, [&](uint32_t image) { seen.push_back(image); });
    const std::vector<uint32_t> expected(
        content.point_image_ids.begin() + content.point_image_offsets[p],
        content.point_image_ids.begin() + content.point_image_offsets[p + 1]);
    ASSERT_EQ(seen, expected) << "point " << p;
    ASSERT_EQ(visibility.num_images_of(p), expected.size());
  }
  for (uint32_t i = 0; i < content.images.size(); ++i) {
    ASSERT_EQ(visibility.image_num_points[i], content.images[i].num_points_seen);
  }

  const PointsView& points = model.points();
  ASSERT_EQ(points.num_points, content.num_points());
  for (int k = 0; k < 3; ++k) EXPECT_EQ(points.origin[k], content.origin[k]);
  EXPECT_TRUE(std::equal(points.offsets_xyz.begin(), points.offsets_xyz.end(),
                         content.point_offsets_xyz.begin(), content.point_offsets_xyz.end()));
}

class ModelRoundTripTest : public ::testing::TestWithParam<FixtureOptions> {
 protected:
  void SetUp() override { dir_ = cpfloc::testing::MakeTempDir("cpfloc-model-roundtrip"); }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string dir_;
};

TEST_P(ModelRoundTripTest, WriteThenOpenGivesBackEveryArray) {
  const ModelContent content = MakeFixtureContent(GetParam());
  const std::string path = dir_ + "/model.cpfloc";
  ASSERT_TRUE(WriteModel(content, path).ok());

  for (const bool verify : {true, false}) {
    SCOPED_TRACE(verify ? "with checksums" : "without checksums");
    auto opened = Model::Open(path, {.verify_checksums = verify});
    ASSERT_TRUE(opened.ok()) << opened.status().ToString();
    const Model& model = **opened;
    EXPECT_EQ(model.format_version(), model_format::kFormatVersion);
    EXPECT_EQ(model.file_size(), std::filesystem::file_size(path));
    EXPECT_EQ(model.path(), path);
    EXPECT_EQ(model.num_points(), content.num_points());
    EXPECT_EQ(model.num_images(), content.images.size());
    EXPECT_EQ(model.num_words(), content.num_words);
    EXPECT_EQ(model.num_entries(), content.num_entries());
    EXPECT_EQ(model.num_observations(), content.num_observations());
    EXPECT_EQ(model.signature_bits(), content.signature_bits);
    EXPECT_EQ(model.metadata_json(), content.metadata_json);
    for (uint32_t i = 0; i < content.images.size(); i += 97) {
      EXPECT_EQ(model.image_name(i), content.images[i].name);
      EXPECT_EQ(model.image_info(i).colmap_image_id, content.images[i].colmap_image_id);
    }
    EXPECT_EQ(model.point_colmap_id(content.num_points() - 1), content.point_colmap_ids.back());

    // Visibility ids are 16-bit exactly when the image count allows it.
    const bool narrow = content.images.size() <= 65535;
    EXPECT_EQ(model.visibility().point_image_ids16.empty(), !narrow);
    EXPECT_EQ(model.visibility().point_image_ids32.empty(), narrow);

    ExpectViewsShowContent(model, content);
    auto read_back = ReadModelContent(model);
    ASSERT_TRUE(read_back.ok());
    ExpectContentEqual(*read_back, content);
  }
}

TEST_P(ModelRoundTripTest, ContentViewsShowTheContent) {
  const ModelContent content = MakeFixtureContent(GetParam());
  ContentViews views = MakeViews(content);
  ExpectViewsShowContent(views, content);
  // Moving keeps the views valid (the owned |P^d| array keeps its buffer).
  ContentViews moved = std::move(views);
  ExpectViewsShowContent(moved, content);
}

INSTANTIATE_TEST_SUITE_P(
    Layouts, ModelRoundTripTest,
    ::testing::Values(FixtureOptions{.signature_bits = 64},
                      FixtureOptions{.signature_bits = 128, .seed = 2},
                      FixtureOptions{.signature_bits = 64, .num_images = 70000,
                                     .large_colmap_ids = true, .seed = 3},
                      FixtureOptions{.signature_bits = 128, .num_points = 200,
                                     .num_images = 65535, .seed = 4},
                      FixtureOptions{.signature_bits = 64, .seed = 5, .integer_centroids = true}),
    [](const ::testing::TestParamInfo<FixtureOptions>& info) {
      std::string name = "B";  // appended piecewise: GCC 12 warns falsely on "B" + str
      name.append(std::to_string(info.param.signature_bits)).append("_images");
      name.append(std::to_string(info.param.num_images));
      return info.param.integer_centroids ? name.append("_integer_centroids") : name;
    });

TEST(ModelRoundTrip, StoresPointColmapIdsNarrowWhenTheyFit) {
  const std::string dir = cpfloc::testing::MakeTempDir("cpfloc-model-ids");
  for (const bool large : {false, true}) {
    const ModelContent content = MakeFixtureContent({.large_colmap_ids = large});
    const std::string path = dir + "/m" + std::to_string(large);
    ASSERT_TRUE(WriteModel(content, path).ok());
    auto model = Model::Open(path);
    ASSERT_TRUE(model.ok()) << model.status().ToString();
    for (const ModelSectionInfo& section : (*model)->sections()) {
      if (section.tag == "PCID") {
        EXPECT_EQ(section.element_type, large ? "u64" : "u32");
      }
    }
    for (uint32_t p = 0; p < content.num_points(); ++p) {
      ASSERT_EQ((*model)->point_colmap_id(p), content.point_colmap_ids[p]);
    }
  }
  std::filesystem::remove_all(dir);
}

// Centroid sets that are all bytes are stored as u8 from version 3 (a quarter of the bytes, the
// same values); float ones, and every set in an older version's file, as f32.
TEST(ModelRoundTrip, StoresIntegerCentroidsAsBytes) {
  const std::string dir = cpfloc::testing::MakeTempDir("cpfloc-model-centroids");
  const ModelContent integral = MakeFixtureContent({.integer_centroids = true});
  const ModelContent floats = MakeFixtureContent();
  const auto centroid_types = [](const Model& model) {
    std::string types;
    for (const ModelSectionInfo& section : model.sections()) {
      if (section.tag == "VCOC" || section.tag == "VWRD") types += section.element_type + " ";
    }
    return types;
  };
  for (const uint32_t version : {2u, model_format::kFormatVersion}) {
    for (const bool is_integral : {false, true}) {
      SCOPED_TRACE("version " + std::to_string(version) + (is_integral ? " integral" : " float"));
      const ModelContent& content = is_integral ? integral : floats;
      const std::string path = dir + "/m" + std::to_string(version) + std::to_string(is_integral);
      ASSERT_TRUE(WriteModel(content, path, {.format_version = version}).ok());
      auto model = Model::Open(path);
      ASSERT_TRUE(model.ok()) << model.status().ToString();
      const bool bytes = is_integral && version >= 3;
      EXPECT_EQ(centroid_types(**model), bytes ? "u8 u8 " : "f32 f32 ");
      const VocabularyView& vocabulary = (*model)->vocabulary();
      EXPECT_EQ(vocabulary.word_centroids8.empty(), !bytes);
      EXPECT_EQ(vocabulary.word_centroids.empty(), bytes);
      EXPECT_EQ(vocabulary.WordCentroidsAsFloat(), content.word_centroids);
      EXPECT_EQ(vocabulary.CoarseCentroidsAsFloat(), content.coarse_centroids);
    }
  }
  // The same content in both versions: the u8 file is smaller by 3 bytes per centroid value
  // (up to the 64-byte alignment of the sections).
  const int64_t values = static_cast<int64_t>(integral.coarse_centroids.size() + integral.word_centroids.size());
  const int64_t saved = static_cast<int64_t>(std::filesystem::file_size(dir + "/m21")) -
                        static_cast<int64_t>(std::filesystem::file_size(dir + "/m" +
                                             std::to_string(model_format::kFormatVersion) + "1"));
  EXPECT_GE(saved, 3 * values - 128);
  EXPECT_LE(saved, 3 * values + 128);
  std::filesystem::remove_all(dir);
}

TEST(ModelRoundTrip, SectionsAreAlignedAndListed) {
  const std::string dir = cpfloc::testing::MakeTempDir("cpfloc-model-sections");
  const ModelContent content = MakeFixtureContent();
  ASSERT_TRUE(WriteModel(content, dir + "/m").ok());
  auto model = Model::Open(dir + "/m");
  ASSERT_TRUE(model.ok());
  const auto& sections = (*model)->sections();
  EXPECT_EQ(sections.size(), 21u);  // versions 2 and 3: the 19 of version 1 + ICTR, ISPX
  uint64_t previous_end = 0;
  for (const ModelSectionInfo& section : sections) {
    EXPECT_EQ(section.offset % 64, 0u) << section.tag;
    EXPECT_GE(section.offset, previous_end) << section.tag;
    EXPECT_EQ(section.bytes, section.count * section.element_size) << section.tag;
    previous_end = section.offset + section.bytes;
    if (section.tag == "IPID") {
      EXPECT_EQ(section.count, content.num_entries());
    }
    if (section.tag == "VIMG") {
      EXPECT_EQ(section.bytes, content.num_observations() * 2);
    }
  }
  EXPECT_EQ(previous_end, (*model)->file_size());
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace cpfloc
