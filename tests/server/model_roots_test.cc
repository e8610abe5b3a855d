#include "server/model_roots.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>

#include "test_support/datasets.h"

namespace cpfloc::server {
namespace {

namespace fs = std::filesystem;

class ModelRootsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::canonical(testing::MakeTempDir("cpfloc-roots")).string();
    outside_ = fs::canonical(testing::MakeTempDir("cpfloc-outside")).string();
    fs::create_directories(root_ + "/castle/1");
    std::ofstream(root_ + "/castle/1/model.cpfm") << "model";
    std::ofstream(outside_ + "/secret.cpfm") << "secret";
    fs::create_symlink(outside_ + "/secret.cpfm", root_ + "/escape.cpfm");
    fs::create_symlink(outside_, root_ + "/elsewhere");
    fs::create_symlink(root_ + "/castle/1/model.cpfm", root_ + "/alias.cpfm");
    auto roots = ModelRoots::Resolve({root_});
    ASSERT_TRUE(roots.ok()) << roots.status().ToString();
    roots_ = *roots;
  }
  void TearDown() override {
    fs::remove_all(root_);
    fs::remove_all(outside_);
  }

  // The message with the requested path cut out, to compare answers for different paths.
  static std::string WithoutPath(const Status& status, const std::string& path) {
    std::string message = status.message();
    const size_t at = message.find(path);
    if (at != std::string::npos) message.erase(at, path.size());
    return message;
  }

  std::string root_, outside_;
  ModelRoots roots_;
};

TEST_F(ModelRootsTest, OpensFilesInsideTheRoots) {
  auto file = roots_.OpenInside(root_ + "/castle/1/model.cpfm", "model.cpfm");
  ASSERT_TRUE(file.ok()) << file.status().ToString();
  EXPECT_EQ(file->size(), 5u);
  // A symlink that stays inside is resolved and allowed; ".." that stays inside too.
  EXPECT_TRUE(roots_.OpenInside(root_ + "/alias.cpfm", "alias.cpfm").ok());
  EXPECT_TRUE(roots_.OpenInside(root_ + "/castle/../castle/1/model.cpfm", "model.cpfm").ok());
  EXPECT_EQ(roots_.OpenInside(root_ + "/castle/9/model.cpfm", "model.cpfm").status().code(),
            StatusCode::kNotFound);
}

TEST_F(ModelRootsTest, AnythingOutsideIsOneAnswerWhetherItExistsOrNot) {
  const std::vector<std::string> outside = {
      "/etc/hostname",                      // exists
      "/etc/cpfloc-no-such-file",           // does not
      outside_ + "/secret.cpfm",            // a model file, elsewhere
      root_ + "/escape.cpfm",               // a symlink out of the root
      root_ + "/elsewhere/secret.cpfm",     // through a symlinked folder
      root_ + "/elsewhere/missing.cpfm",    // ... to a file that does not exist
      root_ + "/../" + fs::path(outside_).filename().string() + "/secret.cpfm",  // ..
      root_ + "-sibling/x.cpfm",            // a prefix of the root is not the root
  };
  std::string first_message;
  for (const std::string& path : outside) {
    const Status status = roots_.OpenInside(path, "x").status();
    EXPECT_EQ(status.code(), StatusCode::kPermissionDenied) << path << ": " << status.ToString();
    const std::string message = WithoutPath(status, path);
    if (first_message.empty()) first_message = message;
    EXPECT_EQ(message, first_message) << path;
  }
  EXPECT_NE(first_message.find("not inside the folders open to ModelAdmin"), std::string::npos) << first_message;
}

TEST_F(ModelRootsTest, MalformedPathsAndNoRoots) {
  EXPECT_EQ(roots_.OpenInside("castle/1/model.cpfm", "m").status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(roots_.OpenInside("", "m").status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(roots_.OpenInside(root_ + std::string("/castle\0/etc/passwd", 19), "m").status().code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(roots_.OpenInside("/" + std::string(5000, 'a'), "m").status().code(), StatusCode::kInvalidArgument);
  const Status none = ModelRoots().OpenInside(root_ + "/castle/1/model.cpfm", "m").status();
  EXPECT_EQ(none.code(), StatusCode::kPermissionDenied);
  EXPECT_NE(none.message().find("admin.allowed_roots"), std::string::npos);
  EXPECT_EQ(ModelRoots::Resolve({root_ + "/nope"}).status().code(), StatusCode::kNotFound);
}

TEST_F(ModelRootsTest, AFifoInsideOpensWithoutBlocking) {
  ASSERT_EQ(::mkfifo((root_ + "/fifo.cpfm").c_str(), 0600), 0);
  auto fifo = roots_.OpenInside(root_ + "/fifo.cpfm", "fifo.cpfm");
  ASSERT_TRUE(fifo.ok()) << fifo.status().ToString();
  EXPECT_FALSE(fifo->is_regular());
  EXPECT_STREQ(fifo->kind(), "a FIFO");
}

}  // namespace
}  // namespace cpfloc::server
