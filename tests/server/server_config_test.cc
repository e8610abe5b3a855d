#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "server/model_repository.h"
#include "server/server_config.h"
#include "server/tls_credentials.h"
#include "test_support/datasets.h"

namespace cpfloc::server {
namespace {

TEST(ServerConfig, ParsesEveryKey) {
  auto config = ParseServerConfig(R"(
listen: 0.0.0.0:6000
metrics_listen: 127.0.0.1:0
workers: 3
queue_limit: 5
shutdown_grace_seconds: 2.5
retain_freed_memory_mb: 0
tls: {cert_file: /etc/c.pem, key_file: /etc/k.pem, client_ca_file: /etc/ca.pem}
listener_stall_seconds: 4
limits: {max_features_per_request: 900, max_image_dimension: 4000, max_message_bytes: 2000000, max_connections: 77}
localizer: {preset: aachen, verify_checksums: false}
models:
  list:
    - {name: a, path: /m/a.cpfm}
    - {name: b, path: /m/b.cpfm, version: "7"}
)", "test.yaml");
  ASSERT_TRUE(config.ok()) << config.status().ToString();
  EXPECT_EQ(config->listen_address, "0.0.0.0:6000");
  EXPECT_EQ(config->workers, 3u);
  EXPECT_EQ(config->queue_limit, 5u);
  EXPECT_DOUBLE_EQ(config->shutdown_grace_seconds, 2.5);
  EXPECT_EQ(config->retain_freed_memory_mb, 0u);
  EXPECT_EQ(config->tls.cert_file, "/etc/c.pem");
  EXPECT_EQ(config->tls.key_file, "/etc/k.pem");
  EXPECT_EQ(config->tls.client_ca_file, "/etc/ca.pem");
  EXPECT_EQ(config->max_features_per_request, 900u);
  EXPECT_EQ(config->max_connections, 77u);
  EXPECT_DOUBLE_EQ(config->listener_stall_seconds, 4.0);
  EXPECT_EQ(config->localizer_preset, "aachen");
  EXPECT_FALSE(config->verify_checksums);
  ASSERT_EQ(config->models.size(), 2u);
  EXPECT_EQ(config->models[0].version, "1");
  EXPECT_EQ(config->models[1].version, "7");
}

TEST(ServerConfig, ErrorsNameTheKey) {
  auto unknown = ParseServerConfig("listen: a:1\nworkerz: 2\n", "c.yaml");
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.status().message().find("workerz"), std::string::npos);
  auto range = ParseServerConfig("workers: 0\n", "c.yaml");
  ASSERT_FALSE(range.ok());
  EXPECT_NE(range.status().message().find("workers is 0"), std::string::npos);
  auto retain = ParseServerConfig("retain_freed_memory_mb: 4096\n", "c.yaml");
  ASSERT_FALSE(retain.ok());
  EXPECT_NE(retain.status().message().find("retain_freed_memory_mb is 4096"), std::string::npos)
      << retain.status().message();
  auto half_tls = ParseServerConfig("tls: {key_file: k.pem}\n", "c.yaml");
  ASSERT_FALSE(half_tls.ok());
  EXPECT_NE(half_tls.status().message().find("tls.cert_file is missing"), std::string::npos);
  auto ca_only = ParseServerConfig("tls: {client_ca_file: ca.pem}\n", "c.yaml");
  ASSERT_FALSE(ca_only.ok());
  EXPECT_NE(ca_only.status().message().find("tls.client_ca_file"), std::string::npos);
  auto twice = ParseServerConfig("models: {list: [{name: a, path: x}, {name: a, path: y}]}\n", "c.yaml");
  ASSERT_FALSE(twice.ok());
  EXPECT_NE(twice.status().message().find("twice"), std::string::npos);
  auto preset = ParseServerConfig("localizer: {preset: nowhere}\n", "c.yaml");
  EXPECT_FALSE(preset.ok());
  EXPECT_FALSE(ParseServerConfig("workers: [1, 2]\n", "c.yaml").ok());
}

TEST(ServerConfig, ModelFlags) {
  auto spec = ParseModelFlag("castle=/data/castle.cpfm");
  ASSERT_TRUE(spec.ok());
  EXPECT_EQ(spec->name, "castle");
  EXPECT_EQ(spec->path, "/data/castle.cpfm");
  EXPECT_FALSE(ParseModelFlag("castle").ok());
  EXPECT_FALSE(ParseModelFlag("=x").ok());
  EXPECT_FALSE(ParseModelFlag("bad name=x").ok());
}

TEST(ModelRepository, ServesTheLatestVersion) {
  namespace fs = std::filesystem;
  const std::string root = testing::MakeTempDir("cpfloc-repo");
  auto touch = [&](const std::string& rel) {
    fs::create_directories(fs::path(root) / rel);
    std::ofstream(fs::path(root) / rel / kRepositoryModelFileName) << "x";
  };
  touch("city/2");
  touch("city/10");
  touch("city/9");
  fs::create_directories(fs::path(root) / "city/11");  // no model file: skipped
  touch("campus/2024-01-05");
  touch("campus/2024-03-01");
  fs::create_directories(fs::path(root) / "empty/1");
  auto specs = ScanModelRepository(root);
  ASSERT_TRUE(specs.ok()) << specs.status().ToString();
  ASSERT_EQ(specs->size(), 2u);
  EXPECT_EQ((*specs)[0].name, "campus");
  EXPECT_EQ((*specs)[0].version, "2024-03-01");
  EXPECT_EQ((*specs)[1].name, "city");
  EXPECT_EQ((*specs)[1].version, "10");
  EXPECT_EQ((*specs)[1].path, (fs::path(root) / "city/10/model.cpfm").string());
  EXPECT_EQ(ScanModelRepository(root + "/missing").status().code(), StatusCode::kNotFound);
  fs::remove_all(root);
}

// Issue 13: a 20-digit version sorted as a name and beat 10; "1" vs "01" depended on the
// directory order. Numbers of any length compare by value; spellings of one number are refused.
TEST(ModelRepository, VersionOrderIsTotalAndNumericAtAnyLength) {
  EXPECT_TRUE(VersionLess("10", "100000000000000000000"));
  EXPECT_FALSE(VersionLess("100000000000000000000", "10"));
  EXPECT_TRUE(VersionLess("99999999999999999999", "100000000000000000000"));
  EXPECT_TRUE(VersionLess("9", "10"));
  EXPECT_TRUE(VersionLess("100000000000000000000", "2024-01-05"));  // numbers before names
  EXPECT_TRUE(VersionLess("2024-01-05", "2024-03-01"));
  // The tie rule: equal numbers spelled differently order by text, so the order stays strict.
  EXPECT_TRUE(VersionLess("01", "1"));
  EXPECT_FALSE(VersionLess("1", "01"));
  EXPECT_FALSE(VersionLess("7", "7"));
  EXPECT_TRUE(VersionsAmbiguous("1", "01"));
  EXPECT_TRUE(VersionsAmbiguous("000", "0"));
  EXPECT_FALSE(VersionsAmbiguous("1", "1"));
  EXPECT_FALSE(VersionsAmbiguous("1", "10"));
  // Strict weak ordering over a mixed set: irreflexive, antisymmetric, transitive.
  const std::vector<std::string> labels = {"0", "00", "1", "01", "2", "10", "100000000000000000000",
                                           "a", "2024-01-05", "v2"};
  for (const auto& a : labels) {
    EXPECT_FALSE(VersionLess(a, a)) << a;
    for (const auto& b : labels) {
      if (a != b) EXPECT_NE(VersionLess(a, b), VersionLess(b, a)) << a << " " << b;
      for (const auto& c : labels) {
        if (VersionLess(a, b) && VersionLess(b, c)) EXPECT_TRUE(VersionLess(a, c)) << a << b << c;
      }
    }
  }
}

TEST(ModelRepository, LongVersionsWinAndAmbiguousSpellingsAreRefused) {
  namespace fs = std::filesystem;
  const std::string root = testing::MakeTempDir("cpfloc-repo-versions");
  auto touch = [&](const std::string& rel) {
    fs::create_directories(fs::path(root) / rel);
    std::ofstream(fs::path(root) / rel / kRepositoryModelFileName) << "x";
  };
  touch("long/10");
  touch("long/100000000000000000000");
  touch("twice/3");
  touch("twice/7");
  touch("twice/07");  // the latest is spelled twice: neither is served, 3 is
  touch("only/1");
  touch("only/01");   // no other version: the name is not served
  auto specs = ScanModelRepository(root);
  ASSERT_TRUE(specs.ok()) << specs.status().ToString();
  ASSERT_EQ(specs->size(), 2u);
  EXPECT_EQ((*specs)[0].name, "long");
  EXPECT_EQ((*specs)[0].version, "100000000000000000000");
  EXPECT_EQ((*specs)[1].name, "twice");
  EXPECT_EQ((*specs)[1].version, "3");
  fs::remove_all(root);
}

TEST(TlsCredentials, UnreadableOrNonPemFilesAreRefusedNamingTheKey) {
  TlsSettings tls;
  EXPECT_TRUE(MakeServerCredentials(tls).ok());  // plaintext
  tls.cert_file = "/nonexistent/server.pem";
  tls.key_file = "/nonexistent/server.key";
  const Status missing = MakeServerCredentials(tls).status();
  EXPECT_EQ(missing.code(), StatusCode::kNotFound);
  EXPECT_NE(missing.message().find("tls.cert_file '/nonexistent/server.pem'"), std::string::npos)
      << missing.message();
  const std::string dir = testing::MakeTempDir("cpfloc-tls-credentials");
  std::ofstream(dir + "/not.pem") << "just text\n";
  tls.cert_file = dir + "/not.pem";
  const Status not_pem = MakeServerCredentials(tls).status();
  EXPECT_EQ(not_pem.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(not_pem.message().find("not a PEM file"), std::string::npos) << not_pem.message();
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace cpfloc::server
