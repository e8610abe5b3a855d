// The writer refuses inconsistent content with a message naming the array, the index and the
// limit, and never leaves a file (or a temporary file) behind.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>

#include "model/model.h"
#include "model/model_fixtures.h"
#include "model/model_writer.h"
#include "model/validation.h"
#include "test_support/datasets.h"

namespace cpfloc {
namespace {

std::vector<std::string> ListDirectory(const std::string& dir) {
  std::vector<std::string> names;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    names.push_back(entry.path().filename().string());
  }
  return names;
}

class ModelWriterTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = cpfloc::testing::MakeTempDir("cpfloc-model-writer"); }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string dir_;
};

TEST_F(ModelWriterTest, RefusesInconsistentContentAndLeavesNoFile) {
  struct Case {
    const char* what;
    std::function<void(ModelContent&)> damage;
    std::vector<std::string> expected;  // substrings of the message
  };
  const std::vector<Case> cases = {
      {"entry point id out of range",
       [](ModelContent& c) { c.entry_point_ids[2] = c.num_points(); },
       {"entry_point_ids", "element 2", "num_points"}},
      {"image id out of range",
       [](ModelContent& c) { c.point_image_ids[7] = static_cast<uint32_t>(c.images.size()); },
       {"point_image_ids", "element 7", "num_images = 12"}},
      {"word offsets do not end at the entries",
       [](ModelContent& c) { c.word_entry_offsets.back() -= 1; },
       {"word_entry_offsets", "entry_point_ids"}},
      {"word offsets decrease",
       [](ModelContent& c) { std::swap(c.word_entry_offsets[3], c.word_entry_offsets[10]); },
       {"word_entry_offsets", "non-decreasing"}},
      {"missing signature words", [](ModelContent& c) { c.entry_signatures.pop_back(); },
       {"entry_signatures", "num_entries x B / 64"}},
      {"thresholds size", [](ModelContent& c) { c.thresholds.resize(c.thresholds.size() - 64); },
       {"thresholds", "num_words x B"}},
      {"projection size", [](ModelContent& c) { c.projection.push_back(0); }, {"projection"}},
      {"signature bits", [](ModelContent& c) { c.signature_bits = 32; }, {"signature_bits", "32"}},
      {"num_words vs centroids", [](ModelContent& c) { c.num_words += 1; },
       {"word_centroids", "num_words"}},
      {"coarse offsets end", [](ModelContent& c) { c.coarse_word_offsets.back() = 23; },
       {"coarse_word_offsets", "num_words"}},
      {"coarse centroids", [](ModelContent& c) { c.coarse_centroids.resize(128); },
       {"coarse_centroids", "num_coarse x 128"}},
      {"point offsets not xyz", [](ModelContent& c) { c.point_offsets_xyz.push_back(1); },
       {"point_offsets_xyz", "multiple of 3"}},
      {"visibility offsets size", [](ModelContent& c) { c.point_image_offsets.pop_back(); },
       {"point_image_offsets", "num_points + 1"}},
      {"colmap ids size", [](ModelContent& c) { c.point_colmap_ids.pop_back(); },
       {"point_colmap_ids", "num_points"}},
      {"NaN point",
       [](ModelContent& c) { c.point_offsets_xyz[8] = std::numeric_limits<float>::quiet_NaN(); },
       {"point_offsets_xyz", "element 8", "finite"}},
      {"camera index", [](ModelContent& c) { c.images[4].camera_index = 3; },
       {"images", "image 4", "camera_index is 3", "cameras = 3"}},
      {"image without name", [](ModelContent& c) { c.images[1].name.clear(); },
       {"image 1", "empty name"}},
      {"camera params", [](ModelContent& c) { c.cameras[1].params.pop_back(); },
       {"cameras", "camera 1", "takes 8"}},
      {"observed image with no points",
       [](ModelContent& c) { c.images[c.point_image_ids[0]].num_points_seen = 0; },
       {"num_points_seen"}},
      {"metadata", [](ModelContent& c) { c.metadata_json = "{\"a\":"; },
       {"metadata_json", "JSON"}},
      {"metadata not an object", [](ModelContent& c) { c.metadata_json = "[1,2]"; },
       {"metadata_json", "object"}},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.what);
    ModelContent content = testing::MakeFixtureContent();
    c.damage(content);
    const Status direct = ValidateModelContent(content);
    ASSERT_FALSE(direct.ok());
    const std::string path = dir_ + "/model.cpfloc";
    const Status status = WriteModel(content, path);
    ASSERT_FALSE(status.ok());
    for (const std::string& part : c.expected) {
      EXPECT_NE(status.message().find(part), std::string::npos)
          << "expected '" << part << "' in: " << status.message();
    }
    EXPECT_TRUE(ListDirectory(dir_).empty()) << "left behind: " << ListDirectory(dir_).front();
  }
}

TEST_F(ModelWriterTest, FailedWriteKeepsThePreviousModel) {
  const std::string path = dir_ + "/model.cpfloc";
  const ModelContent good = testing::MakeFixtureContent();
  ASSERT_TRUE(WriteModel(good, path).ok());
  ModelContent bad = good;
  bad.entry_point_ids[0] = 1u << 31;
  EXPECT_FALSE(WriteModel(bad, path).ok());
  EXPECT_EQ(ListDirectory(dir_), std::vector<std::string>{"model.cpfloc"});
  auto model = Model::Open(path);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  EXPECT_EQ((*model)->num_entries(), good.num_entries());
}

TEST_F(ModelWriterTest, OverwritesAtomicallyAndLeavesNoTemporaryFile) {
  const std::string path = dir_ + "/model.cpfloc";
  ASSERT_TRUE(WriteModel(testing::MakeFixtureContent({.seed = 1}), path).ok());
  const ModelContent second = testing::MakeFixtureContent({.num_points = 90, .seed = 2});
  ASSERT_TRUE(WriteModel(second, path).ok());
  EXPECT_EQ(ListDirectory(dir_), std::vector<std::string>{"model.cpfloc"});
  auto model = Model::Open(path);
  ASSERT_TRUE(model.ok());
  EXPECT_EQ((*model)->num_points(), 90u);
}

// A pid that no longer names a process: a child that has exited and been reaped.
pid_t DeadPid() {
  const pid_t pid = fork();
  if (pid == 0) _exit(0);
  waitpid(pid, nullptr, 0);
  return pid;
}

TEST_F(ModelWriterTest, RemovesStaleTemporaryFilesOfDeadProcesses) {
  const std::string path = dir_ + "/model.cpfloc";
  const pid_t dead = DeadPid();
  ASSERT_GT(dead, 0);
  const std::string stale = "model.cpfloc.tmp-" + std::to_string(dead);
  // Kept: a live writer (pid 1 always exists), another model's file, names that are no pid.
  const std::vector<std::string> kept = {"model.cpfloc.tmp-1", "other.cpfloc.tmp-" + std::to_string(dead),
                                         "model.cpfloc.tmp-12x", "model.cpfloc.tmp-"};
  for (const std::string& name : kept) std::ofstream(dir_ + "/" + name) << "x";
  std::ofstream(dir_ + "/" + stale) << "partial model";

  const std::vector<std::string> removed = RemoveStaleModelTempFiles(path);
  EXPECT_EQ(removed, std::vector<std::string>{dir_ + "/" + stale});
  ASSERT_TRUE(WriteModel(testing::MakeFixtureContent(), path).ok());
  std::vector<std::string> expected = kept;
  expected.push_back("model.cpfloc");
  std::sort(expected.begin(), expected.end());
  std::vector<std::string> listed = ListDirectory(dir_);
  std::sort(listed.begin(), listed.end());
  EXPECT_EQ(listed, expected);
}

TEST_F(ModelWriterTest, WriteModelRemovesStaleTemporaryFiles) {
  const std::string path = dir_ + "/model.cpfloc";
  const std::string stale = "model.cpfloc.tmp-" + std::to_string(DeadPid());
  std::ofstream(dir_ + "/" + stale) << "partial model";
  ASSERT_TRUE(WriteModel(testing::MakeFixtureContent(), path).ok());
  EXPECT_EQ(ListDirectory(dir_), std::vector<std::string>{"model.cpfloc"});
}

TEST_F(ModelWriterTest, UnwritableDirectoryIsAnErrorNamingThePath) {
  const std::string path = dir_ + "/missing/dir/model.cpfloc";
  const Status status = WriteModel(testing::MakeFixtureContent(), path);
  ASSERT_FALSE(status.ok());
  EXPECT_NE(status.message().find(path), std::string::npos) << status.message();
  EXPECT_TRUE(ListDirectory(dir_).empty());
}

TEST_F(ModelWriterTest, EmptyPointSetIsAValidModel) {
  // A vocabulary-only model (e.g. one built to share its vocabulary) has no points.
  ModelContent content = testing::MakeFixtureContent();
  content.entry_point_ids.clear();
  content.entry_signatures.clear();
  content.word_entry_offsets.assign(content.num_words + 1, 0);
  content.point_offsets_xyz.clear();
  content.point_colmap_ids.clear();
  content.point_image_offsets = {0};
  content.point_image_ids.clear();
  const std::string path = dir_ + "/empty.cpfloc";
  ASSERT_TRUE(WriteModel(content, path).ok());
  auto model = Model::Open(path);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  EXPECT_EQ((*model)->num_points(), 0u);
  EXPECT_EQ((*model)->num_entries(), 0u);
  EXPECT_EQ((*model)->inverted_file().begin(3), (*model)->inverted_file().end(3));
}

}  // namespace
}  // namespace cpfloc
