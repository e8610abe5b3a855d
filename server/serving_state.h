// What the gRPC services share: the models, the worker pools, the metrics, access control and
// the limits.
// Owned by LocalizationServer, which outlives the services.
#pragma once

#include <chrono>

#include "server/access_control.h"
#include "server/client_in_flight_limiter.h"
#include "server/model_manager.h"
#include "server/request_conversion.h"
#include "server/server_metrics.h"
#include "server/worker_pool.h"

namespace cpfloc::server {

struct ServingState {
  ModelManager* models = nullptr;
  WorkerPool* workers = nullptr;  // the pipeline
  WorkerPool* admin = nullptr;    // slow admin calls (open a model, wait for a drain)
  ServerMetrics* metrics = nullptr;
  const AccessControl* access = nullptr;    // who may call what
  ClientInFlightLimiter* in_flight = nullptr;  // per-client cap of localization requests
  RequestLimits limits;
  uint32_t intra_query_threads = 1;  // ServerConfig::intra_query_threads
  std::chrono::milliseconds drain_timeout{30000};
};

}  // namespace cpfloc::server
