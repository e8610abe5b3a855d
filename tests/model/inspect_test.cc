// The inspection report's numbers follow from the content that was written.
#include <gtest/gtest.h>

#include <filesystem>

#include "model/inspect.h"
#include "model/model_fixtures.h"
#include "model/model_writer.h"
#include "test_support/datasets.h"

namespace cpfloc {
namespace {

const InspectGroupRow& Group(const InspectReport& report, const std::string& name) {
  for (const InspectGroupRow& group : report.groups) {
    if (group.name == name) return group;
  }
  throw std::runtime_error("no group " + name);
}

class InspectTest : public ::testing::TestWithParam<uint32_t> {
 protected:
  void SetUp() override { dir_ = cpfloc::testing::MakeTempDir("cpfloc-model-inspect"); }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string dir_;
};

TEST_P(InspectTest, ReportMatchesTheContent) {
  const uint32_t bits = GetParam();
  const ModelContent content = testing::MakeFixtureContent({.signature_bits = bits, .seed = 5});
  const std::string path = dir_ + "/m.cpfloc";
  ASSERT_TRUE(WriteModel(content, path).ok());
  auto model = Model::Open(path);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  const InspectReport report = BuildInspectReport(**model);

  EXPECT_EQ(report.file_size, std::filesystem::file_size(path));
  EXPECT_EQ(report.num_points, content.num_points());
  EXPECT_EQ(report.num_images, content.images.size());
  EXPECT_EQ(report.num_cameras, content.cameras.size());
  EXPECT_EQ(report.num_words, content.num_words);
  EXPECT_EQ(report.num_coarse, content.num_coarse());
  EXPECT_EQ(report.num_entries, content.num_entries());
  EXPECT_EQ(report.num_observations, content.num_observations());
  EXPECT_EQ(report.signature_bits, bits);
  EXPECT_EQ(report.image_id_type, "u16");
  EXPECT_EQ(report.metadata_json, content.metadata_json);
  // The image -> point index derived at open (the fixture has an image-centre index): one
  // 16-bit code per observation at least, and what the model holds.
  ASSERT_FALSE((*model)->image_centre_index().empty());
  EXPECT_EQ(report.derived_bytes, (*model)->derived_bytes());
  EXPECT_GE(report.derived_bytes, content.num_observations() * 2);
  EXPECT_NE(RenderInspectText(report).find("image -> point index"), std::string::npos);
  ModelOpenOptions without;
  without.build_image_point_index = false;
  auto bare = Model::Open(path, without);
  ASSERT_TRUE(bare.ok());
  EXPECT_EQ((*bare)->derived_bytes(), 0u);
  EXPECT_TRUE((*bare)->image_point_index().empty());

  // Inverted file: offsets + point ids + signatures, per (point, word) entry.
  const InspectGroupRow& inverted = Group(report, "inverted file");
  const uint64_t inverted_bytes = (uint64_t{content.num_words} + 1) * 4 +
                                  content.num_entries() * 4 + content.num_entries() * bits / 8;
  EXPECT_EQ(inverted.bytes, inverted_bytes);
  EXPECT_EQ(inverted.units, content.num_entries());
  EXPECT_DOUBLE_EQ(inverted.bytes_per_unit,
                   static_cast<double>(inverted_bytes) / content.num_entries());

  // Visibility: offsets + 16-bit image ids + |P^d|, per observation.
  const InspectGroupRow& visibility = Group(report, "visibility");
  const uint64_t visibility_bytes = (uint64_t{content.num_points()} + 1) * 4 +
                                    content.num_observations() * 2 + content.images.size() * 4;
  EXPECT_EQ(visibility.bytes, visibility_bytes);
  EXPECT_DOUBLE_EQ(visibility.bytes_per_unit,
                   static_cast<double>(visibility_bytes) / content.num_observations());

  const InspectGroupRow& points = Group(report, "points");
  EXPECT_EQ(points.bytes, uint64_t{content.num_points()} * (12 + 4));

  // Every byte of the file is accounted for once.
  uint64_t total = 0;
  double share = 0;
  for (const InspectGroupRow& group : report.groups) {
    total += group.bytes;
    share += group.share;
  }
  EXPECT_EQ(total, report.file_size);
  EXPECT_NEAR(share, 1.0, 1e-9);
  uint64_t sections_total = 0;
  for (const InspectSectionRow& row : report.sections) sections_total += row.bytes;
  EXPECT_EQ(sections_total + Group(report, "header, table, padding").bytes, report.file_size);

  const std::string text = RenderInspectText(report);
  EXPECT_NE(text.find("inverted file"), std::string::npos);
  EXPECT_NE(text.find("B/entry"), std::string::npos);
  EXPECT_NE(text.find("B/observation"), std::string::npos);
  EXPECT_NE(text.find("IPID"), std::string::npos);
  EXPECT_NE(text.find(std::to_string(content.num_entries())), std::string::npos);

  const nlohmann::json json = RenderInspectJson(report);
  EXPECT_EQ(json["file_size"].get<uint64_t>(), report.file_size);
  EXPECT_EQ(json["counts"]["entries"].get<uint64_t>(), content.num_entries());
  EXPECT_EQ(json["counts"]["signature_bits"].get<uint32_t>(), bits);
  EXPECT_EQ(json["sections"].size(), report.sections.size());
  EXPECT_EQ(json["metadata"]["tool"].get<std::string>(), "model_tests");
}

INSTANTIATE_TEST_SUITE_P(Bits, InspectTest, ::testing::Values(64u, 128u));

TEST(FormatBytes, UsesBinaryUnits) {
  EXPECT_EQ(FormatBytes(512), "512 B");
  EXPECT_EQ(FormatBytes(1536), "1.5 KiB");
  EXPECT_EQ(FormatBytes(3ull << 20), "3.0 MiB");
  EXPECT_EQ(FormatBytes(5ull << 29), "2.50 GiB");
}

}  // namespace
}  // namespace cpfloc
