// cpfloc.v1.Localization on gRPC's callback API. Handlers only accept or refuse a request; the
// pipeline runs on the worker pool, which finishes the call. A full pool answers
// RESOURCE_EXHAUSTED at once; a request whose deadline has passed or whose call was cancelled
// by the time a worker picks it up is not computed. Every call is authorized first
// (access_control.h), and each client may have at most auth.max_in_flight_per_client requests
// accepted at once.
//
// Localize and LocalizeStream take their messages as bytes and parse them here, so that bytes
// that are not a LocalizeRequest get INVALID_ARGUMENT naming the message (and, in a stream, the
// frame number) instead of gRPC's bare UNIMPLEMENTED or a stream silently ended with OK.
//
// Draining (SIGTERM): after BeginDrain() new calls and frames get UNAVAILABLE (clients retry
// elsewhere or later), idle streams are ended with UNAVAILABLE at once, and the calls computing
// finish normally; active_calls() reaching 0 tells the server it can stop.
#pragma once

#include <atomic>
#include <chrono>
#include <mutex>
#include <set>
#include <string_view>

#include "cpfloc/v1/localization.grpc.pb.h"
#include "server/serving_state.h"
#include "server/stream_prior.h"

namespace cpfloc::server {

class LocalizeStreamReactor;

// Every method takes its bytes raw: parsed bounded (request_parsing.h, raw_unary.h).
using LocalizationServiceBase = v1::Localization::WithRawCallbackMethod_Localize<
    v1::Localization::WithRawCallbackMethod_LocalizeStream<v1::Localization::WithRawCallbackMethod_ListModels<
        v1::Localization::WithRawCallbackMethod_GetModelStatus<v1::Localization::Service>>>>;

class LocalizationService final : public LocalizationServiceBase {
 public:
  explicit LocalizationService(ServingState state) : state_(state) {}

  grpc::ServerUnaryReactor* Localize(grpc::CallbackServerContext* context,
                                     const grpc::ByteBuffer* request,
                                     grpc::ByteBuffer* response) override;
  grpc::ServerBidiReactor<grpc::ByteBuffer, grpc::ByteBuffer>* LocalizeStream(
      grpc::CallbackServerContext* context) override;
  // ListModelsRequest -> ListModelsResponse, GetModelStatusRequest -> ModelStatus.
  grpc::ServerUnaryReactor* ListModels(grpc::CallbackServerContext* context,
                                       const grpc::ByteBuffer* request,
                                       grpc::ByteBuffer* response) override;
  grpc::ServerUnaryReactor* GetModelStatus(grpc::CallbackServerContext* context,
                                           const grpc::ByteBuffer* request,
                                           grpc::ByteBuffer* response) override;

  // The caller of a Localization call, if its credentials allow localizing (access_control.h).
  StatusOr<Caller> Authorize(const grpc::CallbackServerContext& context, std::string_view call) const;
  // The model is acquired when a request is accepted, so that a queued request also holds its
  // version: an unload or reload waits for it instead of failing it. The request's model name,
  // version and request id are checked first (length and characters: they are echoed), and the
  // model against the call's x-cpfloc-model metadata (CheckRoutedModel).
  StatusOr<ModelManager::Handle> AcquireModel(const grpc::CallbackServerContext& context,
                                              const v1::LocalizeRequest& request) const;

  // One request, on a worker: checks deadline and cancellation, validates, localizes, fills
  // the response, records metrics and the log line. `model` is released when it returns.
  // `stream` (LocalizeStream only): the stream's last pose, used as the prior of a frame
  // without its own (on a model with an image-centre index) and updated when it localizes.
  grpc::Status Process(grpc::CallbackServerContext* context, const v1::LocalizeRequest& request,
                       StatusOr<ModelManager::Handle> model, v1::LocalizeResponse* response,
                       std::chrono::steady_clock::time_point accepted,
                       StreamPriorState* stream = nullptr);
  // A request refused before it ran (full queue): metrics and log line.
  void RecordRefused(const v1::LocalizeRequest& request, const grpc::Status& status);

  const ServingState& state() const { return state_; }

  // SIGTERM: refuse new work with UNAVAILABLE and end the idle streams. Idempotent.
  void BeginDrain();
  bool draining() const { return draining_.load(std::memory_order_acquire); }
  // Unary calls accepted and not yet finished, plus open streams.
  size_t active_calls() const { return active_calls_.load(std::memory_order_acquire); }
  // When the last call or frame reached a handler (steady clock): a drain waits until calls
  // stop arriving, so that a request whose bytes were in transit as SIGTERM landed gets its
  // UNAVAILABLE instead of being cancelled with the connection.
  std::chrono::steady_clock::time_point last_arrival() const {
    return std::chrono::steady_clock::time_point(
        std::chrono::steady_clock::duration(last_arrival_.load(std::memory_order_acquire)));
  }
  void MarkArrival() {
    last_arrival_.store(std::chrono::steady_clock::now().time_since_epoch().count(), std::memory_order_release);
  }

  // Stream bookkeeping (LocalizeStreamReactor).
  void AddStream(LocalizeStreamReactor* stream);
  void RemoveStream(LocalizeStreamReactor* stream);
  void CallStarted() { active_calls_.fetch_add(1, std::memory_order_acq_rel); }
  void CallEnded() { active_calls_.fetch_sub(1, std::memory_order_acq_rel); }
  // A call or frame refused before it was parsed (unparseable bytes, draining): metrics and log.
  void RecordRejected(const grpc::Status& status, const std::string& what);

 private:
  ServingState state_;
  std::atomic<bool> draining_{false};
  std::atomic<size_t> active_calls_{0};
  std::atomic<std::chrono::steady_clock::rep> last_arrival_{0};
  std::mutex streams_mutex_;
  std::set<LocalizeStreamReactor*> streams_;
};

// A proxy routes a call by its x-cpfloc-model metadata (transport.h), not by the request's
// field: when the call carries the metadata, `model` must equal it (every frame of a stream, the
// stream's metadata), or the call reached this replica for another map. InvalidArgument naming
// both; Ok without the metadata.
Status CheckRoutedModel(const grpc::ServerContextBase& context, std::string_view model);

// The status of calls that reach a server that is shutting down.
grpc::Status ShuttingDownStatus();

// ModelStatusInfo -> the API's ModelStatus; the host path only `with_path` (admin callers).
void FillModelStatus(const ModelStatusInfo& info, bool with_path, v1::ModelStatus* out);
// Every hosted model.
void FillModelList(const ModelManager& models, bool with_paths, v1::ListModelsResponse* out);

}  // namespace cpfloc::server
