// What the gRPC services share: the models, the worker pools, the metrics and the limits.
// Owned by LocalizationServer, which outlives the services.
#pragma once

#include <chrono>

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
  RequestLimits limits;
  std::chrono::milliseconds drain_timeout{30000};
};

}  // namespace cpfloc::server
