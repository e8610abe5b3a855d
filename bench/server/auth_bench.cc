// The request-path cost of authentication (docs/BENCHMARKS.md, "Server security"): finding a
// bearer token in a tokens file of N entries (SHA-256 of the token, then a constant-time
// comparison with every stored hash), escaping a client string for a message, and taking and
// releasing a per-client in-flight slot. A castle Localize takes ~8 ms; these are per call.
#include <benchmark/benchmark.h>

#include <string>

#include "server/access_tokens.h"
#include "server/client_in_flight_limiter.h"
#include "util/untrusted_text.h"

namespace cpfloc::server {
namespace {

std::string HexOf(const Sha256Digest& digest) {
  static constexpr char kHex[] = "0123456789abcdef";
  std::string hex;
  for (uint8_t byte : digest) {
    hex.push_back(kHex[byte >> 4]);
    hex.push_back(kHex[byte & 0xf]);
  }
  return hex;
}

// A 64-hex-digit token (what `openssl rand -hex 32` makes) among N entries.
void BM_FindToken(benchmark::State& state) {
  const int entries = static_cast<int>(state.range(0));
  std::string text;
  for (int i = 0; i < entries; ++i) {
    text += "client-" + std::to_string(i) + " localize sha256:" + HexOf(Sha256("token-" + std::to_string(i))) + "\n";
  }
  auto tokens = AccessTokens::Parse(text, "bench");
  if (!tokens.ok()) {
    state.SkipWithError(tokens.status().ToString().c_str());
    return;
  }
  const std::string token = "token-" + std::to_string(entries / 2);
  for (auto _ : state) benchmark::DoNotOptimize(tokens->Find(token));
}
BENCHMARK(BM_FindToken)->Arg(1)->Arg(10)->Arg(1000);

void BM_AdmitAndRelease(benchmark::State& state) {
  auto limiter = ClientInFlightLimiter::Create(8);
  for (auto _ : state) {
    auto ticket = limiter->Admit("token:client-7", "client-7");
    benchmark::DoNotOptimize(ticket);
  }
}
BENCHMARK(BM_AdmitAndRelease);

void BM_EchoUntrusted(benchmark::State& state) {
  const std::string request_id = "vehicle-42/frame-000123\n\x1b[2J";
  for (auto _ : state) benchmark::DoNotOptimize(EchoUntrusted(request_id));
}
BENCHMARK(BM_EchoUntrusted);

}  // namespace
}  // namespace cpfloc::server

BENCHMARK_MAIN();
