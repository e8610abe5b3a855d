// cpfloc-client against the real cpfloc-server, both as child processes on 127.0.0.1 (the
// server on an ephemeral port announced through --port-file), on the castle dataset.
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>
#include <sstream>
#include <thread>

#include "build/model_builder.h"
#include "client/child_process.h"
#include "client/localization_client.h"
#include "colmap/query_list.h"
#include "features/query_source.h"
#include "colmap/pose_file.h"
#include "eval/evaluation.h"
#include "eval/pose_error.h"
#include "test_support/datasets.h"

namespace cpfloc::testing {
namespace {

// The localizer issue's bars for the castle queries.
constexpr double kMaxPositionErrorM = 0.25;
constexpr double kMaxRotationErrorDeg = 2.0;
constexpr double kMaxMedianPositionErrorM = 0.05;
constexpr double kTimeoutSeconds = 60.0;

struct Castle {
  std::string dataset;
  std::string dir;
  std::string queries;     // queries_with_intrinsics.txt
  std::string features;    // query_features.db
  std::string images;      // queries/images
  std::map<std::string, colmap::NamedPose> reference;
  ServerProcess server;
  std::string error;
};

Castle* g_castle = nullptr;

// Builds the castle model and starts one server hosting it twice ("castle", "castle_b") for
// the whole suite.
Castle& GetCastle(const std::string& dataset) {
  if (g_castle != nullptr) return *g_castle;
  g_castle = new Castle();
  Castle& c = *g_castle;
  spdlog::set_level(spdlog::level::warn);  // the model build's progress lines
  c.dataset = dataset;
  c.dir = MakeTempDir("cpfloc-client-e2e");
  c.queries = dataset + "/queries/queries_with_intrinsics.txt";
  c.features = dataset + "/queries/query_features.db";
  c.images = dataset + "/queries/images";
  auto reference = colmap::ReadPoseFile(dataset + "/queries/reference_poses.txt");
  if (!reference.ok()) {
    c.error = reference.status().ToString();
    return c;
  }
  for (const auto& pose : *reference) c.reference[pose.name] = pose;
  BuildOptions options;
  options.sparse_dir = dataset + "/map";
  options.database_path = dataset + "/map/database.db";
  options.out_path = c.dir + "/castle.cpfm";
  if (auto built = BuildModel(options); !built.ok()) {
    c.error = built.status().ToString();
    return c;
  }
  if (!c.server.Start(CPFLOC_SERVER_BINARY,
                      {"--workers", "2", "--model", "castle=" + options.out_path, "--model",
                       "castle_b=" + options.out_path},
                      c.dir)) {
    c.error = c.server.error();
  }
  return c;
}

class ClientEndToEnd : public ::testing::Test {
 protected:
  static void TearDownTestSuite() {
    if (g_castle == nullptr) return;
    if (!g_castle->server.address().empty()) {
      // The server stops cleanly on SIGTERM after all the traffic of the suite.
      EXPECT_EQ(g_castle->server.Stop(SIGTERM), 0) << g_castle->server.Log();
    }
    std::filesystem::remove_all(g_castle->dir);
    delete g_castle;
    g_castle = nullptr;
  }

  static ProcessResult Client(std::vector<std::string> args) {
    args.insert(args.begin(), CPFLOC_CLIENT_BINARY);
    return RunProcess(args, kTimeoutSeconds);
  }

  static PoseError ErrorAgainstReference(const Castle& c, const std::string& name, const nlohmann::json& pose) {
    const auto& ref = c.reference.at(name);
    const Eigen::Quaterniond q(pose["qw"].get<double>(), pose["qx"].get<double>(), pose["qy"].get<double>(),
                               pose["qz"].get<double>());
    const Eigen::Vector3d t(pose["tx"].get<double>(), pose["ty"].get<double>(), pose["tz"].get<double>());
    return ComputePoseError(q, t, ref.cam_from_world_rotation, ref.cam_from_world_translation);
  }

  // Scores a results file the way `cpfloc eval` scores an offline run (with the diagnostics
  // when given) and checks the localizer issue's bar on all six castle queries.
  static void ExpectAccuracyBar(const Castle& c, const std::string& results, const std::string& diagnostics) {
    auto entries = eval::ReadResultsFile(results);
    ASSERT_TRUE(entries.ok()) << entries.status().ToString();
    std::map<std::string, eval::QueryDiagnostics> diag;
    if (!diagnostics.empty()) {
      auto read = eval::ReadDiagnosticsFile(diagnostics);
      ASSERT_TRUE(read.ok()) << read.status().ToString();
      diag = std::move(read).value();
      ASSERT_EQ(diag.size(), 6u);
    }
    std::vector<colmap::NamedPose> references;
    for (const auto& [name, pose] : c.reference) references.push_back(pose);
    auto report = eval::Evaluate(*entries, references, diagnostics.empty() ? nullptr : &diag, {},
                                 eval::EvaluationOptions{});
    ASSERT_TRUE(report.ok()) << report.status().ToString();
    EXPECT_EQ(report->num_queries, 6u);
    EXPECT_EQ(report->num_localized, 6u);
    for (const auto& query : report->queries) {
      EXPECT_LE(query.position_m, kMaxPositionErrorM) << query.name;
      EXPECT_LE(query.rotation_deg, kMaxRotationErrorDeg) << query.name;
      if (!diagnostics.empty()) {
        EXPECT_GE(query.num_inliers, 12) << query.name;
        EXPECT_GT(query.total_ms, 0.0) << query.name;
      }
    }
    ASSERT_FALSE(report->within_counts.empty());
    EXPECT_EQ(report->within_counts[0], 6u);  // (0.25 m, 2 deg)
    EXPECT_LE(report->position_m.q50, kMaxMedianPositionErrorM);
  }

  static std::vector<nlohmann::json> JsonLines(const std::string& text) {
    std::vector<nlohmann::json> lines;
    std::istringstream in(text);
    std::string line;
    while (std::getline(in, line)) {
      if (!line.empty()) lines.push_back(nlohmann::json::parse(line, nullptr, false));
    }
    return lines;
  }
};

#define CPFLOC_CASTLE_SERVER(var)                             \
  CPFLOC_REQUIRE_DATASET(dataset_path_, "strecha_castle_p30"); \
  Castle& var = GetCastle(dataset_path_);                     \
  ASSERT_TRUE(var.error.empty()) << var.error

TEST_F(ClientEndToEnd, LocalizesAJpegWithSiftExtraction) {
  CPFLOC_CASTLE_SERVER(c);
  const auto run = Client({"localize", "--server", c.server.address(), "--model", "castle", "--queries", c.queries,
                           "--json", c.images + "/0012.jpg"});
  ASSERT_EQ(run.exit_code, 0) << run.err << run.out;
  const auto lines = JsonLines(run.out);
  ASSERT_EQ(lines.size(), 1u) << run.out;
  const auto& j = lines[0];
  ASSERT_TRUE(j.is_object()) << run.out;
  EXPECT_EQ(j["image"], c.images + "/0012.jpg");
  ASSERT_TRUE(j["success"].get<bool>()) << j.dump();
  EXPECT_EQ(j["model"], "castle");
  EXPECT_GT(j["diagnostics"]["num_query_descriptors"].get<uint64_t>(), 1000u);
  EXPECT_TRUE(j["diagnostics"]["focal_known"].get<bool>());  // the list's intrinsics went along
  EXPECT_GE(j["num_inliers"].get<uint32_t>(), 12u);
  const PoseError error = ErrorAgainstReference(c, "0012.jpg", j["cam_from_world"]);
  EXPECT_LE(error.position_m, kMaxPositionErrorM);
  EXPECT_LE(error.rotation_deg, kMaxRotationErrorDeg);
}

TEST_F(ClientEndToEnd, LocalizesFromTheFeatureDatabase) {
  CPFLOC_CASTLE_SERVER(c);
  const auto text = Client({"localize", "--server", c.server.address(), "--model", "castle", "--features",
                            c.features, "--queries", c.queries, "0002.jpg", "0017.jpg"});
  ASSERT_EQ(text.exit_code, 0) << text.err << text.out;
  for (const char* name : {"0002.jpg: localized", "0017.jpg: localized", "cam_from_world", "camera centre",
                           "final inliers", "round trip"}) {
    EXPECT_NE(text.out.find(name), std::string::npos) << name << " missing from:\n" << text.out;
  }
  const auto json = Client({"localize", "--server", c.server.address(), "--model", "castle_b", "--features",
                            c.features, "--queries", c.queries, "--json", "--return-inliers", "0022.jpg"});
  ASSERT_EQ(json.exit_code, 0) << json.err << json.out;
  const auto lines = JsonLines(json.out);
  ASSERT_EQ(lines.size(), 1u);
  ASSERT_TRUE(lines[0]["success"].get<bool>()) << lines[0].dump();
  EXPECT_EQ(lines[0]["model"], "castle_b");
  EXPECT_EQ(lines[0]["inlier_keypoint_indices"].size(), lines[0]["num_inliers"].get<size_t>());
  const PoseError error = ErrorAgainstReference(c, "0022.jpg", lines[0]["cam_from_world"]);
  EXPECT_LE(error.position_m, kMaxPositionErrorM);
  EXPECT_LE(error.rotation_deg, kMaxRotationErrorDeg);
}

// The castle queries and a LocalizationClient of the suite's server, for tests that call the
// client library directly rather than the binary.
struct DirectClient {
  std::vector<colmap::QueryEntry> list;
  std::unique_ptr<QuerySource> source;
  std::unique_ptr<client::LocalizationClient> remote;
};

void OpenDirectClient(const Castle& c, DirectClient* out) {
  auto list = colmap::ReadQueryList(c.queries);
  ASSERT_TRUE(list.ok()) << list.status().ToString();
  out->list = std::move(list).value();
  auto source = QuerySource::Open(c.features);
  ASSERT_TRUE(source.ok()) << source.status().ToString();
  out->source = std::move(source).value();
  client::ConnectionOptions connection;
  connection.target = c.server.address();
  auto remote = client::LocalizationClient::Create(connection);
  ASSERT_TRUE(remote.ok()) << remote.status().ToString();
  out->remote = std::move(remote).value();
}

// A prepared request is serialized once and sent with a per-call id appended to its bytes: the
// server must read each call's own id, and the same pose as for a request built per call.
TEST_F(ClientEndToEnd, PreparedRequestCarriesEachCallsRequestId) {
  CPFLOC_CASTLE_SERVER(c);
  DirectClient direct;
  ASSERT_NO_FATAL_FAILURE(OpenDirectClient(c, &direct));
  auto query = direct.source->Load(direct.list.front());
  ASSERT_TRUE(query.ok()) << query.status().ToString();
  auto& remote = direct.remote;
  client::RequestSettings settings;
  settings.model = "castle";
  settings.ransac_seed = 7;
  auto prepared = client::LocalizationClient::Prepare(query->view(), settings);
  ASSERT_TRUE(prepared.ok()) << prepared.status().ToString();

  auto fresh = remote->Localize(query->view(), settings, "built-per-call");
  ASSERT_TRUE(fresh.ok()) << fresh.status().ToString();
  ASSERT_TRUE(fresh->success);
  EXPECT_EQ(fresh->request_id, "built-per-call");
  for (const std::string id : {"first", "a-much-longer-second-request-id", "", "x"}) {
    auto result = remote->Localize(*prepared, id);
    ASSERT_TRUE(result.ok()) << id << ": " << result.status().ToString();
    EXPECT_EQ(result->request_id, id);
    EXPECT_EQ(result->num_inliers, fresh->num_inliers) << id;
    EXPECT_LT((result->camera_center - fresh->camera_center).norm(), 1e-9) << id;
  }
}

// TLS and mutual TLS between the real binaries: the right roots connect, plaintext and
// missing client certificates are refused.
TEST_F(ClientEndToEnd, TlsAndMutualTls) {
  CPFLOC_CASTLE_SERVER(c);
  const std::string dir = MakeTempDir("cpfloc-client-tls");
  const std::string made = MakeTestCertificates(dir);
  ASSERT_TRUE(made.empty()) << made;
  const std::string model = "castle=" + c.dir + "/castle.cpfm";
  for (const char* sub : {"/tls", "/mutual", "/half"}) std::filesystem::create_directories(dir + sub);

  ServerProcess tls;
  ASSERT_TRUE(tls.Start(CPFLOC_SERVER_BINARY,
                        {"--model", model, "--tls-cert", dir + "/server.pem", "--tls-key", dir + "/server.key"},
                        dir + "/tls"))
      << tls.error();
  const auto listed = Client({"models", "--server", tls.address(), "--tls-ca", dir + "/ca.pem"});
  EXPECT_EQ(listed.exit_code, 0) << listed.err;
  EXPECT_NE(listed.out.find("castle"), std::string::npos) << listed.out;
  const auto localized = Client({"localize", "--server", tls.address(), "--tls-ca", dir + "/ca.pem", "--model",
                                 "castle", "--features", c.features, "--queries", c.queries, "0002.jpg"});
  EXPECT_EQ(localized.exit_code, 0) << localized.err;
  EXPECT_NE(localized.out.find("0002.jpg: localized"), std::string::npos) << localized.out;
  const auto plaintext = Client({"models", "--server", tls.address(), "--attempts", "1"});
  EXPECT_NE(plaintext.exit_code, 0);
  EXPECT_NE(plaintext.err.find("UNAVAILABLE"), std::string::npos) << plaintext.err;
  const auto wrong_name = Client({"models", "--server", tls.address(), "--attempts", "1", "--tls-ca",
                                  dir + "/ca.pem", "--tls-server-name", "somebody.else"});
  EXPECT_NE(wrong_name.exit_code, 0) << "a certificate for another name was accepted";
  EXPECT_EQ(tls.Stop(SIGTERM), 0) << tls.Log();

  ServerProcess mutual;
  ASSERT_TRUE(mutual.Start(CPFLOC_SERVER_BINARY,
                           {"--model", model, "--tls-cert", dir + "/server.pem", "--tls-key",
                            dir + "/server.key", "--tls-client-ca", dir + "/ca.pem"},
                           dir + "/mutual"))
      << mutual.error();
  const auto anonymous = Client({"models", "--server", mutual.address(), "--attempts", "1", "--tls-ca",
                                 dir + "/ca.pem"});
  EXPECT_NE(anonymous.exit_code, 0) << "a client without a certificate was accepted";
  const auto with_certificate = Client({"models", "--server", mutual.address(), "--tls-ca", dir + "/ca.pem",
                                        "--tls-cert", dir + "/client.pem", "--tls-key", dir + "/client.key"});
  EXPECT_EQ(with_certificate.exit_code, 0) << with_certificate.err;
  EXPECT_NE(with_certificate.out.find("castle"), std::string::npos) << with_certificate.out;
  EXPECT_EQ(mutual.Stop(SIGTERM), 0) << mutual.Log();

  // Half a key pair is refused at start, naming the missing key.
  ServerProcess half;
  EXPECT_FALSE(half.Start(CPFLOC_SERVER_BINARY, {"--model", model, "--tls-cert", dir + "/server.pem"},
                          dir + "/half"));
  EXPECT_NE(half.Log().find("tls.key_file is missing"), std::string::npos) << half.Log();
  std::filesystem::remove_all(dir);
}

// Mutual TLS with auth: a certificate subject listed in auth.tls_subjects gets its role without
// a token; another subject signed by the same CA needs a token (cpfloc-client --token-file).
// The admin listener has TLS settings of its own.
TEST_F(ClientEndToEnd, CertificateSubjectsMapToRoles) {
  CPFLOC_CASTLE_SERVER(c);
  const std::string dir = MakeTempDir("cpfloc-client-subjects");
  const std::string made = MakeTestCertificates(dir);
  ASSERT_TRUE(made.empty()) << made;
  // printf %s ops-secret | sha256sum
  std::ofstream(dir + "/tokens") << "ops admin sha256:32323cfa9ec9d62750daad0836a4cf3d7b60d23723b7852a529667deed01669f\n";
  std::ofstream(dir + "/ops.token") << "ops-secret\n";
  std::ofstream(dir + "/server.yaml")
      << "tls: {cert_file: " << dir << "/server.pem, key_file: " << dir << "/server.key, client_ca_file: " << dir
      << "/ca.pem}\nauth:\n  tokens_file: " << dir << "/tokens\n  tls_subjects:\n"
      << "    - {subject: \"CN=cpfloc-test-client\", role: localize}\n"
      // The admin plane on its own TCP port with its own TLS (no client certificates there).
      << "admin: {listen: '127.0.0.1:0', tls: {cert_file: " << dir << "/server.pem, key_file: " << dir
      << "/server.key}}\n"
      << "models: {list: [{name: castle, path: " << c.dir << "/castle.cpfm}]}\n";
  std::filesystem::create_directories(dir + "/server");
  ServerProcess server;
  ASSERT_TRUE(server.Start(CPFLOC_SERVER_BINARY, {"--config", dir + "/server.yaml"}, dir + "/server")) << server.error();
  const std::vector<std::string> tls = {"--tls-ca", dir + "/ca.pem", "--attempts", "1"};
  auto with = [&](std::vector<std::string> args, const std::string& who) {
    args.insert(args.end(), tls.begin(), tls.end());
    args.insert(args.end(), {"--tls-cert", dir + "/" + who + ".pem", "--tls-key", dir + "/" + who + ".key"});
    return Client(args);
  };
  const auto mapped = with({"localize", "--server", server.address(), "--model", "castle", "--features", c.features,
                            "--queries", c.queries, "0002.jpg"},
                           "client");
  EXPECT_EQ(mapped.exit_code, 0) << mapped.err;
  EXPECT_NE(mapped.out.find("0002.jpg: localized"), std::string::npos) << mapped.out;
  const auto unmapped = with({"models", "--server", server.address()}, "other");
  EXPECT_EQ(unmapped.exit_code, 1);
  EXPECT_NE(unmapped.err.find("UNAUTHENTICATED"), std::string::npos) << unmapped.err;
  EXPECT_NE(unmapped.err.find("'CN=cpfloc-other-client' is not in auth.tls_subjects"), std::string::npos)
      << unmapped.err;
  const auto token = with({"models", "--server", server.address(), "--token-file", dir + "/ops.token"}, "other");
  EXPECT_EQ(token.exit_code, 0) << token.err;
  // The admin token sees the host paths even on the public listener.
  EXPECT_NE(token.out.find(c.dir + "/castle.cpfm"), std::string::npos) << token.out;
  const auto no_path = with({"models", "--server", server.address()}, "client");
  EXPECT_EQ(no_path.exit_code, 0) << no_path.err;
  EXPECT_EQ(no_path.out.find(c.dir), std::string::npos) << no_path.out;

  // The admin listener: TLS of its own, and the admin role (a token: no certificate is asked there).
  ASSERT_FALSE(server.admin_address().empty());
  const auto admin = Client({"models", "--admin", server.admin_address(), "--tls-ca", dir + "/ca.pem",
                             "--token-file", dir + "/ops.token"});
  EXPECT_EQ(admin.exit_code, 0) << admin.err;
  EXPECT_NE(admin.out.find(c.dir + "/castle.cpfm"), std::string::npos) << admin.out;
  const auto plaintext = Client({"models", "--admin", server.admin_address(), "--attempts", "1", "--token-file",
                                 dir + "/ops.token"});
  EXPECT_NE(plaintext.exit_code, 0) << "plaintext reached the TLS admin listener";
  const auto no_token = Client({"unload", "--admin", server.admin_address(), "--tls-ca", dir + "/ca.pem", "castle"});
  EXPECT_EQ(no_token.exit_code, 1);
  EXPECT_NE(no_token.err.find("UNAUTHENTICATED"), std::string::npos) << no_token.err;
  EXPECT_EQ(server.Stop(SIGTERM), 0) << server.Log();
  std::filesystem::remove_all(dir);
}

TEST_F(ClientEndToEnd, ReplayOfAllQueriesMeetsTheAccuracyBar) {
  CPFLOC_CASTLE_SERVER(c);
  const std::string results = c.dir + "/replay_results.txt";
  const std::string diagnostics = c.dir + "/replay_diagnostics.jsonl";
  const auto run = Client({"replay", "--server", c.server.address(), "--model", "castle", "--queries", c.queries,
                           "--features", c.features, "--out", results, "--diagnostics", diagnostics,
                           "--concurrency", "2"});
  ASSERT_EQ(run.exit_code, 0) << run.err << run.out;
  EXPECT_NE(run.out.find("localized 6 / 6"), std::string::npos) << run.out;
  ExpectAccuracyBar(c, results, diagnostics);
}

TEST_F(ClientEndToEnd, ReplayFromImagesMeetsTheAccuracyBar) {
  CPFLOC_CASTLE_SERVER(c);
  const std::string results = c.dir + "/replay_images.txt";
  const auto run = Client({"replay", "--server", c.server.address(), "--model", "castle", "--queries", c.queries,
                           "--images", c.images, "--out", results, "--concurrency", "2"});
  ASSERT_EQ(run.exit_code, 0) << run.err << run.out;
  ExpectAccuracyBar(c, results, "");
}

TEST_F(ClientEndToEnd, ClosedLoopLoadAtTwoConcurrentRequests) {
  CPFLOC_CASTLE_SERVER(c);
  const auto run = Client({"load", "--server", c.server.address(), "--model", "castle", "--queries", c.queries,
                           "--features", c.features, "--concurrency", "2", "--max", "--duration", "2.5", "--json"});
  ASSERT_EQ(run.exit_code, 0) << run.err << run.out;
  const auto report = nlohmann::json::parse(run.out, nullptr, false);
  ASSERT_TRUE(report.is_object()) << run.out;
  EXPECT_EQ(report["mode"], "closed");
  EXPECT_GT(report["throughput_rps"].get<double>(), 0.0);
  EXPECT_GT(report["ok"].get<uint64_t>(), 0u);
  EXPECT_EQ(report["errors"].get<uint64_t>(), 0u);
  EXPECT_TRUE(report["errors_by_status"].empty()) << report["errors_by_status"].dump();
  EXPECT_EQ(report["ok"], report["requests"]);
  EXPECT_EQ(report["localized"], report["ok"]);
  const auto& latency = report["latency_ms"];
  EXPECT_GT(latency["p50"].get<double>(), 0.0);
  EXPECT_LE(latency["p50"].get<double>(), latency["p90"].get<double>());
  EXPECT_LE(latency["p90"].get<double>(), latency["p99"].get<double>());
  EXPECT_LE(latency["p99"].get<double>(), latency["max"].get<double>());
  // It stopped by itself: at the end of its duration plus the requests then in flight.
  EXPECT_GE(report["elapsed_s"].get<double>(), 2.5);
  EXPECT_LT(run.seconds, 2.5 + 10.0);
}

TEST_F(ClientEndToEnd, ClosedLoopLoadOnStreams) {
  CPFLOC_CASTLE_SERVER(c);
  const auto run = Client({"load", "--server", c.server.address(), "--model", "castle", "castle_b", "--queries",
                           c.queries, "--features", c.features, "--concurrency", "2", "--stream", "--duration",
                           "2", "--json"});
  ASSERT_EQ(run.exit_code, 0) << run.err << run.out;
  const auto report = nlohmann::json::parse(run.out, nullptr, false);
  ASSERT_TRUE(report.is_object()) << run.out;
  EXPECT_EQ(report["rpc"], "stream");
  EXPECT_GT(report["ok"].get<uint64_t>(), 2u);
  EXPECT_EQ(report["errors"].get<uint64_t>(), 0u) << report["errors_by_status"].dump();
  EXPECT_EQ(report["ok"], report["requests"]);
  EXPECT_EQ(report["localized"], report["ok"]);
  EXPECT_GT(report["per_model"]["castle_b"]["ok"].get<uint64_t>(), 0u);
}

// A stream answers frames in order with their ids; a bad frame ends it with that frame's status,
// later frames on it fail at once, and a new stream works again.
TEST_F(ClientEndToEnd, StreamAnswersInOrderAndEndsOnAnError) {
  CPFLOC_CASTLE_SERVER(c);
  DirectClient direct;
  ASSERT_NO_FATAL_FAILURE(OpenDirectClient(c, &direct));
  auto& remote = direct.remote;
  const std::vector<colmap::QueryEntry>* list = &direct.list;
  auto& source = direct.source;
  std::vector<client::PreparedRequest> prepared;
  client::RequestSettings settings;
  settings.model = "castle";
  for (const auto& entry : *list) {
    auto query = source->Load(entry);
    ASSERT_TRUE(query.ok()) << query.status().ToString();
    auto request = client::LocalizationClient::Prepare(query->view(), settings);
    ASSERT_TRUE(request.ok()) << request.status().ToString();
    prepared.push_back(std::move(request).value());
  }
  auto stream = remote->OpenStream("castle", 60.0);
  ASSERT_TRUE(stream.ok()) << stream.status().ToString();
  for (size_t i = 0; i < prepared.size(); ++i) {
    auto result = (*stream)->Localize(prepared[i], "frame-" + std::to_string(i));
    ASSERT_TRUE(result.ok()) << result.status().ToString();
    EXPECT_EQ(result->request_id, "frame-" + std::to_string(i));
    EXPECT_TRUE(result->success) << (*list)[i].name;
    EXPECT_LT(ErrorAgainstReference(c, (*list)[i].name, RemoteResultToJson(*result)["cam_from_world"]).position_m,
              kMaxPositionErrorM);
  }
  client::RequestSettings unknown = settings;
  unknown.model = "no-such-model";
  auto query = source->Load(list->front());
  ASSERT_TRUE(query.ok());
  auto bad = client::LocalizationClient::Prepare(query->view(), unknown);
  ASSERT_TRUE(bad.ok());
  // A frame of another model than the stream's (its x-cpfloc-model metadata, on which a proxy
  // routed it) is refused, never answered from this replica's map.
  auto refused = (*stream)->Localize(*bad, "bad");
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), StatusCode::kInvalidArgument) << refused.status().ToString();
  EXPECT_NE(refused.status().message().find("x-cpfloc-model metadata is 'castle' but the request's model is "
                                            "'no-such-model'"),
            std::string::npos)
      << refused.status().message();
  auto after = (*stream)->Localize(prepared[0], "after");
  EXPECT_FALSE(after.ok());
  EXPECT_EQ(after.status().code(), StatusCode::kInvalidArgument);
  // A stream of an unknown model: NOT_FOUND naming it.
  auto unknown_stream = remote->OpenStream("no-such-model", 60.0);
  ASSERT_TRUE(unknown_stream.ok()) << unknown_stream.status().ToString();
  auto not_found = (*unknown_stream)->Localize(*bad, "bad");
  ASSERT_FALSE(not_found.ok());
  EXPECT_EQ(not_found.status().code(), StatusCode::kNotFound) << not_found.status().ToString();
  EXPECT_NE(not_found.status().message().find("no-such-model"), std::string::npos) << not_found.status().message();
  auto again = remote->OpenStream("castle", 60.0);
  ASSERT_TRUE(again.ok()) << again.status().ToString();
  auto fresh = (*again)->Localize(prepared[0], "fresh");
  ASSERT_TRUE(fresh.ok()) << fresh.status().ToString();
  EXPECT_EQ(fresh->request_id, "fresh");
  EXPECT_TRUE((*again)->Close().ok());
}

TEST_F(ClientEndToEnd, OpenLoopLoadSpreadsOverTwoModels) {
  CPFLOC_CASTLE_SERVER(c);
  constexpr double kRate = 8.0, kDuration = 2.0;
  const auto run = Client({"load", "--server", c.server.address(), "--model", "castle", "--model", "castle_b",
                           "--queries", c.queries, "--features", c.features, "--concurrency", "4", "--rate",
                           std::to_string(kRate), "--duration", std::to_string(kDuration), "--json"});
  ASSERT_EQ(run.exit_code, 0) << run.err << run.out;
  const auto report = nlohmann::json::parse(run.out, nullptr, false);
  ASSERT_TRUE(report.is_object()) << run.out;
  EXPECT_EQ(report["mode"], "open");
  // A fixed rate: the slots of the duration, whatever the latency. A slot that every worker was
  // too busy to start before the end (a slow, e.g. sanitized, server) is reported unsent.
  const auto requests = report["requests"].get<uint64_t>();
  const auto unsent = report["unsent_slots"].get<uint64_t>();
  EXPECT_EQ(requests + unsent, static_cast<uint64_t>(kRate * kDuration));
  EXPECT_LE(unsent, static_cast<uint64_t>(kRate * kDuration / 2)) << "castle answers in well under 1 s";
  EXPECT_EQ(report["errors"].get<uint64_t>(), 0u);
  // Slots alternate between the models, and are started in order: the counts differ by at most
  // the slots that were in flight at once.
  const auto castle = report["per_model"]["castle"]["requests"].get<uint64_t>();
  const auto castle_b = report["per_model"]["castle_b"]["requests"].get<uint64_t>();
  EXPECT_EQ(castle + castle_b, requests);
  EXPECT_LE(std::max(castle, castle_b) - std::min(castle, castle_b), 4u);
  if (unsent == 0) {
    EXPECT_EQ(castle, static_cast<uint64_t>(kRate * kDuration / 2));
    EXPECT_EQ(castle_b, static_cast<uint64_t>(kRate * kDuration / 2));
  }
}

TEST_F(ClientEndToEnd, UnreadableImageFailsWithItsName) {
  CPFLOC_CASTLE_SERVER(c);
  const std::string fake = c.dir + "/broken.jpg";
  std::ofstream(fake) << "this is not a JPEG";
  const auto run = Client({"localize", "--server", c.server.address(), "--model", "castle", fake});
  EXPECT_NE(run.exit_code, 0);
  EXPECT_NE(run.err.find(fake), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("cannot be decoded"), std::string::npos) << run.err;
  const auto missing = Client({"localize", "--server", c.server.address(), "--model", "castle", c.dir + "/none.jpg"});
  EXPECT_NE(missing.exit_code, 0);
  EXPECT_NE(missing.err.find(c.dir + "/none.jpg"), std::string::npos) << missing.err;
}

TEST_F(ClientEndToEnd, MissingModelFailsWithNotFound) {
  CPFLOC_CASTLE_SERVER(c);
  const auto localize = Client({"localize", "--server", c.server.address(), "--model", "atlantis", "--features",
                                c.features, "0002.jpg"});
  EXPECT_NE(localize.exit_code, 0);
  EXPECT_NE(localize.err.find("NOT_FOUND"), std::string::npos) << localize.err;
  EXPECT_NE(localize.err.find("atlantis"), std::string::npos) << localize.err;
  const auto replay = Client({"replay", "--server", c.server.address(), "--model", "atlantis", "--queries", c.queries,
                              "--features", c.features, "--out", c.dir + "/never.txt"});
  EXPECT_EQ(replay.exit_code, 1);
  EXPECT_NE(replay.err.find("atlantis"), std::string::npos) << replay.err;
  EXPECT_FALSE(std::filesystem::exists(c.dir + "/never.txt"));
  const auto load = Client({"load", "--server", c.server.address(), "--model", "castle", "--model", "atlantis",
                            "--queries", c.queries, "--features", c.features, "--max", "--duration", "1"});
  EXPECT_EQ(load.exit_code, 1);
  EXPECT_NE(load.err.find("atlantis"), std::string::npos) << load.err;
}

// A loopback port with nothing listening (bound, then released).
int ClosedPort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  address.sin_port = 0;
  socklen_t length = sizeof(address);
  if (bind(fd, reinterpret_cast<sockaddr*>(&address), sizeof(address)) != 0 ||
      getsockname(fd, reinterpret_cast<sockaddr*>(&address), &length) != 0) {
    close(fd);
    return -1;
  }
  close(fd);
  return ntohs(address.sin_port);
}

TEST_F(ClientEndToEnd, UnreachableServerFailsWithUnavailableAfterRetries) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  const int port = ClosedPort();
  ASSERT_GT(port, 0);
  const std::string address = "127.0.0.1:" + std::to_string(port);
  const auto run = Client({"localize", "--server", address, "--model", "castle", "--features",
                           dataset + "/queries/query_features.db", "--attempts", "3", "--backoff", "0.05", "0002.jpg"});
  EXPECT_NE(run.exit_code, 0);
  EXPECT_NE(run.err.find("UNAVAILABLE"), std::string::npos) << run.err;
  EXPECT_NE(run.err.find(address), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("3 attempts"), std::string::npos) << run.err;
  EXPECT_LT(run.seconds, 20.0);
  const auto replay = Client({"replay", "--server", "ipv4:" + address, "--model", "castle", "--queries",
                              dataset + "/queries/queries_with_intrinsics.txt", "--features",
                              dataset + "/queries/query_features.db", "--out", "/tmp/never-written.txt",
                              "--attempts", "2", "--backoff", "0.05"});
  EXPECT_EQ(replay.exit_code, 1);
  EXPECT_NE(replay.err.find("UNAVAILABLE"), std::string::npos) << replay.err;
}

}  // namespace
}  // namespace cpfloc::testing

namespace cpfloc::testing {
namespace {

struct ScopedDir {
  std::string path;
  ~ScopedDir() { std::filesystem::remove_all(path); }
};

// A server with one worker and no queue refuses what it cannot start: RESOURCE_EXHAUSTED,
// counted by status in the load report; with retries most of those requests get through.
TEST_F(ClientEndToEnd, LoadReportsResourceExhaustedAndRetriesIt) {
  CPFLOC_CASTLE_SERVER(c);
  const ScopedDir dir{MakeTempDir("cpfloc-client-busy")};  // outlives the server below
  ServerProcess busy;
  ASSERT_TRUE(busy.Start(CPFLOC_SERVER_BINARY,
                         {"--workers", "1", "--queue-limit", "0", "--model", "castle=" + c.dir + "/castle.cpfm"}, dir.path))
      << busy.error();
  const std::vector<std::string> common{"load", "--server", busy.address(), "--model", "castle", "--queries",
                                        c.queries, "--features", c.features, "--concurrency", "3", "--max",
                                        "--duration", "1.5", "--json"};
  std::vector<std::string> no_retries = common;
  no_retries.insert(no_retries.end(), {"--attempts", "1"});
  const auto refused = Client(no_retries);
  EXPECT_EQ(refused.exit_code, 2) << refused.err;  // completed, with failed requests
  const auto report = nlohmann::json::parse(refused.out, nullptr, false);
  ASSERT_TRUE(report.is_object()) << refused.out;
  EXPECT_GT(report["ok"].get<uint64_t>(), 0u);
  EXPECT_GT(report["errors_by_status"].value("RESOURCE_EXHAUSTED", 0u), 0u) << report.dump();
  EXPECT_EQ(report["errors_by_status"].size(), 1u) << report["errors_by_status"].dump();
  EXPECT_EQ(report["retries"].get<uint64_t>(), 0u);

  std::vector<std::string> retried = common;
  retried.insert(retried.end(), {"--attempts", "50", "--backoff", "0.005", "--max-backoff", "0.02"});
  const auto with_retries = Client(retried);
  const auto retry_report = nlohmann::json::parse(with_retries.out, nullptr, false);
  ASSERT_TRUE(retry_report.is_object()) << with_retries.out << with_retries.err;
  EXPECT_GT(retry_report["retries"].get<uint64_t>(), 0u);
  EXPECT_GT(retry_report["ok"].get<uint64_t>(), 0u);
  EXPECT_LT(retry_report["errors"].get<uint64_t>(), report["errors"].get<uint64_t>());
  EXPECT_EQ(busy.Stop(SIGTERM), 0);
}

// Issue 13 (7): `load --attempts 1` against a server that went away sent 741,195 requests in
// 11 s. A slot now backs off after each connection failure, and the report counts them apart.
TEST_F(ClientEndToEnd, LoadBacksOffWhenTheServerStops) {
  CPFLOC_CASTLE_SERVER(c);
  const ScopedDir dir{MakeTempDir("cpfloc-client-stops")};  // outlives the server below
  ServerProcess stopping;
  ASSERT_TRUE(stopping.Start(CPFLOC_SERVER_BINARY, {"--model", "castle=" + c.dir + "/castle.cpfm"}, dir.path))
      << stopping.error();
  ProcessResult run;
  std::thread load([&] {
    run = Client({"load", "--server", stopping.address(), "--model", "castle", "--queries", c.queries, "--features",
                  c.features, "--concurrency", "2", "--max", "--duration", "9", "--attempts", "1", "--json"});
  });
  std::this_thread::sleep_for(std::chrono::seconds(4));  // the load tool has started sending
  EXPECT_EQ(stopping.Stop(SIGTERM), 0);
  load.join();
  EXPECT_EQ(run.exit_code, 2) << run.err;  // it ran, with failed requests
  const auto report = nlohmann::json::parse(run.out, nullptr, false);
  ASSERT_TRUE(report.is_object()) << run.out << run.err;
  const uint64_t failures = report["connection_failures"].get<uint64_t>();
  EXPECT_GT(failures, 0u) << report.dump();
  // The failures were the server being gone, counted apart and backed off: about 6 per slot in
  // the ~5 s left (0.1 s doubling, jittered); without the back-off, tens of thousands. (A call
  // racing gRPC's own shutdown, after the drain, can still end CANCELLED: at most one per slot,
  // docs/RELIABILITY.md "residual".)
  EXPECT_EQ(report["errors_by_status"].value("UNAVAILABLE", 0u), failures) << report.dump();
  EXPECT_LE(report["errors"].get<uint64_t>() - failures, 2u) << report.dump();
  EXPECT_LE(failures, 40u) << report.dump();
  EXPECT_GT(report["connection_backoff_seconds"].get<double>(), 1.0) << report.dump();
}

// A loopback port whose connections are accepted and closed at once, counting the attempts, until
// Release(): a client dialling it gets UNAVAILABLE, and the test knows when it has tried.
class RefusingPort {
 public:
  RefusingPort() {
    // CLOEXEC: the client child process must not inherit (and keep listening on) this port.
    fd_ = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    const int one = 1;
    setsockopt(fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof(one));
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t length = sizeof(address);
    if (bind(fd_, reinterpret_cast<sockaddr*>(&address), sizeof(address)) != 0 || listen(fd_, 16) != 0 ||
        getsockname(fd_, reinterpret_cast<sockaddr*>(&address), &length) != 0) {
      return;
    }
    port_ = ntohs(address.sin_port);
    acceptor_ = std::thread([this] {
      while (!stop_) {
        pollfd ready{fd_, POLLIN, 0};
        if (poll(&ready, 1, 20) <= 0) continue;
        const int connection = accept4(fd_, nullptr, nullptr, SOCK_CLOEXEC);
        if (connection < 0) continue;
        close(connection);
        ++accepted_;
      }
    });
  }
  ~RefusingPort() { Release(); }
  int port() const { return port_; }
  // Waits (bounded) until a client has dialled at least `attempts` times.
  bool WaitForAttempts(int attempts, std::chrono::seconds limit) const {
    const auto end = std::chrono::steady_clock::now() + limit;
    while (accepted_ < attempts && std::chrono::steady_clock::now() < end) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return accepted_ >= attempts;
  }
  void Release() {
    stop_ = true;
    if (acceptor_.joinable()) acceptor_.join();
    if (fd_ >= 0) close(fd_);
    fd_ = -1;
  }

 private:
  int fd_ = -1;
  int port_ = 0;
  std::atomic<bool> stop_{false};
  std::atomic<int> accepted_{0};
  std::thread acceptor_;
};

// UNAVAILABLE is retried with backoff: a client started before its server gets its answer.
TEST_F(ClientEndToEnd, RetriesUntilTheServerComesUp) {
  CPFLOC_CASTLE_SERVER(c);
  RefusingPort refusing;
  ASSERT_GT(refusing.port(), 0);
  const std::string address = "127.0.0.1:" + std::to_string(refusing.port());
  ProcessResult run;
  std::thread client([&] {
    run = Client({"localize", "--server", address, "--model", "castle", "--features", c.features, "--attempts", "30",
                  "--backoff", "0.1", "--max-backoff", "0.5", "--json", "0002.jpg"});
  });
  // The server starts only once the client has been turned away, however slow the machine is.
  const bool turned_away = refusing.WaitForAttempts(1, std::chrono::seconds(60));
  refusing.Release();
  const ScopedDir dir{MakeTempDir("cpfloc-client-late")};  // outlives the server below
  ServerProcess late;
  const bool started =
      late.Start(CPFLOC_SERVER_BINARY, {"--model", "castle=" + c.dir + "/castle.cpfm"}, dir.path, address);
  client.join();
  ASSERT_TRUE(turned_away) << "the client never dialled " << address;
  ASSERT_TRUE(started) << late.error();
  EXPECT_EQ(late.Stop(SIGTERM), 0);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const auto lines = JsonLines(run.out);
  ASSERT_EQ(lines.size(), 1u) << run.out;
  EXPECT_TRUE(lines[0]["success"].get<bool>());
  EXPECT_GT(lines[0]["attempts"].get<uint32_t>(), 1u);
}

}  // namespace
}  // namespace cpfloc::testing
