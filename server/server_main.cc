// cpfloc-server: `--config FILE` or flags (`--listen`, `--model NAME=PATH`, ...). SIGTERM /
// SIGINT drain and exit 0; SIGHUP re-reads the config (or re-checks the --model files) and
// loads / unloads / reloads models. CLI11 is included here only.
#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <pthread.h>

#include "server/descriptor_limit.h"
#include "server/heap_trimmer.h"
#include "server/localization_server.h"
#include "util/allocator.h"
#include "util/escaping_log_formatter.h"

namespace {

using cpfloc::Status;
using cpfloc::server::ServerConfig;

int Fail(const Status& status) {
  spdlog::error("cpfloc-server: {}", status.ToString());
  return 1;
}

// Written whole then renamed, so that a reader polling for the file never sees half of it.
// Line 1 gRPC, line 2 metrics, line 3 admin (empty when off).
Status WritePortFile(const std::string& path, const std::string& grpc_address,
                     const std::string& metrics_address, const std::string& admin_address) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp);
    out << grpc_address << "\n" << metrics_address << "\n" << admin_address << "\n";
    if (!out.flush()) return cpfloc::FailedPreconditionError("cannot write --port-file '" + path + "'");
  }
  std::error_code error;
  std::filesystem::rename(tmp, path, error);
  if (error) return cpfloc::FailedPreconditionError("cannot write --port-file '" + path + "': " + error.message());
  return Status::Ok();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cpfloc-server: gRPC localization daemon hosting many compact models"};
  std::string config_path, listen, metrics_listen, port_file, preset, repository;
  std::vector<std::string> model_flags;
  uint32_t workers = 0, queue_limit = 0, max_features = 0, retain_mb = 0;
  double grace_seconds = -1, heap_trim_seconds = -1;
  bool no_verify = false;
  cpfloc::server::TlsSettings tls;
  cpfloc::server::AdminSettings admin;
  std::string tokens_file, metrics_token_file;
  uint32_t max_in_flight = 0, max_models = 0, max_failed = 0;
  uint64_t max_mapped_bytes = 0;
  bool no_reflection = false;
  app.add_option("--config", config_path, "YAML configuration (see configs/server.yaml)");
  app.add_option("--listen", listen, "gRPC address HOST:PORT (port 0: pick a free one)");
  app.add_option("--model", model_flags, "NAME=PATH of a model file to serve (repeatable)");
  app.add_option("--model-repository", repository, "Serve the latest version of every <DIR>/<name>/<version>/model.cpfm");
  app.add_option("--workers", workers, "Pipeline worker threads");
  app.add_option("--queue-limit", queue_limit, "Requests queued beyond the workers before RESOURCE_EXHAUSTED");
  app.add_option("--max-features", max_features, "Keypoints allowed per request");
  app.add_option("--metrics-listen", metrics_listen, "Prometheus /metrics HOST:PORT (port 0: free)");
  app.add_option("--port-file", port_file, "Write the bound gRPC (line 1), metrics (line 2) and admin (line 3) addresses here");
  app.add_option("--preset", preset, "Localizer preset: dubrovnik, aachen, sf0, robotcar");
  app.add_option("--shutdown-grace", grace_seconds, "Seconds to drain requests on SIGTERM");
  app.add_option("--tls-cert", tls.cert_file, "PEM certificate chain: serve gRPC over TLS (with --tls-key)");
  app.add_option("--tls-key", tls.key_file, "PEM private key of --tls-cert");
  app.add_option("--tls-client-ca", tls.client_ca_file, "PEM roots: require client certificates signed by them (mutual TLS)");
  app.add_option("--retain-freed-memory-mb", retain_mb, "Freed memory kept for reuse (0: the C library's default)");
  app.add_option("--heap-trim-interval-seconds", heap_trim_seconds,
                 "Return the heap's freed memory to the kernel this often (0: never; default 10)");
  app.add_flag("--no-verify-checksums", no_verify, "Skip the CRC-32C pass when opening models");
  // Security (docs/SECURITY.md).
  app.add_option("--admin-listen", admin.listen,
                 "Serve ModelAdmin here only: unix:/PATH (mode 0600) or HOST:PORT; absent: not served");
  app.add_option("--admin-allowed-root", admin.allowed_roots,
                 "Folder LoadModel / ReloadModel paths must resolve inside (repeatable; default: the repository)");
  app.add_option("--admin-tls-cert", admin.tls.cert_file, "PEM certificate chain of the admin listener");
  app.add_option("--admin-tls-key", admin.tls.key_file, "PEM private key of --admin-tls-cert");
  app.add_option("--admin-tls-client-ca", admin.tls.client_ca_file, "PEM roots: admin clients need certificates signed by them");
  app.add_option("--auth-tokens", tokens_file, "Tokens file (NAME ROLE sha256:HEX lines): every call needs a Bearer token");
  app.add_option("--max-in-flight-per-client", max_in_flight, "Localization requests one client may have accepted at once (0: no limit)");
  app.add_option("--metrics-token-file", metrics_token_file, "Tokens file whose metrics / admin tokens may scrape /metrics");
  app.add_flag("--no-reflection", no_reflection, "Do not serve gRPC server reflection");
  app.add_option("--max-models", max_models, "Models hosted at once");
  app.add_option("--max-mapped-bytes", max_mapped_bytes, "Bytes of model files mapped at once");
  app.add_option("--max-failed-models", max_failed, "Failed config models listed at most");
  CLI11_PARSE(app, argc, argv);
  // No client string (request id, model name, folder name) can forge a log line.
  cpfloc::EscapeControlCharactersInLogs();

  // Flags override the file; without a file they are the whole configuration.
  auto make_config = [&]() -> cpfloc::StatusOr<ServerConfig> {
    ServerConfig config;
    if (!config_path.empty()) {
      CPFLOC_ASSIGN_OR_RETURN(config, cpfloc::server::LoadServerConfig(config_path));
    }
    if (!listen.empty()) config.listen_address = listen;
    if (!metrics_listen.empty()) config.metrics_listen_address = metrics_listen;
    if (!repository.empty()) config.model_repository = repository;
    // An explicit flag always counts, so that `--workers 0` is refused rather than ignored.
    if (app.count("--workers") > 0) config.workers = workers;
    if (app.count("--queue-limit") > 0) config.queue_limit = queue_limit;
    if (app.count("--max-features") > 0) config.max_features_per_request = max_features;
    if (app.count("--retain-freed-memory-mb") > 0) config.retain_freed_memory_mb = retain_mb;
    if (app.count("--heap-trim-interval-seconds") > 0) config.heap_trim_interval_seconds = heap_trim_seconds;
    if (!preset.empty()) config.localizer_preset = preset;
    if (grace_seconds >= 0) config.shutdown_grace_seconds = grace_seconds;
    if (no_verify) config.verify_checksums = false;
    if (!tls.cert_file.empty()) config.tls.cert_file = tls.cert_file;
    if (!tls.key_file.empty()) config.tls.key_file = tls.key_file;
    if (!tls.client_ca_file.empty()) config.tls.client_ca_file = tls.client_ca_file;
    if (!admin.listen.empty()) config.admin.listen = admin.listen;
    if (!admin.allowed_roots.empty()) config.admin.allowed_roots = admin.allowed_roots;
    if (!admin.tls.cert_file.empty()) config.admin.tls.cert_file = admin.tls.cert_file;
    if (!admin.tls.key_file.empty()) config.admin.tls.key_file = admin.tls.key_file;
    if (!admin.tls.client_ca_file.empty()) config.admin.tls.client_ca_file = admin.tls.client_ca_file;
    if (!tokens_file.empty()) config.auth.tokens_file = tokens_file;
    if (!metrics_token_file.empty()) config.metrics_token_file = metrics_token_file;
    if (app.count("--max-in-flight-per-client") > 0) config.auth.max_in_flight_per_client = max_in_flight;
    if (app.count("--max-models") > 0) config.max_models = max_models;
    if (app.count("--max-mapped-bytes") > 0) config.max_mapped_bytes = max_mapped_bytes;
    if (app.count("--max-failed-models") > 0) config.max_failed_models = max_failed;
    if (no_reflection) config.reflection = false;
    for (const std::string& flag : model_flags) {
      CPFLOC_ASSIGN_OR_RETURN(auto spec, cpfloc::server::ParseModelFlag(flag));
      config.models.push_back(spec);
    }
    CPFLOC_RETURN_IF_ERROR(config.Validate());
    return config;
  };
  auto config = make_config();
  if (!config.ok()) return Fail(config.status());

  // Signals are taken synchronously by this thread; every thread started from here on
  // (gRPC's, the workers) inherits the mask.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGHUP);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  std::signal(SIGPIPE, SIG_IGN);
  // One descriptor per connection: take all the process may have (the listener caps the
  // connections below it).
  const size_t file_limit = cpfloc::server::RaiseOpenFileLimit();
  spdlog::debug("open-file limit {}", file_limit);

  if (const Status retained = cpfloc::RetainFreedMemory(size_t{config->retain_freed_memory_mb} << 20);
      !retained.ok()) {
    return Fail(retained.WithContext("retain_freed_memory_mb"));
  }
  // Before any thread starts: arenas made earlier would stay (and keep their own free memory).
  if (config->heap_trim_interval_seconds > 0) {
    if (const Status arenas = cpfloc::LimitHeapArenas(cpfloc::server::HeapArenasForWorkers(config->workers));
        !arenas.ok()) {
      return Fail(arenas.WithContext("heap_trim_interval_seconds"));
    }
  }
  auto server = cpfloc::server::LocalizationServer::Start(*config);
  if (!server.ok()) return Fail(server.status());
  if (!port_file.empty()) {
    const Status written = WritePortFile(port_file, (*server)->address(), (*server)->metrics_address(),
                                         (*server)->admin_address());
    if (!written.ok()) {
      (*server)->Shutdown(std::chrono::milliseconds(0));
      return Fail(written);
    }
  }

  // Exit code 3: the gRPC listener stopped accepting; the supervisor should restart the process.
  constexpr int kListenerStalledExitCode = 3;
  int exit_code = 0;
  for (;;) {
    const timespec poll_interval{0, 250'000'000};
    const int signal = sigtimedwait(&signals, nullptr, &poll_interval);
    if (signal < 0) {
      if ((*server)->listener_stalled()) {
        spdlog::error("the gRPC listener no longer accepts connections: stopping (exit code {}) so that "
                      "the supervisor restarts the server", kListenerStalledExitCode);
        exit_code = kListenerStalledExitCode;
        break;
      }
      continue;
    }
    if (signal == SIGHUP) {
      spdlog::info("SIGHUP: re-reading the configuration");
      auto reloaded = make_config();
      if (!reloaded.ok()) {
        spdlog::error("SIGHUP: keeping the current models: {}", reloaded.status().ToString());
        continue;
      }
      const Status applied = (*server)->ApplyConfig(*reloaded);
      (void)applied;  // logged by ApplyConfig
      continue;
    }
    spdlog::info("{}: stopping", signal == SIGTERM ? "SIGTERM" : "SIGINT");
    break;
  }
  const auto grace = std::chrono::milliseconds(
      static_cast<int64_t>(config->shutdown_grace_seconds * 1000.0));
  (*server)->Shutdown(grace);
  return exit_code;
}
