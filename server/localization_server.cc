#include "server/localization_server.h"

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>
#include <spdlog/spdlog.h>

#include <sys/resource.h>

#include <algorithm>
#include <thread>

#include "cpfloc/transport.h"
#include "server/connection_listener.h"
#include "server/descriptor_limit.h"
#include "server/listener_watchdog.h"
#include "server/localization_service.h"
#include "server/model_file_watcher.h"
#include "server/metrics_http_server.h"
#include "server/model_admin_service.h"
#include "server/tls_credentials.h"
#include "server/worker_pool.h"

namespace cpfloc::server {
StatusOr<std::unique_ptr<LocalizationServer>> LocalizationServer::Start(const ServerConfig& config) {
  CPFLOC_RETURN_IF_ERROR(config.Validate());
  std::string grpc_host;
  int requested_port = 0;
  CPFLOC_RETURN_IF_ERROR(SplitHostPort(config.listen_address, "listen", &grpc_host, &requested_port));
  CPFLOC_ASSIGN_OR_RETURN(std::vector<ModelSpec> specs, ResolveModels(config));
  CPFLOC_ASSIGN_OR_RETURN(LocalizerOptions localizer_options,
                          LocalizerOptions::Preset(config.localizer_preset));
  localizer_options.max_features = config.max_features_per_request;
  localizer_options.max_image_dimension = config.max_image_dimension;

  std::unique_ptr<LocalizationServer> server(new LocalizationServer());
  server->config_ = config;
  ModelLoaderOptions loader_options;
  loader_options.open.verify_checksums = config.verify_checksums;
  loader_options.localizer = localizer_options;
  server->models_ = std::make_unique<ModelManager>(ModelLoader(loader_options));
  server->workers_ = std::make_unique<WorkerPool>(config.workers, config.queue_limit);
  server->admin_ = std::make_unique<WorkerPool>(1, 16);

  const auto drain_timeout = std::chrono::milliseconds(
      static_cast<int64_t>(config.drain_timeout_seconds * 1000.0));
  for (const ModelSpec& spec : specs) {
    // A model that fails is listed as failed; the others are still served.
    const Status loaded = server->models_->Load(spec);
    (void)loaded;
  }

  server->file_watcher_ = std::make_unique<ModelFileWatcher>(server->models_.get(), drain_timeout);
  server->watcher_for_poke_ = server->file_watcher_.get();

  ServingState state;
  state.models = server->models_.get();
  state.workers = server->workers_.get();
  state.admin = server->admin_.get();
  state.metrics = &server->metrics_;
  state.limits.max_features = config.max_features_per_request;
  state.limits.max_image_dimension = config.max_image_dimension;
  state.drain_timeout = drain_timeout;
  server->localization_service_ = std::make_unique<LocalizationService>(state);
  server->admin_service_ = std::make_unique<ModelAdminService>(state);

  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  int bound_port = 0;
  if (config.tls.enabled()) {
    CPFLOC_ASSIGN_OR_RETURN(std::shared_ptr<grpc::ServerCredentials> credentials,
                            MakeServerCredentials(config.tls));
    builder.AddListeningPort(config.listen_address, credentials, &bound_port);
  } else {
    // Plaintext connections come through our own accept loop (connection cap, EMFILE back-off).
    rlimit files{};
    const size_t file_limit = getrlimit(RLIMIT_NOFILE, &files) == 0 && files.rlim_cur != RLIM_INFINITY
                                  ? static_cast<size_t>(files.rlim_cur) : size_t{1} << 20;
    const size_t max_connections =
        config.max_connections > 0 ? config.max_connections : AutomaticMaxConnections(file_limit);
    CPFLOC_ASSIGN_OR_RETURN(server->listener_, ConnectionListener::Bind(config.listen_address, max_connections));
  }
  transport::ApplyServerSettings(&builder, config.max_message_bytes);
  builder.RegisterService(server->localization_service_.get());
  builder.RegisterService(server->admin_service_.get());
  server->grpc_server_ = builder.BuildAndStart();
  if (!server->grpc_server_ || (config.tls.enabled() && bound_port == 0)) {
    return UnavailableError("cannot listen for gRPC on '" + config.listen_address + "'" +
                            (config.tls.enabled() ? " with TLS (check that tls.cert_file and tls.key_file match)" : ""));
  }
  LocalizationServer* self = server.get();
  int listening_fd = -1;
  if (server->listener_) {
    server->listener_->Start(server->grpc_server_.get());
    server->address_ = server->listener_->address();
    listening_fd = server->listener_->listening_fd();
  } else {
    const std::string host = grpc_host.find(':') != std::string::npos ? "[" + grpc_host + "]" : grpc_host;
    server->address_ = host + ":" + std::to_string(bound_port);
    listening_fd = FindListeningSocket(bound_port);
    if (listening_fd < 0) spdlog::warn("cannot find the gRPC listening socket: its watchdog is off");
  }
  server->watchdog_ = std::make_unique<ListenerWatchdog>(
      listening_fd,
      std::chrono::milliseconds(static_cast<int64_t>(config.listener_stall_seconds * 1000.0)), [self] {
        self->listener_stalled_ = true;
        if (auto* health = self->grpc_server_->GetHealthCheckService()) health->SetServingStatus(false);
      });

  grpc::HealthCheckServiceInterface* health = server->grpc_server_->GetHealthCheckService();
  if (health != nullptr) {
    health->SetServingStatus(true);  // overall ("")
    for (const ModelStatusInfo& info : server->models_->List()) {
      health->SetServingStatus(info.spec.name, info.state == ModelState::kReady);
    }
    server->models_->SetServingListener([health, self](const std::string& name, bool serving) {
      health->SetServingStatus(name, serving);
      if (ModelFileWatcher* watcher = self->watcher_for_poke_.load(); serving && watcher != nullptr) watcher->Poke();
    });
  }

  if (!config.metrics_listen_address.empty()) {
    auto metrics = MetricsHttpServer::Start(
        config.metrics_listen_address, [self] { return self->RenderMetrics(); },
        [self] { return !self->listener_stalled(); });
    if (!metrics.ok()) {
      server->Shutdown(std::chrono::milliseconds(0));
      return metrics.status();
    }
    server->metrics_server_ = std::move(metrics).value();
    server->metrics_for_render_ = server->metrics_server_.get();
    server->metrics_address_ = server->metrics_server_->address();
  }
  spdlog::info("cpfloc-server listening on {} (gRPC, {}){}{}; {} workers, queue limit {}, {} of {} "
               "models ready",
               server->address_, config.tls.mode(),
               server->metrics_address_.empty() ? "" : ", metrics on http://",
               server->metrics_address_.empty() ? "" : server->metrics_address_ + "/metrics",
               config.workers, config.queue_limit, server->models_->num_ready(), specs.size());
  return server;
}

std::string LocalizationServer::RenderMetrics() const {
  ServerGauges gauges;
  gauges.queue_depth = workers_->queue_depth();
  gauges.running = workers_->running();
  gauges.workers = workers_->threads();
  if (listener_) {
    gauges.connections_refused = listener_->refused_connections();
    gauges.grpc_accept_errors = listener_->accept_errors();
  }
  if (const MetricsHttpServer* metrics = metrics_for_render_.load()) {
    gauges.metrics_accept_errors = metrics->accept_errors();
  }
  gauges.listener_stalled = listener_stalled();
  gauges.models = models_->List();
  return metrics_.Render(gauges);
}

Status LocalizationServer::ApplyConfig(const ServerConfig& config) {
  CPFLOC_RETURN_IF_ERROR(config.Validate());
  if (config.listen_address != config_.listen_address ||
      config.metrics_listen_address != config_.metrics_listen_address ||
      config.workers != config_.workers || config.queue_limit != config_.queue_limit ||
      config.max_features_per_request != config_.max_features_per_request ||
      config.max_image_dimension != config_.max_image_dimension ||
      config.max_message_bytes != config_.max_message_bytes ||
      config.retain_freed_memory_mb != config_.retain_freed_memory_mb ||
      config.tls != config_.tls ||
      config.localizer_preset != config_.localizer_preset) {
    spdlog::warn("config reload: listener, worker, limit and localizer changes take effect only "
                 "after a restart; applying the models");
  }
  CPFLOC_ASSIGN_OR_RETURN(std::vector<ModelSpec> specs, ResolveModels(config));
  const auto drain_timeout = std::chrono::milliseconds(
      static_cast<int64_t>(config.drain_timeout_seconds * 1000.0));
  const Status applied = models_->Apply(specs, drain_timeout);
  spdlog::info("config reload: {} model(s) ready{}", models_->num_ready(),
               applied.ok() ? "" : "; first error: " + applied.ToString());
  return applied;
}

void LocalizationServer::Shutdown(std::chrono::milliseconds grace) {
  std::lock_guard lock(shutdown_mutex_);
  if (shut_down_) return;
  shut_down_ = true;
  spdlog::info("shutting down: draining requests in flight for up to {} ms", grace.count());
  watchdog_.reset();
  watcher_for_poke_ = nullptr;
  file_watcher_.reset();
  if (grpc_server_) {
    if (auto* health = grpc_server_->GetHealthCheckService()) health->Shutdown();
    // New calls get UNAVAILABLE from here on, idle streams end; wait only for the calls
    // computing, then stop at once (idle connections and open health watches do not hold it).
    const auto deadline = std::chrono::steady_clock::now() + grace;
    if (localization_service_) {
      localization_service_->BeginDrain();
      // Until the calls computing are done and calls have stopped arriving for a moment (each
      // arrival is answered UNAVAILABLE at once).
      constexpr auto kQuiet = std::chrono::milliseconds(500);
      for (auto now = std::chrono::steady_clock::now(); now < deadline; now = std::chrono::steady_clock::now()) {
        if (localization_service_->active_calls() == 0 && now - localization_service_->last_arrival() >= kQuiet) break;
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
      }
      if (localization_service_->active_calls() > 0) {
        spdlog::warn("shutting down: {} call(s) still in flight after the grace period are cancelled",
                     localization_service_->active_calls());
      }
    }
    if (listener_) listener_->Stop();
    // Calls still arriving (a request's bytes in transit as SIGTERM landed) get a moment to
    // reach the handler, which answers UNAVAILABLE; cancelling them at once answered CANCELLED.
    // gRPC returns as soon as they are done.
    const auto remaining = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    grpc_server_->Shutdown(std::chrono::system_clock::now() +
                           std::clamp(remaining, std::chrono::milliseconds(0), std::chrono::milliseconds(1000)));
  }
  if (workers_) workers_->Join();
  if (admin_) admin_->Join();
  if (metrics_server_) metrics_server_->Stop();
  spdlog::info("shut down");
}

LocalizationServer::~LocalizationServer() { Shutdown(std::chrono::milliseconds(0)); }

}  // namespace cpfloc::server
