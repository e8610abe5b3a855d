// The security issue's cases end to end: the real cpfloc-server binary as a child process on
// 127.0.0.1 and a Unix socket, driven by gRPC stubs and by the cpfloc-client binary. (Mutual
// TLS subjects are in tests/client/client_end_to_end_test.cc, which has the certificates; the
// Python client's token support in python_client_test.py.)
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <condition_variable>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <thread>

#include "client/child_process.h"
#include "model/format.h"
#include "server/access_tokens.h"
#include "server/castle_models.h"
#include "server/grpc_test_client.h"
#include "test_support/datasets.h"
#include "util/crc32c.h"

namespace cpfloc::server {
namespace {

namespace fs = std::filesystem;
using testing::ProcessResult;
using testing::ServerProcess;

constexpr double kTimeoutSeconds = 60.0;

ProcessResult Client(const std::vector<std::string>& args) {
  std::vector<std::string> argv{CPFLOC_CLIENT_BINARY, "--quiet"};
  argv.insert(argv.end(), args.begin(), args.end());
  return testing::RunProcess(argv, kTimeoutSeconds);
}

std::string Subdir(const std::string& dir, const std::string& name) {
  fs::create_directories(dir + "/" + name);
  return dir + "/" + name;
}

// "NAME ROLE sha256:HEX" for a token.
std::string TokenLine(const std::string& name, const std::string& role, const std::string& token) {
  static constexpr char kHex[] = "0123456789abcdef";
  std::string line = name + " " + role + " sha256:";
  for (uint8_t byte : Sha256(token)) {
    line.push_back(kHex[byte >> 4]);
    line.push_back(kHex[byte & 0xf]);
  }
  return line + "\n";
}

void WriteFile(const std::string& path, const std::string& text, mode_t mode = 0600) {
  std::ofstream(path, std::ios::binary | std::ios::trunc) << text;
  ::chmod(path.c_str(), mode);
}

// One unary call with an optional bearer token and a deadline.
template <typename Call>
grpc::Status WithToken(const std::string& token, Call call, std::chrono::milliseconds deadline = std::chrono::seconds(20)) {
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + deadline);
  if (!token.empty()) context.AddMetadata("authorization", "Bearer " + token);
  return call(&context);
}

grpc::Status ListModels(v1::Localization::Stub& stub, const std::string& token, v1::ListModelsResponse* out) {
  return WithToken(token, [&](grpc::ClientContext* c) { return stub.ListModels(c, v1::ListModelsRequest(), out); });
}

grpc::Status AdminList(v1::ModelAdmin::Stub& stub, const std::string& token, v1::ListModelsResponse* out) {
  return WithToken(token, [&](grpc::ClientContext* c) { return stub.ListModels(c, v1::ListModelsRequest(), out); });
}

grpc::Status Load(v1::ModelAdmin::Stub& stub, const std::string& name, const std::string& path,
                  const std::string& token = "", std::chrono::milliseconds deadline = std::chrono::seconds(20),
                  const std::string& version = "") {
  v1::LoadModelRequest request;
  request.set_name(name);
  request.set_path(path);
  request.set_version(version);
  v1::ModelStatus status;
  return WithToken(token, [&](grpc::ClientContext* c) { return stub.LoadModel(c, request, &status); }, deadline);
}

#define CPFLOC_CASTLE(castle)                                        \
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");              \
  const auto& castle = testing::GetCastleModels(dataset);             \
  ASSERT_TRUE(castle.error.empty()) << castle.error

TEST(ServerSecurity, ModelAdminOnlyOnItsOwnSocket) {
  CPFLOC_CASTLE(castle);
  const std::string dir = testing::MakeTempDir("cpfloc-security-admin");

  // Without --admin-listen ModelAdmin does not exist; --no-reflection closes reflection too.
  ServerProcess plain;
  ASSERT_TRUE(plain.Start(CPFLOC_SERVER_BINARY, {"--model", "castle=" + castle.castle_path, "--no-reflection"},
                          Subdir(dir, "plain")))
      << plain.error();
  EXPECT_EQ(plain.admin_address(), "");
  auto plain_channel = testing::Connect(plain.address());
  auto plain_admin = v1::ModelAdmin::NewStub(plain_channel);
  EXPECT_EQ(Load(*plain_admin, "x", castle.castle_path).error_code(), grpc::StatusCode::UNIMPLEMENTED);
  std::vector<std::string> services;
  EXPECT_EQ(testing::ListServicesByReflection(plain_channel.get(), &services).error_code(),
            grpc::StatusCode::UNIMPLEMENTED);
  int serving = 0;
  ASSERT_TRUE(testing::HealthCheck(plain_channel.get(), "castle", &serving).ok());
  EXPECT_EQ(serving, 1);
  plain_channel.reset();
  plain_admin.reset();
  EXPECT_EQ(plain.Stop(SIGTERM), 0) << plain.Log();

  // A file that is not a socket where the socket should be is left alone: the start fails.
  std::ofstream(dir + "/not-a-socket") << "keep";
  ServerProcess refused;
  EXPECT_FALSE(refused.Start(CPFLOC_SERVER_BINARY, {"--admin-listen", "unix:" + dir + "/not-a-socket"},
                             Subdir(dir, "refused")));
  EXPECT_NE(refused.Log().find("cannot listen for gRPC on admin.listen"), std::string::npos) << refused.Log();
  std::string kept;
  std::getline(std::ifstream(dir + "/not-a-socket"), kept);
  EXPECT_EQ(kept, "keep");

  // With it: a 0600 socket, the third line of the port file, still UNIMPLEMENTED publicly.
  const std::string socket = dir + "/admin.sock";
  ServerProcess server;
  ASSERT_TRUE(server.Start(CPFLOC_SERVER_BINARY,
                           {"--model", "castle=" + castle.castle_path, "--admin-listen", "unix:" + socket,
                            "--admin-allowed-root", castle.directory},
                           Subdir(dir, "admin")))
      << server.error();
  EXPECT_EQ(server.admin_address(), "unix:" + socket);
  struct stat st {};
  ASSERT_EQ(::stat(socket.c_str(), &st), 0);
  EXPECT_TRUE(S_ISSOCK(st.st_mode));
  EXPECT_EQ(st.st_mode & 0777, 0600u);
  {
    auto public_admin = v1::ModelAdmin::NewStub(testing::Connect(server.address()));
    EXPECT_EQ(Load(*public_admin, "x", castle.castle_path).error_code(), grpc::StatusCode::UNIMPLEMENTED);
  }
  const auto loaded = Client({"load", "--admin", server.admin_address(), "alt", castle.castle_alt_path, "--version", "7"});
  EXPECT_EQ(loaded.exit_code, 0) << loaded.err;
  EXPECT_NE(loaded.out.find("alt  version 7  READY"), std::string::npos) << loaded.out;
  const auto admin_list = Client({"models", "--admin", server.admin_address()});
  EXPECT_EQ(admin_list.exit_code, 0) << admin_list.err;
  EXPECT_NE(admin_list.out.find(castle.castle_alt_path), std::string::npos) << admin_list.out;
  const auto public_list = Client({"models", "--server", server.address(), "--json"});
  EXPECT_EQ(public_list.exit_code, 0) << public_list.err;
  EXPECT_NE(public_list.out.find("\"alt\""), std::string::npos) << public_list.out;
  EXPECT_EQ(public_list.out.find(castle.directory), std::string::npos) << "host paths on the public port: " << public_list.out;
  const auto reloaded = Client({"reload", "--admin", server.admin_address(), "alt", "--path", castle.castle_path,
                                "--version", "8"});
  EXPECT_EQ(reloaded.exit_code, 0) << reloaded.err;
  EXPECT_NE(reloaded.out.find("alt  version 8  READY"), std::string::npos) << reloaded.out;
  const auto unloaded = Client({"unload", "--admin", server.admin_address(), "alt"});
  EXPECT_EQ(unloaded.exit_code, 0) << unloaded.err;
  EXPECT_NE(unloaded.out.find("alt: unloaded"), std::string::npos) << unloaded.out;
  // The admin verbs against the public port fail with UNIMPLEMENTED; without --admin they are refused.
  const auto wrong_port = Client({"unload", "--admin", server.address(), "castle"});
  EXPECT_EQ(wrong_port.exit_code, 1);
  EXPECT_NE(wrong_port.err.find("UNIMPLEMENTED"), std::string::npos) << wrong_port.err;
  const auto no_admin = Client({"load", "--server", server.address(), "castle", castle.castle_path});
  EXPECT_EQ(no_admin.exit_code, 1);
  EXPECT_EQ(server.Stop(SIGTERM), 0) << server.Log();
  EXPECT_FALSE(fs::exists(socket)) << "the socket file is removed at shutdown";
  fs::remove_all(dir);
}

TEST(ServerSecurity, TokensRolesAndTheirReload) {
  CPFLOC_CASTLE(castle);
  const std::string dir = testing::MakeTempDir("cpfloc-security-tokens");
  const std::string tokens = dir + "/tokens", metrics_tokens = dir + "/metrics-tokens";
  WriteFile(tokens, "# cpfloc tokens\n" + TokenLine("fleet", "localize", "fleet-secret-1") +
                        TokenLine("ops", "admin", "ops-secret-1"));
  WriteFile(metrics_tokens, TokenLine("prometheus", "metrics", "scrape-secret") +
                                TokenLine("fleet", "localize", "fleet-secret-1"));
  WriteFile(dir + "/fleet.token", "fleet-secret-1\n");
  WriteFile(dir + "/ops.token", "ops-secret-1\n");
  ServerProcess server;
  ASSERT_TRUE(server.Start(CPFLOC_SERVER_BINARY,
                           {"--model", "castle=" + castle.castle_path, "--auth-tokens", tokens,
                            "--metrics-listen", "127.0.0.1:0", "--metrics-token-file", metrics_tokens,
                            "--admin-listen", "unix:" + dir + "/admin.sock", "--admin-allowed-root",
                            castle.directory},
                           Subdir(dir, "server")))
      << server.error();
  auto channel = testing::Connect(server.address());
  auto stub = v1::Localization::NewStub(channel);
  auto admin = v1::ModelAdmin::NewStub(testing::Connect(server.admin_address()));
  v1::ListModelsResponse list;

  // None, wrong, wrong form: UNAUTHENTICATED; the message says what to send, never a token.
  grpc::Status none = ListModels(*stub, "", &list);
  EXPECT_EQ(none.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_NE(none.error_message().find("authorization: Bearer TOKEN"), std::string::npos) << none.error_message();
  EXPECT_EQ(ListModels(*stub, "fleet-secret-2", &list).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  const grpc::Status basic = WithToken("", [&](grpc::ClientContext* c) {
    c->AddMetadata("authorization", "Basic ZmxlZXQ6eA==");
    return stub->ListModels(c, v1::ListModelsRequest(), &list);
  });
  EXPECT_EQ(basic.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  // Right: localize sees no paths, admin does.
  list.Clear();
  ASSERT_TRUE(ListModels(*stub, "fleet-secret-1", &list).ok());
  ASSERT_EQ(list.models_size(), 1);
  EXPECT_EQ(list.models(0).path(), "");
  list.Clear();
  ASSERT_TRUE(ListModels(*stub, "ops-secret-1", &list).ok());
  EXPECT_EQ(list.models(0).path(), castle.castle_path);
  v1::LocalizeResponse response;
  const auto request = testing::MakeLocalizeRequest(castle.loaded_queries[0], "castle", "token-query");
  EXPECT_EQ(WithToken("", [&](grpc::ClientContext* c) { return stub->Localize(c, request, &response); }).error_code(),
            grpc::StatusCode::UNAUTHENTICATED);
  ASSERT_TRUE(WithToken("fleet-secret-1", [&](grpc::ClientContext* c) { return stub->Localize(c, request, &response); }).ok());
  EXPECT_TRUE(response.success());
  {
    grpc::ClientContext context;
    auto stream = stub->LocalizeStream(&context);
    stream->Write(request);
    stream->WritesDone();
    while (stream->Read(&response)) {
    }
    EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::UNAUTHENTICATED);
  }
  // Health and reflection stay open.
  int serving = 0;
  ASSERT_TRUE(testing::HealthCheck(channel.get(), "castle", &serving).ok());
  EXPECT_EQ(serving, 1);
  std::vector<std::string> services;
  EXPECT_TRUE(testing::ListServicesByReflection(channel.get(), &services).ok());

  // The admin listener wants the admin role.
  EXPECT_EQ(AdminList(*admin, "", &list).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  const grpc::Status wrong_role = AdminList(*admin, "fleet-secret-1", &list);
  EXPECT_EQ(wrong_role.error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_NE(wrong_role.error_message().find("'fleet' has role localize; ModelAdmin.ListModels needs role admin"),
            std::string::npos)
      << wrong_role.error_message();
  EXPECT_TRUE(AdminList(*admin, "ops-secret-1", &list).ok());
  EXPECT_EQ(Load(*admin, "alt", castle.castle_alt_path, "fleet-secret-1").error_code(),
            grpc::StatusCode::PERMISSION_DENIED);

  // The client's --token-file.
  const auto with_token = Client({"models", "--server", server.address(), "--token-file", dir + "/fleet.token"});
  EXPECT_EQ(with_token.exit_code, 0) << with_token.err;
  EXPECT_NE(with_token.out.find("castle"), std::string::npos);
  const auto without = Client({"models", "--server", server.address()});
  EXPECT_EQ(without.exit_code, 1);
  EXPECT_NE(without.err.find("UNAUTHENTICATED"), std::string::npos) << without.err;
  const auto localized = Client({"localize", "--server", server.address(), "--token-file", dir + "/fleet.token",
                                 "--model", "castle", "--features", dataset + "/queries/query_features.db",
                                 "--queries", dataset + "/queries/queries_with_intrinsics.txt", "0002.jpg"});
  EXPECT_EQ(localized.exit_code, 0) << localized.err;
  const auto denied = Client({"load", "--admin", server.admin_address(), "--token-file", dir + "/fleet.token", "alt",
                              castle.castle_alt_path});
  EXPECT_EQ(denied.exit_code, 1);
  EXPECT_NE(denied.err.find("PERMISSION_DENIED"), std::string::npos) << denied.err;
  const auto allowed = Client({"load", "--admin", server.admin_address(), "--token-file", dir + "/ops.token", "alt",
                               castle.castle_alt_path});
  EXPECT_EQ(allowed.exit_code, 0) << allowed.err;

  // The metrics endpoint wants its own token (role metrics or admin); /healthz stays open.
  EXPECT_NE(testing::HttpGet(server.metrics_address(), "/metrics").find("401 Unauthorized"), std::string::npos);
  EXPECT_NE(testing::HttpGet(server.metrics_address(), "/metrics", "Authorization: Bearer fleet-secret-1\r\n")
                .find("403 Forbidden"),
            std::string::npos);
  const std::string scraped =
      testing::HttpGet(server.metrics_address(), "/metrics", "Authorization: Bearer scrape-secret\r\n");
  EXPECT_NE(scraped.find("200 OK"), std::string::npos) << scraped;
  EXPECT_NE(scraped.find("cpfloc_requests_total"), std::string::npos);
  EXPECT_NE(testing::HttpGet(server.metrics_address(), "/healthz").find("200 OK"), std::string::npos);

  // SIGHUP re-reads the tokens: the old token stops working, the new one works.
  WriteFile(tokens, TokenLine("fleet", "localize", "fleet-secret-2") + TokenLine("ops", "admin", "ops-secret-1"));
  kill(server.pid(), SIGHUP);
  grpc::Status old_token;
  for (int i = 0; i < 500; ++i) {
    old_token = ListModels(*stub, "fleet-secret-1", &list);
    if (old_token.error_code() == grpc::StatusCode::UNAUTHENTICATED) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_EQ(old_token.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_TRUE(ListModels(*stub, "fleet-secret-2", &list).ok());
  // A broken tokens file on SIGHUP keeps the tokens in force.
  WriteFile(tokens, "fleet localize not-a-hash\n");
  kill(server.pid(), SIGHUP);
  for (int i = 0; i < 500 && server.Log().find("keeping the previous tokens") == std::string::npos; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_NE(server.Log().find("keeping the previous tokens"), std::string::npos);
  EXPECT_TRUE(ListModels(*stub, "fleet-secret-2", &list).ok());
  // The log names the refused calls but never a token.
  EXPECT_NE(server.Log().find("auth: Localization.ListModels from"), std::string::npos);
  EXPECT_EQ(server.Log().find("fleet-secret"), std::string::npos);
  stub.reset();
  admin.reset();
  channel.reset();
  EXPECT_EQ(server.Stop(SIGTERM), 0) << server.Log();
  fs::remove_all(dir);
}

// A copy of the castle model with its header patched (and its CRC resealed) by `patch`.
void WritePatchedModel(const std::string& from, const std::string& to,
                       const std::function<void(model_format::FileHeader*)>& patch) {
  fs::copy_file(from, to, fs::copy_options::overwrite_existing);
  std::fstream file(to, std::ios::binary | std::ios::in | std::ios::out);
  model_format::FileHeader header;
  file.read(reinterpret_cast<char*>(&header), sizeof(header));
  patch(&header);
  header.header_crc = Crc32c(&header, model_format::kHeaderCrcCoverage);
  file.seekp(0);
  file.write(reinterpret_cast<const char*>(&header), sizeof(header));
}

TEST(ServerSecurity, AdminPathsStayInsideTheRoots) {
  CPFLOC_CASTLE(castle);
  const std::string dir = testing::MakeTempDir("cpfloc-security-paths");
  const std::string root = fs::canonical(Subdir(dir, "models")).string();
  const std::string outside = fs::canonical(Subdir(dir, "elsewhere")).string();
  fs::copy_file(castle.castle_path, root + "/castle.cpfm");
  fs::copy_file(castle.castle_alt_path, outside + "/alt.cpfm");
  fs::create_symlink(outside + "/alt.cpfm", root + "/escape.cpfm");
  ASSERT_EQ(::mkfifo((root + "/fifo.cpfm").c_str(), 0600), 0);
  fs::create_directories(root + "/folder.cpfm");
  { std::ofstream(root + "/huge.cpfm"); }
  fs::resize_file(root + "/huge.cpfm", uint64_t{64} << 30);  // sparse: nothing written
  // A header that claims 10 GiB, backed by a sparse tail; a header with an unknown flag.
  WritePatchedModel(castle.castle_path, root + "/liar.cpfm",
                    [](model_format::FileHeader* h) { h->file_size = uint64_t{10} << 30; });
  fs::resize_file(root + "/liar.cpfm", uint64_t{10} << 30);
  WritePatchedModel(castle.castle_path, root + "/flags.cpfm", [](model_format::FileHeader* h) { h->flags = 1; });

  ServerProcess server;
  ASSERT_TRUE(server.Start(CPFLOC_SERVER_BINARY,
                           {"--model", "castle=" + root + "/castle.cpfm", "--model", "broken=" + root + "/folder.cpfm",
                            "--admin-listen", "unix:" + dir + "/admin.sock", "--admin-allowed-root", root,
                            "--admin-allowed-root", "/dev"},
                           Subdir(dir, "server")))
      << server.error();
  auto admin = v1::ModelAdmin::NewStub(testing::Connect(server.admin_address()));
  struct Case {
    std::string path;
    grpc::StatusCode code;
    std::string expected;
  };
  const std::string denied = "is not inside the folders open to ModelAdmin";
  const std::vector<Case> cases = {
      {"/etc/hostname", grpc::StatusCode::PERMISSION_DENIED, denied},
      {"/etc/cpfloc-no-such-file", grpc::StatusCode::PERMISSION_DENIED, denied},
      {"/etc/shadow", grpc::StatusCode::PERMISSION_DENIED, denied},
      {outside + "/alt.cpfm", grpc::StatusCode::PERMISSION_DENIED, denied},
      {root + "/escape.cpfm", grpc::StatusCode::PERMISSION_DENIED, denied},
      {root + "/../elsewhere/alt.cpfm", grpc::StatusCode::PERMISSION_DENIED, denied},
      {root + "/fifo.cpfm", grpc::StatusCode::FAILED_PRECONDITION, "'fifo.cpfm' is a FIFO, not a regular file"},
      {root + "/folder.cpfm", grpc::StatusCode::FAILED_PRECONDITION, "'folder.cpfm' is a directory"},
      {"/dev/zero", grpc::StatusCode::FAILED_PRECONDITION, "'zero' is a character device"},
      {root + "/huge.cpfm", grpc::StatusCode::RESOURCE_EXHAUSTED, "limits.max_mapped_bytes"},
      {root + "/liar.cpfm", grpc::StatusCode::DATA_LOSS, "belong to no section"},
      {root + "/flags.cpfm", grpc::StatusCode::DATA_LOSS, "flags are 0x00000001"},
      {root + "/missing.cpfm", grpc::StatusCode::NOT_FOUND, "no model file"},
      {"castle.cpfm", grpc::StatusCode::INVALID_ARGUMENT, "must be absolute"},
  };
  std::string outside_message;
  for (const Case& c : cases) {
    v1::LoadModelRequest request;
    request.set_name("probe");
    request.set_path(c.path);
    v1::ModelStatus status;
    // One second: a FIFO must not block the admin thread (the bound).
    const grpc::Status answer = WithToken(
        "", [&](grpc::ClientContext* ctx) { return admin->LoadModel(ctx, request, &status); }, std::chrono::seconds(1));
    EXPECT_EQ(answer.error_code(), c.code) << c.path << ": " << answer.error_message();
    EXPECT_NE(answer.error_message().find(c.expected), std::string::npos) << c.path << ": " << answer.error_message();
    if (c.code == grpc::StatusCode::PERMISSION_DENIED) {
      // The same words for a file that exists, one that does not, and a symlink's target.
      std::string message = answer.error_message();
      message.erase(message.find(c.path), c.path.size());
      if (outside_message.empty()) outside_message = message;
      EXPECT_EQ(message, outside_message) << c.path;
    } else if (c.code != grpc::StatusCode::INVALID_ARGUMENT && c.code != grpc::StatusCode::NOT_FOUND) {
      EXPECT_EQ(answer.error_message().find(root), std::string::npos) << "a host path: " << answer.error_message();
    }
  }
  // Failed ModelAdmin loads leave nothing behind: castle and the config's broken model only.
  v1::ListModelsResponse list;
  ASSERT_TRUE(AdminList(*admin, "", &list).ok());
  ASSERT_EQ(list.models_size(), 2);
  EXPECT_EQ(list.models(0).name(), "broken");
  EXPECT_EQ(list.models(0).path(), root + "/folder.cpfm");  // admins see paths

  // Clients see no host path: not in the list, not in the failed model's error.
  auto stub = v1::Localization::NewStub(testing::Connect(server.address()));
  list.Clear();
  ASSERT_TRUE(ListModels(*stub, "", &list).ok());
  for (const auto& m : list.models()) {
    EXPECT_EQ(m.path(), "") << m.name();
    EXPECT_EQ(m.error().find(dir), std::string::npos) << m.error();
  }
  v1::LocalizeResponse response;
  const grpc::Status failed = WithToken("", [&](grpc::ClientContext* c) {
    return stub->Localize(c, testing::MakeLocalizeRequest(castle.loaded_queries[0], "broken", "b"), &response);
  });
  EXPECT_EQ(failed.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_NE(failed.error_message().find("'folder.cpfm' is a directory"), std::string::npos) << failed.error_message();
  EXPECT_EQ(failed.error_message().find(dir), std::string::npos) << failed.error_message();
  // The admin thread was never blocked: SIGTERM stops the server at once.
  admin.reset();
  stub.reset();
  EXPECT_EQ(server.Stop(SIGTERM), 0) << server.Log();
  fs::remove_all(dir);
}

TEST(ServerSecurity, ModelLimitsAndClientStrings) {
  CPFLOC_CASTLE(castle);
  const std::string dir = testing::MakeTempDir("cpfloc-security-limits");
  const uint64_t castle_bytes = fs::file_size(castle.castle_path);
  ServerProcess server;
  ASSERT_TRUE(server.Start(CPFLOC_SERVER_BINARY,
                           {"--model", "castle=" + castle.castle_path, "--admin-listen", "unix:" + dir + "/admin.sock",
                            "--admin-allowed-root", castle.directory, "--max-models", "2", "--max-mapped-bytes",
                            std::to_string(castle_bytes * 5 / 2)},
                           Subdir(dir, "server")))
      << server.error();
  auto admin = v1::ModelAdmin::NewStub(testing::Connect(server.admin_address()));
  ASSERT_TRUE(Load(*admin, "copy", castle.castle_path).ok());
  const grpc::Status third = Load(*admin, "third", castle.castle_path);
  EXPECT_EQ(third.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(third.error_message().find("the limit (limits.max_models) is 2"), std::string::npos) << third.error_message();
  // A reload maps both versions: three castles exceed max_mapped_bytes; the old one keeps serving.
  v1::ReloadModelRequest reload;
  reload.set_name("copy");
  v1::ModelStatus reloaded;
  const grpc::Status too_big =
      WithToken("", [&](grpc::ClientContext* c) { return admin->ReloadModel(c, reload, &reloaded); });
  EXPECT_EQ(too_big.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(too_big.error_message().find("exceeds the limit (limits.max_mapped_bytes)"), std::string::npos)
      << too_big.error_message();

  // Names, versions and request ids: length and characters checked, echoes cut and escaped.
  const std::string megabyte(1 << 20, 'v');
  struct Case {
    std::string name, version, expected;
  };
  const std::vector<Case> cases = {
      {std::string(200, 'n'), "", "(200 bytes) must be 1-128 characters of [A-Za-z0-9_.-]"},
      {"bad\nname\x1b[31m", "", "name 'bad\\nname\\x1b[31m' (13 bytes)"},
      {"fine", megabyte, "version '" + std::string(128, 'v') + " ... (1048576 bytes)' (1048576 bytes)"},
      {"fine", "2024 05", "version '2024 05'"},
  };
  for (const Case& c : cases) {
    const grpc::Status refused = Load(*admin, c.name, castle.castle_path, "", std::chrono::seconds(20), c.version);
    EXPECT_EQ(refused.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << c.expected;
    EXPECT_NE(refused.error_message().find(c.expected), std::string::npos) << refused.error_message().substr(0, 400);
    EXPECT_LT(refused.error_message().size(), 400u);
  }
  auto stub = v1::Localization::NewStub(testing::Connect(server.address()));
  auto request = testing::MakeLocalizeRequest(castle.loaded_queries[0], "castle", "id with spaces");
  v1::LocalizeResponse response;
  auto localize = [&] { return WithToken("", [&](grpc::ClientContext* c) { return stub->Localize(c, request, &response); }); };
  grpc::Status status = localize();
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("request_id 'id with spaces'"), std::string::npos) << status.error_message();
  request.set_request_id(megabyte);
  status = localize();
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_LT(status.error_message().size(), 400u);
  request.set_request_id("ok-id");
  request.set_model("\x1b]0;owned\x07");
  status = localize();
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("model '\\x1b]0;owned\\x07'"), std::string::npos) << status.error_message();
  request.set_model("castle");
  request.set_model_version(megabyte);
  EXPECT_EQ(localize().error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  request.set_model_version("");
  // Strings checked later, against lists of names, are echoed cut and escaped too.
  request.mutable_intrinsics()->set_model(megabyte + "\n");
  status = localize();
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("intrinsics.model is '" + std::string(128, 'v') + " ... (1048577 bytes)'"),
            std::string::npos)
      << status.error_message().substr(0, 400);
  EXPECT_LT(status.error_message().size(), 400u);
  request.mutable_intrinsics()->set_model("SIMPLE_RADIAL");
  request.mutable_overrides()->mutable_focal_mode()->set_value("\x1b[2Jguess");
  status = localize();
  EXPECT_NE(status.error_message().find("overrides.focal_mode is '\\x1b[2Jguess'"), std::string::npos)
      << status.error_message();
  request.clear_overrides();
  ASSERT_TRUE(localize().ok());
  EXPECT_EQ(response.request_id(), "ok-id");
  admin.reset();
  stub.reset();
  EXPECT_EQ(server.Stop(SIGTERM), 0) << server.Log();
  fs::remove_all(dir);
}

TEST(ServerSecurity, LogLinesEscapeClientAndFolderStrings) {
  CPFLOC_CASTLE(castle);
  const std::string dir = testing::MakeTempDir("cpfloc-security-logs");
  const std::string repository = Subdir(dir, "repository");
  fs::create_directories(repository + "/castle/1");
  fs::copy_file(castle.castle_path, repository + "/castle/1/model.cpfm");
  fs::create_directories(repository + "/evil\n[fake] forged\x1b[31m/1");
  fs::copy_file(castle.castle_path, repository + "/evil\n[fake] forged\x1b[31m/1/model.cpfm");
  fs::create_directories(repository + "/castle/2\nforged");
  fs::copy_file(castle.castle_path, repository + "/castle/2\nforged/model.cpfm");
  ServerProcess server;
  ASSERT_TRUE(server.Start(CPFLOC_SERVER_BINARY,
                           {"--model-repository", repository, "--admin-listen", "unix:" + dir + "/admin.sock"},
                           Subdir(dir, "server")))
      << server.error();
  auto stub = v1::Localization::NewStub(testing::Connect(server.address()));
  auto request = testing::MakeLocalizeRequest(castle.loaded_queries[0], "castle", "id\n[fake] forged\x1b[2J");
  v1::LocalizeResponse response;
  EXPECT_EQ(WithToken("", [&](grpc::ClientContext* c) { return stub->Localize(c, request, &response); }).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  request.set_request_id("fine");
  request.set_model("castle\n[fake] forged");
  EXPECT_EQ(WithToken("", [&](grpc::ClientContext* c) { return stub->Localize(c, request, &response); }).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  auto admin = v1::ModelAdmin::NewStub(testing::Connect(server.admin_address()));
  EXPECT_EQ(Load(*admin, "x", repository + "/castle/1/model\n[fake] forged").error_code(), grpc::StatusCode::NOT_FOUND);
  stub.reset();
  admin.reset();
  EXPECT_EQ(server.Stop(SIGTERM), 0);
  const std::string log = server.Log();
  EXPECT_EQ(log.find('\x1b'), std::string::npos) << "a raw escape byte reached the log";
  std::istringstream lines(log);
  for (std::string line; std::getline(lines, line);) {
    EXPECT_NE(line.rfind("[fake]", 0), 0u) << "a forged line: " << line;
    EXPECT_NE(line.rfind("forged", 0), 0u) << "a forged line: " << line;
  }
  // The strings are there, escaped.
  EXPECT_NE(log.find("evil\\n[fake] forged\\x1b[31m"), std::string::npos) << log;
  EXPECT_NE(log.find("castle/2\\nforged: not a valid version label"), std::string::npos) << log;
  EXPECT_NE(log.find("id=id\\n[fake] forged\\x1b[2J"), std::string::npos) << log;
  EXPECT_NE(log.find("model=castle\\n[fake] forged"), std::string::npos) << log;
  fs::remove_all(dir);
}

TEST(ServerSecurity, OneClientCannotFillTheQueue) {
  CPFLOC_CASTLE(castle);
  const std::string dir = testing::MakeTempDir("cpfloc-security-fairness");
  WriteFile(dir + "/tokens", TokenLine("greedy", "localize", "greedy-secret") + TokenLine("modest", "localize", "modest-secret"));
  ServerProcess server;
  ASSERT_TRUE(server.Start(CPFLOC_SERVER_BINARY,
                           {"--model", "castle=" + castle.castle_path, "--auth-tokens", dir + "/tokens", "--workers",
                            "1", "--queue-limit", "32", "--max-in-flight-per-client", "1"},
                           Subdir(dir, "server")))
      << server.error();
  auto stub = v1::Localization::NewStub(testing::Connect(server.address()));
  const auto request = testing::MakeLocalizeRequest(castle.loaded_queries[0], "castle", "f");
  size_t greedy_refused = 0, greedy_ok = 0, modest_ok = 0, modest_failed = 0;
  // Bounded: the first burst refuses with near certainty (8 requests arrive while one runs).
  for (int round = 0; round < 5 && greedy_refused == 0; ++round) {
    constexpr int kBurst = 8;
    std::vector<grpc::ClientContext> contexts(kBurst);
    std::vector<v1::LocalizeResponse> responses(kBurst);
    std::vector<grpc::Status> statuses(kBurst);
    std::mutex mutex;
    std::condition_variable done;
    int remaining = kBurst;
    for (int i = 0; i < kBurst; ++i) {
      contexts[i].set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
      contexts[i].AddMetadata("authorization", "Bearer greedy-secret");
      stub->async()->Localize(&contexts[i], &request, &responses[i], [&, i](grpc::Status s) {
        std::lock_guard lock(mutex);
        statuses[i] = s;
        if (--remaining == 0) done.notify_all();
      });
    }
    // Meanwhile the other client, one request at a time, is never refused.
    for (int i = 0; i < 3; ++i) {
      v1::LocalizeResponse response;
      const grpc::Status s =
          WithToken("modest-secret", [&](grpc::ClientContext* c) { return stub->Localize(c, request, &response); });
      (s.ok() ? modest_ok : modest_failed) += 1;
      EXPECT_TRUE(s.ok()) << s.error_message();
    }
    std::unique_lock lock(mutex);
    done.wait_for(lock, std::chrono::seconds(60), [&] { return remaining == 0; });
    for (const grpc::Status& s : statuses) {
      if (s.ok()) {
        ++greedy_ok;
      } else {
        EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << s.error_message();
        EXPECT_NE(s.error_message().find("client 'greedy' has 1 requests in flight; the limit per client "
                                         "(auth.max_in_flight_per_client) is 1"),
                  std::string::npos)
            << s.error_message();
        ++greedy_refused;
      }
    }
  }
  EXPECT_GT(greedy_refused, 0u);
  EXPECT_GT(greedy_ok, 0u);
  EXPECT_GT(modest_ok, 0u);
  EXPECT_EQ(modest_failed, 0u);
  stub.reset();
  EXPECT_EQ(server.Stop(SIGTERM), 0) << server.Log();
  fs::remove_all(dir);
}

}  // namespace
}  // namespace cpfloc::server
