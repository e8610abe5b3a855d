// The tokens file, roles and the per-client in-flight cap (the end-to-end cases with a real
// server are in security_test.cc).
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>

#include "server/access_control.h"
#include "server/access_tokens.h"
#include "server/client_in_flight_limiter.h"
#include "test_support/datasets.h"

namespace cpfloc::server {
namespace {

std::string HashLine(const std::string& name, const std::string& role, const std::string& token) {
  static constexpr char kHex[] = "0123456789abcdef";
  std::string hex;
  for (uint8_t byte : Sha256(token)) {
    hex.push_back(kHex[byte >> 4]);
    hex.push_back(kHex[byte & 0xf]);
  }
  return name + " " + role + " sha256:" + hex + "\n";
}

TEST(AccessTokens, Sha256OfAKnownString) {
  // printf %s abc | sha256sum
  const Sha256Digest digest = Sha256("abc");
  EXPECT_EQ(digest[0], 0xba);
  EXPECT_EQ(digest[1], 0x78);
  EXPECT_EQ(digest[31], 0xad);
}

TEST(AccessTokens, FindsTheTokenByItsHashAndChecksEveryLine) {
  auto tokens = AccessTokens::Parse("# fleet\n\n" + HashLine("fleet-7", "localize", "t-fleet") +
                                        HashLine("ops", "admin", "t-ops") + "   # trailing comment\n",
                                    "tokens");
  ASSERT_TRUE(tokens.ok()) << tokens.status().ToString();
  EXPECT_EQ(tokens->size(), 2u);
  const AccessToken* fleet = tokens->Find("t-fleet");
  ASSERT_NE(fleet, nullptr);
  EXPECT_EQ(fleet->name, "fleet-7");
  EXPECT_EQ(fleet->role, Role::kLocalize);
  ASSERT_NE(tokens->Find("t-ops"), nullptr);
  EXPECT_EQ(tokens->Find("t-ops")->role, Role::kAdmin);
  EXPECT_EQ(tokens->Find("t-fleet "), nullptr);
  EXPECT_EQ(tokens->Find(""), nullptr);

  struct Case {
    std::string text, expected;
  };
  const std::vector<Case> bad = {
      {"fleet localize\n", "line 1: expected 'NAME ROLE sha256:HEX'"},
      {HashLine("a", "root", "x"), "line 1: role is 'root'; expected localize, admin or metrics"},
      {"a localize sha256:abcd\n", "line 1: the hash must be 'sha256:' and 64 hex digits"},
      {"a localize md5:" + std::string(64, 'a') + "\n", "the hash must be 'sha256:'"},
      {HashLine("a", "localize", "x") + HashLine("a", "admin", "y"), "line 2: name 'a' is given twice"},
      {HashLine("a", "localize", "x") + HashLine("b", "admin", "x"), "line 2: the same token hash"},
      {HashLine("bad name!", "localize", "x").substr(4), "line 1"},
      {HashLine("a", "localize", "x").substr(0, 80) + " extra\n", "line 1"},
  };
  for (const Case& c : bad) {
    auto parsed = AccessTokens::Parse(c.text, "tokens");
    ASSERT_FALSE(parsed.ok()) << c.text;
    EXPECT_EQ(parsed.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(parsed.status().message().find(c.expected), std::string::npos)
        << parsed.status().message();
  }
}

TEST(AccessTokens, RolesAndFilePermissions) {
  EXPECT_TRUE(RoleAllows(Role::kAdmin, Role::kLocalize));
  EXPECT_TRUE(RoleAllows(Role::kLocalize, Role::kLocalize));
  EXPECT_FALSE(RoleAllows(Role::kLocalize, Role::kAdmin));
  EXPECT_FALSE(RoleAllows(Role::kMetrics, Role::kLocalize));
  EXPECT_FALSE(RoleAllows(Role::kAdmin, Role::kMetrics));

  const std::string dir = testing::MakeTempDir("cpfloc-tokens");
  const std::string path = dir + "/tokens";
  std::ofstream(path) << HashLine("ops", "admin", "secret");
  ASSERT_EQ(::chmod(path.c_str(), 0600), 0);
  auto loaded = AccessTokens::Load("auth.tokens_file", path);
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  EXPECT_NE(loaded->Find("secret"), nullptr);
  ASSERT_EQ(::chmod(path.c_str(), 0666), 0);
  const Status writable = AccessTokens::Load("auth.tokens_file", path).status();
  EXPECT_EQ(writable.code(), StatusCode::kPermissionDenied);
  EXPECT_NE(writable.message().find("may be written by any user"), std::string::npos) << writable.message();
  EXPECT_EQ(AccessTokens::Load("auth.tokens_file", dir + "/none").status().code(), StatusCode::kNotFound);
  std::filesystem::remove_all(dir);
}

TEST(AccessControl, BearerTokensAndPeers) {
  EXPECT_EQ(BearerToken("Bearer abc"), "abc");
  EXPECT_EQ(BearerToken("bearer   abc  "), "abc");
  EXPECT_EQ(BearerToken(" BEARER x"), "x");
  EXPECT_EQ(BearerToken("Basic abc"), "");
  EXPECT_EQ(BearerToken("Bearer"), "");
  EXPECT_EQ(BearerToken("Bearer "), "");
  EXPECT_EQ(PeerWithoutPort("ipv4:10.0.0.7:43121"), "ipv4:10.0.0.7");
  EXPECT_EQ(PeerWithoutPort("ipv6:[::1]:5000"), "ipv6:[::1]");
  EXPECT_EQ(PeerWithoutPort("unix:/run/cpfloc/admin.sock"), "unix:/run/cpfloc/admin.sock");
}

TEST(AccessControl, MetricsScrapesNeedAMetricsOrAdminToken) {
  const std::string dir = testing::MakeTempDir("cpfloc-metrics-tokens");
  ServerConfig config;
  auto open = AccessControl::Create(config);
  ASSERT_TRUE(open.ok());
  EXPECT_EQ((*open)->AuthorizeScrape(""), 200);
  EXPECT_FALSE((*open)->enabled());
  config.metrics_token_file = dir + "/metrics";
  std::ofstream(config.metrics_token_file) << HashLine("prometheus", "metrics", "m") + HashLine("ops", "admin", "a") +
                                                  HashLine("fleet", "localize", "l");
  auto guarded = AccessControl::Create(config);
  ASSERT_TRUE(guarded.ok()) << guarded.status().ToString();
  EXPECT_EQ((*guarded)->AuthorizeScrape(""), 401);
  EXPECT_EQ((*guarded)->AuthorizeScrape("Bearer wrong"), 401);
  EXPECT_EQ((*guarded)->AuthorizeScrape(" Bearer m"), 200);
  EXPECT_EQ((*guarded)->AuthorizeScrape("Bearer a"), 200);
  EXPECT_EQ((*guarded)->AuthorizeScrape("Bearer l"), 403);
  // A reload that fails keeps the tokens in force.
  std::ofstream(config.metrics_token_file) << "garbage\n";
  EXPECT_FALSE((*guarded)->Reload(config).ok());
  EXPECT_EQ((*guarded)->AuthorizeScrape("Bearer m"), 200);
  std::filesystem::remove_all(dir);
}

TEST(ClientInFlightLimiter, CapsEachClientAlone) {
  auto limiter = ClientInFlightLimiter::Create(2);
  auto a1 = limiter->Admit("token:a", "a");
  auto a2 = limiter->Admit("token:a", "a");
  ASSERT_TRUE(a1.ok() && a2.ok());
  const auto a3 = limiter->Admit("token:a", "a");
  ASSERT_FALSE(a3.ok());
  EXPECT_EQ(a3.status().code(), StatusCode::kResourceExhausted);
  EXPECT_NE(a3.status().message().find("client 'a' has 2 requests in flight; the limit per client "
                                       "(auth.max_in_flight_per_client) is 2"),
            std::string::npos)
      << a3.status().message();
  EXPECT_TRUE(limiter->Admit("token:b", "b").ok());  // another client is not affected
  EXPECT_EQ(limiter->in_flight("token:a"), 2u);
  a1 = Status(StatusCode::kCancelled, "released");
  EXPECT_EQ(limiter->in_flight("token:a"), 1u);
  EXPECT_TRUE(limiter->Admit("token:a", "a").ok());

  auto unlimited = ClientInFlightLimiter::Create(0);
  std::vector<ClientInFlightLimiter::Ticket> many;
  for (int i = 0; i < 1000; ++i) many.push_back(unlimited->Admit("k", "k").value());
  EXPECT_EQ(unlimited->in_flight("k"), 0u);  // not counted without a limit
}

}  // namespace
}  // namespace cpfloc::server
