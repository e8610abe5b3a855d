// The daemon: loads the configured models, then serves cpfloc.v1.Localization,
// grpc.health.v1.Health (overall "" and one service name per model) and server reflection on
// the public gRPC listener, cpfloc.v1.ModelAdmin only on the admin listener (admin.listen: a
// 0600 Unix socket or its own TCP port and TLS), and Prometheus /metrics on a third. The public
// plaintext port's connections are accepted by ConnectionListener; a watchdog checks that the
// port keeps accepting.
//
//   auto server = LocalizationServer::Start(config);   // binds, loads, serves
//   ... (*server)->ApplyConfig(new_config);            // SIGHUP
//   (*server)->Shutdown(grace);                        // SIGTERM: drain, stop
#pragma once

#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <string>

#include "server/model_manager.h"
#include "server/server_config.h"
#include "server/server_metrics.h"
#include "util/status.h"

namespace grpc {
class Server;
}

namespace cpfloc::server {

class AccessControl;
class ClientInFlightLimiter;
class LocalizationService;
class ModelAdminService;
class MetricsHttpServer;
class WorkerPool;
class ConnectionListener;
class ListenerWatchdog;
class ModelFileWatcher;
class HeapTrimmer;

class LocalizationServer {
 public:
  // Validates the config, loads its models (a model that fails to load is reported and listed
  // as failed; the others are served), binds the listeners and starts serving.
  static StatusOr<std::unique_ptr<LocalizationServer>> Start(const ServerConfig& config);
  ~LocalizationServer();  // Shutdown(0) if still running

  // Bound addresses ("127.0.0.1:43121", "unix:/run/cpfloc/admin.sock"); metrics_address() and
  // admin_address() are empty without those listeners.
  const std::string& address() const { return address_; }
  const std::string& metrics_address() const { return metrics_address_; }
  const std::string& admin_address() const { return admin_address_; }

  ModelManager& models() { return *models_; }
  const ServerMetrics& metrics() const { return metrics_; }
  std::string RenderMetrics() const;

  // SIGHUP: re-reads the tokens files and applies the config's models (load / reload /
  // unload). Listener, worker and limit changes need a restart and are only logged.
  Status ApplyConfig(const ServerConfig& config);

  // Drains: new calls get UNAVAILABLE, idle streams end, the calls in flight finish within
  // `grace` (then are cancelled); returns as soon as they are done. Then stops gRPC, the
  // workers and the metrics listener. Idempotent.
  void Shutdown(std::chrono::milliseconds grace);

  // True once the watchdog found the gRPC listener no longer accepting (readiness then fails;
  // cpfloc-server exits with code 3).
  bool listener_stalled() const { return listener_stalled_.load(); }

  // The probes of the metrics port (and of load balancers): "" when healthy, else the reason.
  // Live (/healthz): the gRPC listener accepts. Ready (/readyz): live, not draining, and every
  // configured model READY (a model being unloaded is no longer configured).
  std::string NotLiveReason() const;
  std::string NotReadyReason() const;

 private:
  LocalizationServer() = default;

  ServerConfig config_;
  std::unique_ptr<ModelManager> models_;
  std::unique_ptr<WorkerPool> workers_;
  std::unique_ptr<WorkerPool> admin_;
  ServerMetrics metrics_;
  std::shared_ptr<AccessControl> access_;
  std::shared_ptr<ClientInFlightLimiter> in_flight_;
  std::unique_ptr<LocalizationService> localization_service_;
  std::unique_ptr<ModelAdminService> admin_service_;
  std::unique_ptr<grpc::Server> grpc_server_;
  std::unique_ptr<grpc::Server> admin_grpc_server_;
  std::unique_ptr<ConnectionListener> listener_;  // plaintext; TLS uses gRPC's own listener
  std::unique_ptr<ListenerWatchdog> watchdog_;
  std::unique_ptr<ModelFileWatcher> file_watcher_;
  std::unique_ptr<HeapTrimmer> heap_trimmer_;  // null when heap_trim_interval_seconds is 0
  std::atomic<ModelFileWatcher*> watcher_for_poke_{nullptr};  // read by the serving listener
  std::atomic<bool> listener_stalled_{false};
  std::unique_ptr<MetricsHttpServer> metrics_server_;
  std::atomic<const MetricsHttpServer*> metrics_for_render_{nullptr};  // read by scrapes
  std::string address_;
  std::string metrics_address_;
  std::string admin_address_;
  std::string admin_socket_path_;  // removed at shutdown
  std::mutex shutdown_mutex_;
  bool shut_down_ = false;
};

}  // namespace cpfloc::server
