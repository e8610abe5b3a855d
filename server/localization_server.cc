#include "server/localization_server.h"

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>
#include <spdlog/spdlog.h>
#include <sys/stat.h>
#include <unistd.h>

#include <sys/resource.h>

#include <algorithm>
#include <cctype>
#include <thread>

#include "cpfloc/transport.h"
#include "server/connection_listener.h"
#include "server/descriptor_limit.h"
#include "server/heap_trimmer.h"
#include "server/listener_watchdog.h"
#include "server/localization_service.h"
#include "server/model_file_watcher.h"
#include "server/metrics_http_server.h"
#include "server/model_admin_service.h"
#include "server/tls_credentials.h"
#include "server/worker_pool.h"

namespace cpfloc::server {
namespace {

// Takes grpc.reflection out of one builder (reflection: false). Linking gRPC's reflection
// library registers its plugin for every builder at static initialization; this option removes
// it again, so the listener does not serve reflection at all.
class WithoutReflection final : public grpc::ServerBuilderOption {
 public:
  void UpdateArguments(grpc::ChannelArguments*) override {}
  void UpdatePlugins(std::vector<std::unique_ptr<grpc::ServerBuilderPlugin>>* plugins) override {
    std::erase_if(*plugins, [](const std::unique_ptr<grpc::ServerBuilderPlugin>& plugin) {
      return dynamic_cast<const grpc::reflection::ProtoServerReflectionPlugin*>(plugin.get()) != nullptr;
    });
  }
};

struct Listening {
  std::unique_ptr<grpc::Server> server;
  std::string address;  // bound: "127.0.0.1:43121", "[::1]:5000" or "unix:/run/cpfloc/admin.sock"
  std::unique_ptr<ConnectionListener> own_listener;  // plaintext TCP through our accept loop
  int listening_fd = -1;  // gRPC's own TCP listening socket (for the watchdog), else -1
};

// Builds and starts one gRPC server on `address` (a `setting`) with `services`. With
// `own_accept_loop_max_connections` > 0, a plaintext TCP address is accepted by our
// ConnectionListener (capped, EMFILE-proof) instead of gRPC's listener. A Unix socket
// is created with mode 0600 (umask 077 while it is bound, then chmod), so that only this user
// can connect.
StatusOr<Listening> Listen(const std::string& setting, const std::string& address,
                           const TlsSettings& tls, const std::string& tls_setting,
                           const ServerConfig& config, const std::vector<grpc::Service*>& services,
                           size_t own_accept_loop_max_connections) {
  const std::string socket_path = UnixSocketPath(address);
  std::string host;
  int requested_port = 0;
  if (socket_path.empty()) CPFLOC_RETURN_IF_ERROR(SplitHostPort(address, setting, &host, &requested_port));
  CPFLOC_ASSIGN_OR_RETURN(std::shared_ptr<grpc::ServerCredentials> credentials,
                          MakeServerCredentials(tls, tls_setting));
  grpc::ServerBuilder builder;
  int bound_port = 0;
  Listening listening;
  if (own_accept_loop_max_connections > 0 && !tls.enabled() && socket_path.empty()) {
    CPFLOC_ASSIGN_OR_RETURN(listening.own_listener,
                            ConnectionListener::Bind(address, own_accept_loop_max_connections));
  } else {
    builder.AddListeningPort(address, credentials, &bound_port);
  }
  transport::ApplyServerSettings(&builder, config.max_message_bytes);
  if (!config.reflection) builder.SetOption(std::make_unique<WithoutReflection>());
  for (grpc::Service* service : services) builder.RegisterService(service);
  if (listening.own_listener) {
    listening.server = builder.BuildAndStart();
    if (!listening.server) return UnavailableError("cannot start gRPC for " + setting + " '" + address + "'");
    listening.own_listener->Start(listening.server.get());
    listening.address = listening.own_listener->address();
    return listening;
  }
  if (socket_path.empty()) {
    listening.server = builder.BuildAndStart();
  } else {
    const mode_t previous = ::umask(077);
    listening.server = builder.BuildAndStart();
    ::umask(previous);
  }
  if (!listening.server || bound_port == 0) {
    return UnavailableError("cannot listen for gRPC on " + setting + " '" + address + "'" +
                            (tls.enabled() ? " with TLS (check that " + tls_setting + ".cert_file and " +
                                                 tls_setting + ".key_file match)"
                                           : std::string()));
  }
  if (!socket_path.empty()) {
    struct stat st {};
    if (::chmod(socket_path.c_str(), 0600) != 0 || ::lstat(socket_path.c_str(), &st) != 0 ||
        !S_ISSOCK(st.st_mode) || (st.st_mode & 0077) != 0) {
      listening.server->Shutdown(std::chrono::system_clock::now());
      return FailedPreconditionError(setting + " '" + address + "': cannot make the socket mode 0600");
    }
    listening.address = "unix:" + socket_path;
  } else {
    const std::string bracketed = host.find(':') != std::string::npos ? "[" + host + "]" : host;
    listening.address = bracketed + ":" + std::to_string(bound_port);
    listening.listening_fd = FindListeningSocket(bound_port);
  }
  return listening;
}

}  // namespace

StatusOr<std::unique_ptr<LocalizationServer>> LocalizationServer::Start(const ServerConfig& config) {
  CPFLOC_RETURN_IF_ERROR(config.Validate());
  CPFLOC_ASSIGN_OR_RETURN(std::vector<ModelSpec> specs, ResolveModels(config));
  CPFLOC_ASSIGN_OR_RETURN(LocalizerOptions localizer_options,
                          LocalizerOptions::Preset(config.localizer_preset));
  localizer_options.prior = config.prior;
  localizer_options.max_features = config.max_features_per_request;
  localizer_options.max_image_dimension = config.max_image_dimension;

  std::unique_ptr<LocalizationServer> server(new LocalizationServer());
  server->config_ = config;
  CPFLOC_ASSIGN_OR_RETURN(server->access_, AccessControl::Create(config));
  ModelLoaderOptions loader_options;
  loader_options.open.verify_checksums = config.verify_checksums;
  loader_options.localizer = localizer_options;
  CPFLOC_ASSIGN_OR_RETURN(loader_options.admin_roots, ModelRoots::Resolve(config.AdminRoots()));
  loader_options.budget = MappedBytesBudget::Create(config.max_mapped_bytes);
  server->models_ = std::make_unique<ModelManager>(
      ModelLoader(loader_options), ModelLimits{config.max_models, config.max_failed_models});
  server->workers_ = std::make_unique<WorkerPool>(config.workers, config.queue_limit);
  server->admin_ = std::make_unique<WorkerPool>(1, 16);
  server->in_flight_ = ClientInFlightLimiter::Create(config.auth.max_in_flight_per_client);

  const auto drain_timeout = std::chrono::milliseconds(
      static_cast<int64_t>(config.drain_timeout_seconds * 1000.0));
  for (const ModelSpec& spec : specs) {
    // A model that fails is listed as failed; the others are still served.
    const Status loaded = server->models_->Load(spec);
    (void)loaded;
  }

  server->file_watcher_ = std::make_unique<ModelFileWatcher>(server->models_.get(), drain_timeout);
  server->watcher_for_poke_ = server->file_watcher_.get();
  if (config.heap_trim_interval_seconds > 0) {
    server->heap_trimmer_ = std::make_unique<HeapTrimmer>(
        std::chrono::milliseconds(static_cast<int64_t>(config.heap_trim_interval_seconds * 1000.0)),
        TrimAboveBytes(config.retain_freed_memory_mb));
  }

  ServingState state;
  state.models = server->models_.get();
  state.workers = server->workers_.get();
  state.admin = server->admin_.get();
  state.metrics = &server->metrics_;
  state.access = server->access_.get();
  state.in_flight = server->in_flight_.get();
  state.limits.max_features = config.max_features_per_request;
  state.limits.max_image_dimension = config.max_image_dimension;
  state.intra_query_threads = config.intra_query_threads;
  state.drain_timeout = drain_timeout;
  server->localization_service_ = std::make_unique<LocalizationService>(state);

  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();  // (idempotent) for every builder
  // Plaintext TCP connections of the public port come through our own accept loop (connection
  // cap, EMFILE back-off: gRPC 1.51's listener never accepts again after one EMFILE).
  rlimit files{};
  const size_t file_limit = getrlimit(RLIMIT_NOFILE, &files) == 0 && files.rlim_cur != RLIM_INFINITY
                                ? static_cast<size_t>(files.rlim_cur) : size_t{1} << 20;
  const size_t max_connections =
      config.max_connections > 0 ? config.max_connections : AutomaticMaxConnections(file_limit);
  CPFLOC_ASSIGN_OR_RETURN(Listening public_listener,
                          Listen("listen", config.listen_address, config.tls, "tls", config,
                                 {server->localization_service_.get()}, max_connections));
  server->grpc_server_ = std::move(public_listener.server);
  server->listener_ = std::move(public_listener.own_listener);
  server->address_ = public_listener.address;
  LocalizationServer* self = server.get();
  int listening_fd = server->listener_ ? server->listener_->listening_fd() : public_listener.listening_fd;
  if (listening_fd < 0) spdlog::warn("cannot find the gRPC listening socket: its watchdog is off");
  server->watchdog_ = std::make_unique<ListenerWatchdog>(
      listening_fd,
      std::chrono::milliseconds(static_cast<int64_t>(config.listener_stall_seconds * 1000.0)), [self] {
        self->listener_stalled_ = true;
        if (auto* health = self->grpc_server_->GetHealthCheckService()) health->SetServingStatus(false);
      });
  if (!config.admin.listen.empty()) {
    // ModelAdmin is served here only: on the public listener it does not exist (UNIMPLEMENTED).
    server->admin_service_ = std::make_unique<ModelAdminService>(state);
    auto admin_listener = Listen("admin.listen", config.admin.listen, config.admin.tls, "admin.tls",
                                 config, {server->admin_service_.get()}, 0);
    if (!admin_listener.ok()) {
      server->Shutdown(std::chrono::milliseconds(0));
      return admin_listener.status();
    }
    server->admin_grpc_server_ = std::move(admin_listener->server);
    server->admin_address_ = admin_listener->address;
    server->admin_socket_path_ = UnixSocketPath(server->admin_address_);
  }

  std::vector<grpc::HealthCheckServiceInterface*> health;
  for (grpc::Server* grpc_server : {server->grpc_server_.get(), server->admin_grpc_server_.get()}) {
    if (grpc_server != nullptr && grpc_server->GetHealthCheckService() != nullptr) {
      health.push_back(grpc_server->GetHealthCheckService());
    }
  }
  for (grpc::HealthCheckServiceInterface* service : health) {
    service->SetServingStatus(true);  // overall ("")
    for (const ModelStatusInfo& info : server->models_->List()) {
      service->SetServingStatus(info.spec.name, info.state == ModelState::kReady);
    }
  }
  server->models_->SetServingListener([health, self](const std::string& name, bool serving) {
    for (grpc::HealthCheckServiceInterface* service : health) service->SetServingStatus(name, serving);
    if (ModelFileWatcher* watcher = self->watcher_for_poke_.load(); serving && watcher != nullptr) watcher->Poke();
  });

  if (!config.metrics_listen_address.empty()) {
    const AccessControl* access = server->access_.get();
    auto metrics = MetricsHttpServer::Start(
        config.metrics_listen_address, [self] { return self->RenderMetrics(); },
        [self] { return self->NotLiveReason(); }, [self] { return self->NotReadyReason(); },
        [access](std::string_view authorization) { return access->AuthorizeScrape(authorization); });
    if (!metrics.ok()) {
      server->Shutdown(std::chrono::milliseconds(0));
      return metrics.status();
    }
    server->metrics_server_ = std::move(metrics).value();
    server->metrics_for_render_ = server->metrics_server_.get();
    server->metrics_address_ = server->metrics_server_->address();
  }
  if (server->access_->enabled() && !config.tls.enabled() && !IsLoopbackAddress(config.listen_address)) {
    spdlog::warn("listen {} is plaintext: bearer tokens cross the network in clear text; set tls",
                 config.listen_address);
  }
  if (!config.metrics_listen_address.empty() && config.metrics_token_file.empty() &&
      !IsLoopbackAddress(config.metrics_listen_address)) {
    spdlog::warn("metrics_listen {} answers anyone who reaches it; set metrics.token_file",
                 config.metrics_listen_address);
  }
  spdlog::info("cpfloc-server listening on {} (gRPC, {}){}{}{}{}; {} workers, queue limit {}, "
               "{} of {} models ready; auth {}",
               server->address_, config.tls.mode(),
               server->admin_address_.empty() ? "" : ", admin on ", server->admin_address_,
               server->metrics_address_.empty() ? "" : ", metrics on http://",
               server->metrics_address_.empty() ? "" : server->metrics_address_ + "/metrics",
               config.workers, config.queue_limit, server->models_->num_ready(), specs.size(),
               server->access_->enabled() ? "on" : "off");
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
  if (heap_trimmer_) {
    gauges.heap_trims = heap_trimmer_->trims();
    gauges.heap_trim_released_bytes = heap_trimmer_->released_bytes();
  }
  gauges.models = models_->List();
  return metrics_.Render(gauges);
}

std::string LocalizationServer::NotLiveReason() const {
  return listener_stalled() ? "the gRPC listener stopped accepting" : "";
}

std::string LocalizationServer::NotReadyReason() const {
  if (std::string live = NotLiveReason(); !live.empty()) return live;
  if (localization_service_ && localization_service_->draining()) return "shutting down";
  std::string reason;
  size_t configured = 0;
  for (const ModelStatusInfo& info : models_->List()) {
    if (info.state == ModelState::kUnloading) continue;
    ++configured;
    if (info.state == ModelState::kReady) continue;
    if (!reason.empty()) reason += "; ";
    std::string state = ModelStateName(info.state);  // as the API names it: LOADING, FAILED
    for (char& c : state) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
    reason += "model '" + info.spec.name + "' is " + state;
    if (!info.error.empty()) reason += ": " + info.error;
  }
  if (configured == 0) return "no model is configured";
  return reason;
}

Status LocalizationServer::ApplyConfig(const ServerConfig& config) {
  CPFLOC_RETURN_IF_ERROR(config.Validate());
  if (config.listen_address != config_.listen_address ||
      config.metrics_listen_address != config_.metrics_listen_address ||
      config.workers != config_.workers || config.queue_limit != config_.queue_limit ||
      config.intra_query_threads != config_.intra_query_threads ||
      config.max_features_per_request != config_.max_features_per_request ||
      config.max_image_dimension != config_.max_image_dimension ||
      config.max_message_bytes != config_.max_message_bytes ||
      config.retain_freed_memory_mb != config_.retain_freed_memory_mb ||
      config.heap_trim_interval_seconds != config_.heap_trim_interval_seconds ||
      config.tls != config_.tls ||
      config.localizer_preset != config_.localizer_preset || config.prior != config_.prior ||
      config.admin != config_.admin ||
      config.reflection != config_.reflection || config.max_models != config_.max_models ||
      config.max_mapped_bytes != config_.max_mapped_bytes ||
      config.max_failed_models != config_.max_failed_models ||
      config.auth.max_in_flight_per_client != config_.auth.max_in_flight_per_client) {
    spdlog::warn("config reload: listener, worker, limit and localizer changes take effect only "
                 "after a restart; applying the tokens and the models");
  }
  // Tokens first: a bad tokens file keeps the previous ones in force (and is reported).
  const Status tokens = access_->Reload(config);
  if (!tokens.ok()) spdlog::error("config reload: keeping the previous tokens: {}", tokens.ToString());
  else spdlog::info("config reload: tokens re-read");
  CPFLOC_ASSIGN_OR_RETURN(std::vector<ModelSpec> specs, ResolveModels(config));
  const auto drain_timeout = std::chrono::milliseconds(
      static_cast<int64_t>(config.drain_timeout_seconds * 1000.0));
  const Status applied = models_->Apply(specs, drain_timeout);
  spdlog::info("config reload: {} model(s) ready{}", models_->num_ready(),
               applied.ok() ? "" : "; first error: " + applied.ToString());
  return tokens.ok() ? applied : tokens;
}

void LocalizationServer::Shutdown(std::chrono::milliseconds grace) {
  std::lock_guard lock(shutdown_mutex_);
  if (shut_down_) return;
  shut_down_ = true;
  spdlog::info("shutting down: draining requests in flight for up to {} ms", grace.count());
  watchdog_.reset();
  watcher_for_poke_ = nullptr;
  file_watcher_.reset();
  if (admin_grpc_server_) {
    if (auto* health = admin_grpc_server_->GetHealthCheckService()) health->Shutdown();
  }
  if (grpc_server_) {
    if (auto* health = grpc_server_->GetHealthCheckService()) health->Shutdown();
    // New calls get UNAVAILABLE from here on, idle streams end; wait only for the calls
    // computing, then stop at once (idle connections and open health watches do not hold it).
    const auto deadline = std::chrono::steady_clock::now() + grace;
    if (localization_service_) {
      localization_service_->BeginDrain();
      // Until the calls computing are done (within the grace)...
      auto now = std::chrono::steady_clock::now();
      for (; now < deadline && localization_service_->active_calls() > 0; now = std::chrono::steady_clock::now()) {
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
      }
      // ...then until calls stop arriving (each is answered UNAVAILABLE at once), for at most
      // kQuiet: clients that keep calling do not hold the stop. At least kSettle, so that the
      // last answers are written before the connections end.
      constexpr auto kQuiet = std::chrono::milliseconds(500);
      constexpr auto kSettle = std::chrono::milliseconds(100);
      const auto drained = now;
      while (now < std::min(deadline, drained + kQuiet) &&
             (now - drained < kSettle || now - localization_service_->last_arrival() < kQuiet)) {
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
        now = std::chrono::steady_clock::now();
      }
      if (localization_service_->active_calls() > 0) {
        spdlog::warn("shutting down: {} call(s) still in flight after the grace period are cancelled",
                     localization_service_->active_calls());
      }
    }
    // Clients learn that the server goes away from the connection ending, not from gRPC's
    // shutdown: gRPC (1.51, and still grpc/grpc#41785) fails a call that arrives after its
    // shutdown began but before the client saw its GOAWAY with CANCELLED, which clients do not
    // retry. A client whose connection ends sees UNAVAILABLE and retries elsewhere or later.
    // (The TLS port has gRPC's own listener: its connections end with gRPC's shutdown.)
    if (listener_) {
      listener_->Stop();
      const size_t ended = listener_->ShutdownConnections();
      spdlog::debug("shutting down: {} connection(s) ended", ended);
    }
    // Then gRPC waits for the calls it still has (none computing, unless the grace ran out:
    // those are cancelled at once).
    const bool work_left = localization_service_ && localization_service_->active_calls() > 0;
    constexpr auto kAnswerInTransit = std::chrono::milliseconds(1000);
    grpc_server_->Shutdown(std::chrono::system_clock::now() +
                           (work_left ? std::chrono::milliseconds(0) : kAnswerInTransit));
  }
  // Admin calls (a load or reload) finish or are cancelled at once: the process is stopping.
  if (admin_grpc_server_) admin_grpc_server_->Shutdown(std::chrono::system_clock::now());
  if (!admin_socket_path_.empty()) ::unlink(admin_socket_path_.c_str());
  if (workers_) workers_->Join();
  if (admin_) admin_->Join();
  if (metrics_server_) metrics_server_->Stop();
  // Only now: a scrape that was rendering the metrics read its counters (ThreadSanitizer caught
  // the reset racing RenderMetrics when it came first).
  heap_trimmer_.reset();
  spdlog::info("shut down");
}

LocalizationServer::~LocalizationServer() { Shutdown(std::chrono::milliseconds(0)); }

}  // namespace cpfloc::server
