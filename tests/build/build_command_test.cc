// The `cpfloc build` command line: reports, exit codes, messages, and that a failed or
// interrupted build leaves nothing at --out (or leaves an existing model untouched).
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "build/build_fixtures.h"
#include "model/model.h"
#include "test_support/datasets.h"
#include "util/descriptor.h"

extern char** environ;

namespace cpfloc {
namespace {

using build_testing::CommandResult;
using build_testing::ListDirectory;
using build_testing::MakeScene;
using build_testing::Quote;
using build_testing::ReadFileBytes;
using build_testing::RunCpfloc;
using build_testing::Scene;
using build_testing::SparseFormat;
using build_testing::WriteScene;
using build_testing::WrittenScene;

class BuildCommandTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::MakeTempDir("cpfloc-build-cli");
    out_dir_ = dir_ + "/out";
    std::filesystem::create_directory(out_dir_);
    out_ = out_dir_ + "/model.cpf";
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  static std::string Args(const WrittenScene& w, const std::string& out,
                          const std::string& extra = "--words 16") {
    return "build -q --sparse " + Quote(w.sparse_dir) + " --database " + Quote(w.database_path) +
           " --out " + Quote(out) + " " + extra;
  }

  // The command fails (non-zero exit), its message holds every one of `expected`, and the
  // output directory holds exactly `left` afterwards (no model, no temporary file).
  void ExpectFailure(const std::string& arguments, const std::vector<std::string>& expected,
                     const std::vector<std::string>& left = {}) {
    const CommandResult result = RunCpfloc(arguments);
    EXPECT_NE(result.exit_code, 0) << result.output;
    EXPECT_NE(result.exit_code, -1) << "did not exit normally: " << result.output;
    for (const std::string& text : expected) {
      EXPECT_NE(result.output.find(text), std::string::npos) << "message lacks '" << text << "':\n"
                                                             << result.output;
    }
    EXPECT_EQ(ListDirectory(out_dir_), left);
  }

  std::string dir_, out_dir_, out_;
};

TEST_F(BuildCommandTest, HelpListsTheBuildOptions) {
  const CommandResult top = RunCpfloc("--help");
  EXPECT_EQ(top.exit_code, 0) << top.output;
  EXPECT_NE(top.output.find("build"), std::string::npos) << top.output;
  const CommandResult help = RunCpfloc("build --help");
  EXPECT_EQ(help.exit_code, 0) << help.output;
  for (const char* option : {"--sparse", "--database", "--out", "--words", "--max-words-points",
                             "--bits", "--vocabulary-from", "--descriptors", "--format",
                             "--json"}) {
    EXPECT_NE(help.output.find(option), std::string::npos) << option << "\n" << help.output;
  }
}

TEST_F(BuildCommandTest, BuildsAndPrintsJsonReport) {
  const Scene scene = MakeScene();
  const WrittenScene written = WriteScene(scene, dir_ + "/map");
  const CommandResult result = RunCpfloc(Args(written, out_, "--words 16 --json"));
  ASSERT_EQ(result.exit_code, 0) << result.output;
  const auto report = nlohmann::json::parse(result.output, nullptr, false);
  ASSERT_FALSE(report.is_discarded()) << "not JSON:\n" << result.output;
  EXPECT_EQ(report["points"], scene.reconstruction.points3D.size());
  EXPECT_EQ(report["images"], scene.reconstruction.images.size());
  EXPECT_EQ(report["words"], 16);
  EXPECT_EQ(report["descriptors"], "rootsift");
  EXPECT_EQ(report["model"], out_);
  EXPECT_EQ(ListDirectory(out_dir_), std::vector<std::string>{"model.cpf"});
  auto model = Model::Open(out_);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  EXPECT_EQ((*model)->num_points(), scene.reconstruction.points3D.size());
  EXPECT_EQ((*model)->num_words(), 16u);
  EXPECT_EQ(report["entries"], (*model)->num_entries());
  EXPECT_EQ(report["observations"], (*model)->num_observations());
}

TEST_F(BuildCommandTest, MaxWordsPointsReachesTheBuildAndItsMetadata) {
  const Scene scene = MakeScene();
  const WrittenScene written = WriteScene(scene, dir_ + "/map");
  // 0: the paper's fixed cap (the scene is far too small for the growth to act either way).
  ASSERT_EQ(RunCpfloc(Args(written, out_, "--max-words-points 0")).exit_code, 0);
  auto model = Model::Open(out_);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  const auto metadata = nlohmann::json::parse((*model)->metadata_json());
  EXPECT_EQ(metadata["options"]["max_words_points"], 0);
  EXPECT_EQ(metadata["options"]["max_words"], 10000);
  // Not a number: refused by the parser, naming the option, and no model written.
  ExpectFailure(Args(written, out_dir_ + "/other.cpf", "--max-words-points many"),
                {"--max-words-points"}, {"model.cpf"});
}

// --integer-centroids reaches the file (u8 centroids) and the metadata; the default keeps the
// paper's float means. A build reusing an integer vocabulary keeps it integer, and its metadata
// says what the vocabulary is; the flag itself with --vocabulary-from is refused, naming both,
// and writes nothing.
TEST_F(BuildCommandTest, IntegerCentroidsReachTheFileAndItsMetadata) {
  const WrittenScene written = WriteScene(MakeScene(), dir_ + "/map");
  const auto centroid_types = [](const Model& model) {
    std::string types;
    for (const ModelSectionInfo& section : model.sections()) {
      if (section.tag == "VCOC" || section.tag == "VWRD") types += section.element_type + " ";
    }
    return types;
  };
  const auto integer_option = [](const Model& model) {
    return nlohmann::json::parse(model.metadata_json())["options"]["integer_centroids"];
  };
  for (const bool integral : {false, true}) {
    const std::string path = out_dir_ + (integral ? "/integer.cpf" : "/float.cpf");
    ASSERT_EQ(RunCpfloc(Args(written, path, integral ? "--integer-centroids" : "")).exit_code, 0);
    auto model = Model::Open(path);
    ASSERT_TRUE(model.ok()) << model.status().ToString();
    EXPECT_EQ(centroid_types(**model), integral ? "u8 u8 " : "f32 f32 ");
    EXPECT_EQ(integer_option(**model), integral);
  }
  ASSERT_EQ(RunCpfloc(Args(written, out_dir_ + "/reused.cpf",
                           "--vocabulary-from " + Quote(out_dir_ + "/integer.cpf")))
                .exit_code,
            0);
  auto reused = Model::Open(out_dir_ + "/reused.cpf");
  ASSERT_TRUE(reused.ok()) << reused.status().ToString();
  EXPECT_EQ(centroid_types(**reused), "u8 u8 ");
  EXPECT_EQ(integer_option(**reused), true);
  ExpectFailure(Args(written, out_dir_ + "/other.cpf",
                     "--integer-centroids --vocabulary-from " + Quote(out_dir_ + "/float.cpf")),
                {"--integer-centroids", "--vocabulary-from"},
                {"float.cpf", "integer.cpf", "reused.cpf"});
}

TEST_F(BuildCommandTest, BinaryFormatBitsAndSiftFlags) {
  const Scene scene = MakeScene();
  std::map<uint32_t, std::vector<uint8_t>> sift;
  for (const auto& [id, d] : scene.descriptors) sift[id] = build_testing::RootSiftToL2Sift(d);
  const WrittenScene written = WriteScene(scene, dir_ + "/map", SparseFormat::kBinary, &sift);
  const CommandResult result = RunCpfloc(
      Args(written, out_, "--words 16 --bits 128 --format binary --descriptors sift --json"));
  ASSERT_EQ(result.exit_code, 0) << result.output;
  const auto report = nlohmann::json::parse(result.output, nullptr, false);
  ASSERT_FALSE(report.is_discarded()) << result.output;
  EXPECT_NE(report["descriptors"].get<std::string>().find("converted"), std::string::npos);
  auto model = Model::Open(out_);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  EXPECT_EQ((*model)->signature_bits(), 128u);
  // The text reader on a binary-only folder names what it misses.
  ExpectFailure(Args(written, out_dir_ + "/other.cpf", "--format text"), {"cameras.txt"},
                {"model.cpf"});
}

TEST_F(BuildCommandTest, VocabularyFromReusesTheVocabulary) {
  const Scene first = MakeScene();
  build_testing::SceneOptions options;
  options.seed = 5;
  const Scene second = MakeScene(options);
  const WrittenScene a = WriteScene(first, dir_ + "/a");
  const WrittenScene b = WriteScene(second, dir_ + "/b");
  ASSERT_EQ(RunCpfloc(Args(a, out_dir_ + "/a.cpf", "--words 24")).exit_code, 0);
  const CommandResult reused =
      RunCpfloc(Args(b, out_dir_ + "/b.cpf", "--vocabulary-from " + Quote(out_dir_ + "/a.cpf")));
  ASSERT_EQ(reused.exit_code, 0) << reused.output;
  const ModelContent ma = build_testing::ReadModelFile(out_dir_ + "/a.cpf");
  const ModelContent mb = build_testing::ReadModelFile(out_dir_ + "/b.cpf");
  EXPECT_EQ(mb.num_words, 24u);
  EXPECT_EQ(ma.word_centroids, mb.word_centroids);
  EXPECT_EQ(ma.coarse_centroids, mb.coarse_centroids);
  EXPECT_EQ(ma.projection, mb.projection);
  EXPECT_NE(ma.entry_point_ids, mb.entry_point_ids);
}

// --- Bad input: a clear message naming the file and record, exit code != 0, nothing written.

TEST_F(BuildCommandTest, MissingSparseFolder) {
  const WrittenScene written = WriteScene(MakeScene(), dir_ + "/map");
  WrittenScene missing = written;
  missing.sparse_dir = dir_ + "/no-such-sparse";
  ExpectFailure(Args(missing, out_), {"no-such-sparse"});
}

TEST_F(BuildCommandTest, MissingDatabase) {
  WrittenScene written = WriteScene(MakeScene(), dir_ + "/map");
  written.database_path = dir_ + "/no-such.db";
  ExpectFailure(Args(written, out_), {"no-such.db"});
}

TEST_F(BuildCommandTest, DatabaseImageIdNotInModel) {
  const Scene scene = MakeScene();
  const WrittenScene written = WriteScene(scene, dir_ + "/map");
  // The database of another run: one image under a different id.
  colmap::Reconstruction other = scene.reconstruction;
  auto moved = other.images.extract(5);
  ASSERT_FALSE(moved.empty());
  moved.key() = 77;
  moved.mapped().image_id = 77;
  other.images.insert(std::move(moved));
  auto descriptors = scene.descriptors;
  auto moved_descriptors = descriptors.extract(5);
  moved_descriptors.key() = 77;
  descriptors.insert(std::move(moved_descriptors));
  const std::string database = dir_ + "/other.db";
  build_testing::WriteDatabase(other, descriptors, database);
  WrittenScene mismatched = written;
  mismatched.database_path = database;
  ExpectFailure(Args(mismatched, out_),
                {"image id 5", scene.reconstruction.images.at(5).name, "other.db"});
}

TEST_F(BuildCommandTest, DatabaseImageNameDiffers) {
  const Scene scene = MakeScene();
  const WrittenScene written = WriteScene(scene, dir_ + "/map");
  colmap::Reconstruction other = scene.reconstruction;
  other.images.at(3).name = "renamed.jpg";
  const std::string database = dir_ + "/other.db";
  build_testing::WriteDatabase(other, scene.descriptors, database);
  WrittenScene mismatched = written;
  mismatched.database_path = database;
  ExpectFailure(Args(mismatched, out_),
                {"image id 3", "renamed.jpg", scene.reconstruction.images.at(3).name, "other.db"});
}

TEST_F(BuildCommandTest, DescriptorsOfWrongWidth) {
  const WrittenScene written = WriteScene(MakeScene(), dir_ + "/map");
  // A 64-column descriptors row (same bytes, twice the rows), as e.g. a 64-D feature would store.
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(written.database_path.c_str(), &db), SQLITE_OK);
  char* error = nullptr;
  ASSERT_EQ(sqlite3_exec(db, "UPDATE descriptors SET rows = 2 * rows, cols = 64 WHERE image_id = 7",
                         nullptr, nullptr, &error),
            SQLITE_OK)
      << (error != nullptr ? error : "");
  EXPECT_EQ(sqlite3_changes(db), 1);
  sqlite3_close(db);
  ExpectFailure(Args(written, out_), {"database.db", "descriptors", "image_id 7", "cols 64"});
}

TEST_F(BuildCommandTest, MissingDescriptorsRow) {
  const Scene scene = MakeScene();
  auto descriptors = scene.descriptors;
  descriptors.erase(9);
  const WrittenScene written = WriteScene(scene, dir_ + "/map", SparseFormat::kText, &descriptors);
  ExpectFailure(Args(written, out_), {"database.db", "descriptors", "image_id 9"});
}

TEST_F(BuildCommandTest, Point2DIndexBeyondDescriptors) {
  const Scene scene = MakeScene();
  auto descriptors = scene.descriptors;
  descriptors[11].resize(4 * kDescriptorDim);
  const WrittenScene written = WriteScene(scene, dir_ + "/map", SparseFormat::kText, &descriptors);
  ExpectFailure(Args(written, out_),
                {"image id 11", "point2D index", "beyond the 4 descriptors", "database.db"});
}

TEST_F(BuildCommandTest, PointWithEmptyTrack) {
  const WrittenScene written = WriteScene(MakeScene(), dir_ + "/map");
  {
    std::ofstream points(written.sparse_dir + "/points3D.txt", std::ios::app);
    points << "999999 1.0 2.0 3.0 10 20 30 0.5\n";
  }
  // Rejected by the COLMAP reader or by the builder; either way the file and record are named.
  ExpectFailure(Args(written, out_), {"points3D.txt", "999999"});
}

TEST_F(BuildCommandTest, TrackNamingUnknownImage) {
  const WrittenScene written = WriteScene(MakeScene(), dir_ + "/map");
  {
    std::ofstream points(written.sparse_dir + "/points3D.txt", std::ios::app);
    points << "999999 1.0 2.0 3.0 10 20 30 0.5 4242 0\n";
  }
  ExpectFailure(Args(written, out_), {"points3D.txt", "4242"});
}

TEST_F(BuildCommandTest, BrokenVocabularyFailsBeforeTheMapIsRead) {
  // With the database missing as well, the message names the vocabulary model: it is opened
  // and validated before the (expensive) map read.
  WrittenScene written = WriteScene(MakeScene(), dir_ + "/map");
  written.database_path = dir_ + "/no-such.db";
  const std::string broken = dir_ + "/broken.cpf";
  std::ofstream(broken, std::ios::binary) << std::string(200, 'x');
  const CommandResult result =
      RunCpfloc(Args(written, out_, "--vocabulary-from " + Quote(broken)));
  EXPECT_EQ(result.exit_code, 1) << result.output;
  EXPECT_NE(result.output.find("--vocabulary-from '" + broken + "'"), std::string::npos)
      << result.output;
  EXPECT_NE(result.output.find("not a cpfloc model file"), std::string::npos) << result.output;
  EXPECT_EQ(result.output.find("no-such.db"), std::string::npos) << result.output;
  EXPECT_TRUE(ListDirectory(out_dir_).empty());
}

// A build killed while writing (SIGINT, SIGTERM, SIGKILL) leaves `<out>.tmp-<pid>`; the next
// build removes those of processes that no longer exist, and keeps those of running ones.
TEST_F(BuildCommandTest, RemovesStaleTemporaryFilesOfDeadProcesses) {
  const pid_t dead = fork();
  ASSERT_GE(dead, 0);
  if (dead == 0) _exit(0);
  ASSERT_EQ(waitpid(dead, nullptr, 0), dead);
  const std::string stale = "model.cpf.tmp-" + std::to_string(dead);
  const std::string running = "model.cpf.tmp-" + std::to_string(getpid());
  const std::string other_model = "other.cpf.tmp-" + std::to_string(dead);
  for (const std::string& name : {stale, running, other_model}) {
    std::ofstream(out_dir_ + "/" + name) << "partial";
  }
  const WrittenScene written = WriteScene(MakeScene(), dir_ + "/map");
  const CommandResult result = RunCpfloc(Args(written, out_));
  ASSERT_EQ(result.exit_code, 0) << result.output;
  std::vector<std::string> expected = {"model.cpf", running, other_model};
  std::sort(expected.begin(), expected.end());
  EXPECT_EQ(ListDirectory(out_dir_), expected);
  EXPECT_TRUE(Model::Open(out_).ok());
}

TEST_F(BuildCommandTest, InvalidOptions) {
  const WrittenScene written = WriteScene(MakeScene(), dir_ + "/map");
  ExpectFailure(Args(written, out_, "--bits 32"), {"32", "64 and 128"});
  ExpectFailure(Args(written, out_, "--words 1"), {"num_words is 1"});
  ExpectFailure(Args(written, out_, "--threads 0"), {"num_threads is 0"});
  ExpectFailure(Args(written, out_, "--descriptors sift2"), {"sift2"});
  ExpectFailure(Args(written, out_, "--format yaml"), {"yaml"});
  ExpectFailure(Args(written, out_, "--words many"), {"many"});
  ExpectFailure("build -q --sparse " + Quote(written.sparse_dir) + " --out " + Quote(out_),
                {"--database"});
}

TEST_F(BuildCommandTest, OutputFolderMissing) {
  const WrittenScene written = WriteScene(MakeScene(), dir_ + "/map");
  ExpectFailure(Args(written, out_dir_ + "/no/such/dir/model.cpf"), {"no/such/dir"});
}

TEST_F(BuildCommandTest, ModelWithoutPoints) {
  build_testing::SceneOptions options;
  options.num_points = 0;
  const WrittenScene written = WriteScene(MakeScene(options), dir_ + "/map");
  ExpectFailure(Args(written, out_), {"no 3D points", written.sparse_dir});
}

TEST_F(BuildCommandTest, OutputIsADirectory) {
  const WrittenScene written = WriteScene(MakeScene(), dir_ + "/map");
  std::filesystem::create_directory(out_);
  ExpectFailure(Args(written, out_), {out_}, {"model.cpf"});
  EXPECT_TRUE(std::filesystem::is_directory(out_));
}

TEST_F(BuildCommandTest, MoreWordsThanDescriptorsReportsTheWordsTrained) {
  const Scene scene = MakeScene();
  const WrittenScene written = WriteScene(scene, dir_ + "/map");
  const CommandResult result = RunCpfloc(Args(written, out_, "--words 5000 --json"));
  ASSERT_EQ(result.exit_code, 0) << result.output;
  const auto report = nlohmann::json::parse(result.output, nullptr, false);
  ASSERT_FALSE(report.is_discarded()) << result.output;
  auto model = Model::Open(out_);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  uint64_t track_elements = 0;
  for (const auto& [id, p] : scene.reconstruction.points3D) track_elements += p.track.size();
  EXPECT_LE((*model)->num_words(), track_elements);  // a word needs a training descriptor
  EXPECT_EQ(report["words"], (*model)->num_words());
  EXPECT_EQ(nlohmann::json::parse((*model)->metadata_json())["counts"]["words"],
            (*model)->num_words());
}

// --- Maps made of several reconstructions: repeated --sparse / --database pairs.

class MergedBuildCommandTest : public BuildCommandTest {
 protected:
  void SetUp() override {
    BuildCommandTest::SetUp();
    // Near the origin: the fixture's cameras stand there whatever its points' offset, and the
    // scenes' boxes include the camera centres.
    build_testing::SceneOptions first, second;
    for (int k = 0; k < 3; ++k) first.coordinate_offset[k] = second.coordinate_offset[k] = 0;
    second.seed = 5;
    second.num_images = 4;
    a_ = WriteScene(MakeScene(first), dir_ + "/a");
    b_ = WriteScene(MakeScene(second), dir_ + "/b");
  }
  static std::string Pair(const WrittenScene& w) {
    return " --sparse " + Quote(w.sparse_dir) + " --database " + Quote(w.database_path);
  }
  WrittenScene a_, b_;
};

TEST_F(MergedBuildCommandTest, BuildsOneModelAndInspectListsTheSources) {
  const CommandResult result =
      RunCpfloc("build -q" + Pair(a_) + Pair(b_) + " --scene-gap 250 --words 16 --json --out " +
                Quote(out_));
  ASSERT_EQ(result.exit_code, 0) << result.output;
  const auto report = nlohmann::json::parse(result.output, nullptr, false);
  ASSERT_FALSE(report.is_discarded()) << result.output;
  ASSERT_EQ(report["sources"].size(), 2u);
  EXPECT_EQ(report["points"], report["sources"][0]["points"].get<uint64_t>() +
                                  report["sources"][1]["points"].get<uint64_t>());
  EXPECT_EQ(report["sources"][0]["offset"], (std::vector<double>{0, 0, 0}));
  EXPECT_NE(report["sources"][1]["offset"], (std::vector<double>{0, 0, 0}));

  const CommandResult text = RunCpfloc("inspect " + Quote(out_));
  ASSERT_EQ(text.exit_code, 0) << text.output;
  EXPECT_NE(text.output.find("reconstruction"), std::string::npos) << text.output;
  EXPECT_NE(text.output.find(std::filesystem::absolute(b_.sparse_dir).lexically_normal().string()),
            std::string::npos)
      << text.output;
  const CommandResult json = RunCpfloc("inspect --json " + Quote(out_));
  ASSERT_EQ(json.exit_code, 0) << json.output;
  const auto inspected = nlohmann::json::parse(json.output, nullptr, false);
  ASSERT_FALSE(inspected.is_discarded()) << json.output;
  ASSERT_EQ(inspected["sources"].size(), 2u);
  EXPECT_EQ(inspected["sources"][1]["offset"], report["sources"][1]["offset"]);
  EXPECT_EQ(inspected["sources"][1]["points"], report["sources"][1]["points"]);
}

TEST_F(MergedBuildCommandTest, PairWithAMissingHalfNamesTheArgument) {
  ExpectFailure("build -q" + Pair(a_) + " --sparse " + Quote(b_.sparse_dir) + " --out " + Quote(out_),
                {"reconstruction 2 of 2", "--sparse '" + b_.sparse_dir + "' has no --database"});
  ExpectFailure("build -q" + Pair(a_) + " --database " + Quote(b_.database_path) + " --out " +
                    Quote(out_),
                {"reconstruction 2 of 2", "--database '" + b_.database_path + "' has no --sparse"});
}

TEST_F(MergedBuildCommandTest, DifferentDescriptorTypesNameTheReconstruction) {
  build_testing::SceneOptions options;
  options.seed = 9;
  const Scene scene = MakeScene(options);
  std::map<uint32_t, std::vector<uint8_t>> sift;
  for (const auto& [id, d] : scene.descriptors) sift[id] = build_testing::RootSiftToL2Sift(d);
  const WrittenScene sift_scene = WriteScene(scene, dir_ + "/sift", SparseFormat::kText, &sift);
  ExpectFailure("build -q" + Pair(a_) + Pair(sift_scene) + " --words 16 --out " + Quote(out_),
                {"reconstruction 2 of 2", sift_scene.database_path, "sift", "rootsift",
                 a_.database_path});
}

TEST_F(MergedBuildCommandTest, EmptyReconstructionNamesTheArgument) {
  build_testing::SceneOptions options;
  options.num_points = 0;
  const WrittenScene empty = WriteScene(MakeScene(options), dir_ + "/empty");
  ExpectFailure("build -q" + Pair(a_) + Pair(empty) + " --words 16 --out " + Quote(out_),
                {"reconstruction 2 of 2", "--sparse " + empty.sparse_dir, "no 3D points"});
}

TEST_F(MergedBuildCommandTest, BadSceneGap) {
  ExpectFailure("build -q" + Pair(a_) + Pair(b_) + " --scene-gap -5 --out " + Quote(out_),
                {"--scene-gap", "-5"});
}

// --- An existing model survives a failed build, and a good build replaces it cleanly.

TEST_F(BuildCommandTest, ExistingModelUnchangedWhenBuildFails) {
  const Scene scene = MakeScene();
  const WrittenScene written = WriteScene(scene, dir_ + "/map");
  ASSERT_EQ(RunCpfloc(Args(written, out_)).exit_code, 0);
  const std::string before = ReadFileBytes(out_);
  ASSERT_FALSE(before.empty());

  auto descriptors = scene.descriptors;
  descriptors[11].resize(2 * kDescriptorDim);
  const WrittenScene broken =
      WriteScene(scene, dir_ + "/broken", SparseFormat::kText, &descriptors);
  ExpectFailure(Args(broken, out_), {"beyond"}, {"model.cpf"});
  ExpectFailure(Args(written, out_, "--bits 32"), {"64 and 128"}, {"model.cpf"});
  ExpectFailure(Args(written, out_, "--vocabulary-from " + Quote(dir_ + "/none.cpf")), {"none.cpf"},
                {"model.cpf"});
  EXPECT_EQ(ReadFileBytes(out_), before);
  ASSERT_TRUE(Model::Open(out_).ok());

  // A successful build with other options replaces it; still no temporary file.
  ASSERT_EQ(RunCpfloc(Args(written, out_, "--words 8")).exit_code, 0);
  EXPECT_NE(ReadFileBytes(out_), before);
  EXPECT_EQ(ListDirectory(out_dir_), std::vector<std::string>{"model.cpf"});
  auto model = Model::Open(out_);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  EXPECT_EQ((*model)->num_words(), 8u);
}

TEST_F(BuildCommandTest, InterruptedBuildLeavesExistingModelUnchanged) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  // A tiny model at --out, then a castle build (about a second) killed while it reads / trains.
  const WrittenScene written = WriteScene(MakeScene(), dir_ + "/map");
  ASSERT_EQ(RunCpfloc(Args(written, out_)).exit_code, 0);
  const std::string before = ReadFileBytes(out_);
  const std::string sparse = dataset + "/map", database = dataset + "/map/database.db";
  std::vector<std::string> args = {CPFLOC_BINARY, "build", "-q", "--sparse",  sparse, "--database",
                                   database,      "--out", out_, "--threads", "1"};
  for (int signal_number : {SIGINT, SIGTERM}) {
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    pid_t pid = 0;
    ASSERT_EQ(posix_spawn(&pid, CPFLOC_BINARY, nullptr, nullptr, argv.data(), environ), 0);
    std::this_thread::sleep_for(std::chrono::milliseconds(250));
    kill(pid, signal_number);
    int status = 0;
    ASSERT_EQ(waitpid(pid, &status, 0), pid);
    if (WIFEXITED(status) && WEXITSTATUS(status) == 0) {
      GTEST_SKIP() << "the castle build finished before the signal; machine too fast to test";
    }
    EXPECT_EQ(ReadFileBytes(out_), before) << "signal " << signal_number;
    EXPECT_EQ(ListDirectory(out_dir_), std::vector<std::string>{"model.cpf"})
        << "signal " << signal_number;
  }
}

}  // namespace
}  // namespace cpfloc
