#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "server/model_repository.h"
#include "server/server_config.h"
#include "server/tls_credentials.h"
#include "server/worker_pool.h"
#include "test_support/datasets.h"

namespace cpfloc::server {
namespace {

TEST(ServerConfig, ParsesEveryKey) {
  auto config = ParseServerConfig(R"(
listen: 0.0.0.0:6000
metrics_listen: 127.0.0.1:0
workers: 3
queue_limit: 5
intra_query_threads: 2
shutdown_grace_seconds: 2.5
retain_freed_memory_mb: 0
tls: {cert_file: /etc/c.pem, key_file: /etc/k.pem, client_ca_file: /etc/ca.pem}
listener_stall_seconds: 4
limits: {max_features_per_request: 900, max_image_dimension: 4000, max_message_bytes: 2000000, max_connections: 77}
localizer: {preset: aachen, verify_checksums: false, prior_hamming_slack: 4, prior_slack_on_failure_only: false,
            prior_region_matching: true}
models:
  list:
    - {name: a, path: /m/a.cpfm}
    - {name: b, path: /m/b.cpfm, version: "7"}
)", "test.yaml");
  ASSERT_TRUE(config.ok()) << config.status().ToString();
  EXPECT_EQ(config->listen_address, "0.0.0.0:6000");
  EXPECT_EQ(config->workers, 3u);
  EXPECT_EQ(config->queue_limit, 5u);
  EXPECT_EQ(config->intra_query_threads, 2u);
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
  EXPECT_EQ(config->prior.hamming_slack, 4u);
  EXPECT_FALSE(config->prior.slack_on_failure_only);
  EXPECT_TRUE(config->prior.region_matching);
  ASSERT_EQ(config->models.size(), 2u);
  EXPECT_EQ(config->models[0].version, "1");
  EXPECT_EQ(config->models[1].version, "7");
}

TEST(ServerConfig, IntraQueryThreadsRangeAndTheQueueDepthRule) {
  auto bad = ParseServerConfig("listen: 0.0.0.0:6000\nintra_query_threads: 0\n", "test.yaml");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("intra_query_threads is 0"), std::string::npos)
      << bad.status().ToString();
  // Off, or anything queued: one thread. Otherwise this request plus the idle workers, capped.
  EXPECT_EQ(IntraQueryThreads(1, 4, 1, 0), 1u);
  EXPECT_EQ(IntraQueryThreads(4, 4, 1, 1), 1u);
  EXPECT_EQ(IntraQueryThreads(4, 4, 1, 0), 4u);
  EXPECT_EQ(IntraQueryThreads(2, 4, 1, 0), 2u);
  EXPECT_EQ(IntraQueryThreads(4, 4, 3, 0), 2u);
  EXPECT_EQ(IntraQueryThreads(4, 2, 2, 0), 1u);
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
  auto trim = ParseServerConfig("heap_trim_interval_seconds: 7200\n", "c.yaml");
  ASSERT_FALSE(trim.ok());
  EXPECT_NE(trim.status().message().find("heap_trim_interval_seconds is 7200"), std::string::npos)
      << trim.status().message();
  EXPECT_EQ(ParseServerConfig("listen: a:1\n", "c.yaml")->heap_trim_interval_seconds, 10.0);
  EXPECT_EQ(ParseServerConfig("listen: a:1\nheap_trim_interval_seconds: 0\n", "c.yaml")->heap_trim_interval_seconds, 0.0);
  auto half_tls = ParseServerConfig("tls: {key_file: k.pem}\n", "c.yaml");
  ASSERT_FALSE(half_tls.ok());
  EXPECT_NE(half_tls.status().message().find("tls.cert_file is missing"), std::string::npos);
  auto ca_only = ParseServerConfig("tls: {client_ca_file: ca.pem}\n", "c.yaml");
  ASSERT_FALSE(ca_only.ok());
  EXPECT_NE(ca_only.status().message().find("tls.client_ca_file"), std::string::npos);
  auto twice = ParseServerConfig("models: {list: [{name: a, path: x}, {name: a, path: y}]}\n", "c.yaml");
  ASSERT_FALSE(twice.ok());
  EXPECT_NE(twice.status().message().find("twice"), std::string::npos);
  auto slack = ParseServerConfig("localizer: {prior_hamming_slack: 200}\n", "c.yaml");
  ASSERT_FALSE(slack.ok());
  EXPECT_NE(slack.status().message().find("prior.hamming_slack is 200"), std::string::npos)
      << slack.status().message();
  // The defaults: 8 bits of slack, only after the attempt at tau failed.
  EXPECT_EQ(ParseServerConfig("listen: a:1\n", "c.yaml")->prior.hamming_slack, 8u);
  EXPECT_TRUE(ParseServerConfig("listen: a:1\n", "c.yaml")->prior.slack_on_failure_only);
  auto preset = ParseServerConfig("localizer: {preset: nowhere}\n", "c.yaml");
  EXPECT_FALSE(preset.ok());
  EXPECT_FALSE(ParseServerConfig("workers: [1, 2]\n", "c.yaml").ok());
}

TEST(ServerConfig, ParsesTheSecurityKeys) {
  auto config = ParseServerConfig(R"(
listen: 0.0.0.0:6000
reflection: false
tls: {cert_file: /etc/c.pem, key_file: /etc/k.pem, client_ca_file: /etc/ca.pem}
admin:
  listen: unix:/run/cpfloc/admin.sock
  allowed_roots: [/srv/models, /srv/extra]
  tls: {cert_file: /etc/a.pem, key_file: /etc/a.key}
auth:
  tokens_file: /etc/cpfloc/tokens
  tls_subjects:
    - {subject: "CN=fleet,O=Example", role: localize}
  max_in_flight_per_client: 4
metrics: {token_file: /etc/cpfloc/metrics-tokens}
limits: {max_models: 9, max_mapped_bytes: 1073741824, max_failed_models: 3}
)", "test.yaml");
  ASSERT_TRUE(config.ok()) << config.status().ToString();
  EXPECT_FALSE(config->reflection);
  EXPECT_EQ(config->admin.listen, "unix:/run/cpfloc/admin.sock");
  EXPECT_EQ(UnixSocketPath(config->admin.listen), "/run/cpfloc/admin.sock");
  EXPECT_EQ(config->admin.allowed_roots, (std::vector<std::string>{"/srv/models", "/srv/extra"}));
  EXPECT_EQ(config->AdminRoots(), config->admin.allowed_roots);
  EXPECT_EQ(config->admin.tls.cert_file, "/etc/a.pem");
  EXPECT_EQ(config->auth.tokens_file, "/etc/cpfloc/tokens");
  ASSERT_EQ(config->auth.tls_subjects.size(), 1u);
  EXPECT_EQ(config->auth.tls_subjects[0].subject, "CN=fleet,O=Example");
  EXPECT_EQ(config->auth.tls_subjects[0].role, "localize");
  EXPECT_EQ(config->auth.max_in_flight_per_client, 4u);
  EXPECT_EQ(config->metrics_token_file, "/etc/cpfloc/metrics-tokens");
  EXPECT_EQ(config->max_models, 9u);
  EXPECT_EQ(config->max_mapped_bytes, uint64_t{1} << 30);
  EXPECT_EQ(config->max_failed_models, 3u);
  // Without allowed_roots, ModelAdmin paths may point into the repository only.
  ServerConfig defaults;
  EXPECT_TRUE(defaults.AdminRoots().empty());
  defaults.model_repository = "/srv/repo";
  EXPECT_EQ(defaults.AdminRoots(), std::vector<std::string>{"/srv/repo"});
}

TEST(ServerConfig, AnAdminListenerNobodyCanReachByAccident) {
  struct Case {
    const char* yaml;
    const char* expected;
  };
  const std::vector<Case> cases = {
      {"admin: {listen: 'unix:relative.sock'}\n", "unix:/ABSOLUTE/PATH"},
      {"admin: {listen: 'unix-abstract:cpfloc'}\n", "an abstract socket has no permissions"},
      {"admin: {listen: '0.0.0.0:7000'}\n", "reachable from other hosts, without credentials"},
      {"listen: 127.0.0.1:7000\nadmin: {listen: '127.0.0.1:7000'}\n", "the same address as listen"},
      {"admin: {listen: 'nonsense'}\n", "admin.listen is 'nonsense'; expected HOST:PORT"},
      {"admin: {allowed_roots: [relative/dir]}\n", "admin.allowed_roots: 'relative/dir' is not an absolute path"},
      {"admin: {tls: {cert_file: a.pem}}\n", "admin.tls.key_file is missing"},
      {"auth: {tls_subjects: [{subject: 'CN=x', role: localize}]}\n", "auth.tls_subjects needs mutual TLS"},
      {"tls: {cert_file: c, key_file: k, client_ca_file: ca}\nauth: {tls_subjects: [{subject: 'CN=x', role: god}]}\n",
       "role of 'CN=x' is 'god'"},
      {"auth: {max_in_flight_per_client: -1}\n", "max_in_flight_per_client"},
      {"limits: {max_models: 0}\n", "limits.max_models is 0"},
      {"limits: {max_mapped_bytes: 10}\n", "limits.max_mapped_bytes is 10"},
      {"models: {list: [{name: a, path: /m, version: 'x y'}]}\n", "version 'x y'"},
      {"auth: {tokenz: x}\n", "unknown key 'tokenz'"},
  };
  for (const Case& c : cases) {
    auto config = ParseServerConfig(c.yaml, "c.yaml");
    ASSERT_FALSE(config.ok()) << c.yaml;
    EXPECT_NE(config.status().message().find(c.expected), std::string::npos)
        << c.yaml << " -> " << config.status().message();
  }
  // Reachable from other hosts is fine with credentials, and loopback / Unix sockets are.
  EXPECT_TRUE(ParseServerConfig("admin: {listen: '0.0.0.0:7000'}\nauth: {tokens_file: /t}\n", "c.yaml").ok());
  EXPECT_TRUE(ParseServerConfig("admin: {listen: '127.0.0.1:0'}\n", "c.yaml").ok());
  EXPECT_TRUE(ParseServerConfig("admin: {listen: 'unix:///run/a.sock'}\n", "c.yaml").ok());
}

// The shipped examples parse and validate (the files they name need not exist to parse).
TEST(ServerConfig, TheExampleConfigsAreValid) {
  for (const char* name : {"server.yaml", "server-hardened.yaml"}) {
    const std::string path = std::string(CPFLOC_SOURCE_TREE) + "/configs/" + name;
    auto config = LoadServerConfig(path);
    ASSERT_TRUE(config.ok()) << config.status().ToString();
    if (std::string(name) == "server-hardened.yaml") {
      EXPECT_EQ(config->admin.listen, "unix:/run/cpfloc/admin.sock");
      EXPECT_FALSE(config->auth.tokens_file.empty());
      EXPECT_TRUE(config->tls.enabled());
      EXPECT_FALSE(config->reflection);
      EXPECT_FALSE(config->metrics_token_file.empty());
    }
  }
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
  touch("campus/bad version\x1b[31m");  // not a version label: skipped (and escaped in the log)
  touch("bad\nname/1");                 // not a model name: skipped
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
      if (a != b) {
        EXPECT_NE(VersionLess(a, b), VersionLess(b, a)) << a << " " << b;
      }
      for (const auto& c : labels) {
        if (VersionLess(a, b) && VersionLess(b, c)) {
          EXPECT_TRUE(VersionLess(a, c)) << a << b << c;
        }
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
