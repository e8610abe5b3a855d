// cpfloc.v1.Localization on gRPC's callback API. Handlers only accept or refuse a request; the
// pipeline runs on the worker pool, which finishes the call. A full pool answers
// RESOURCE_EXHAUSTED at once; a request whose deadline has passed or whose call was cancelled
// by the time a worker picks it up is not computed. Every call is authorized first
// (access_control.h), and each client may have at most auth.max_in_flight_per_client requests
// accepted at once.
#pragma once

#include <chrono>
#include <string_view>

#include "cpfloc/v1/localization.grpc.pb.h"
#include "server/serving_state.h"

namespace cpfloc::server {

class LocalizationService final : public v1::Localization::CallbackService {
 public:
  explicit LocalizationService(ServingState state) : state_(state) {}

  grpc::ServerUnaryReactor* Localize(grpc::CallbackServerContext* context,
                                     const v1::LocalizeRequest* request,
                                     v1::LocalizeResponse* response) override;
  grpc::ServerBidiReactor<v1::LocalizeRequest, v1::LocalizeResponse>* LocalizeStream(
      grpc::CallbackServerContext* context) override;
  grpc::ServerUnaryReactor* ListModels(grpc::CallbackServerContext* context,
                                       const v1::ListModelsRequest* request,
                                       v1::ListModelsResponse* response) override;
  grpc::ServerUnaryReactor* GetModelStatus(grpc::CallbackServerContext* context,
                                           const v1::GetModelStatusRequest* request,
                                           v1::ModelStatus* response) override;

  // The caller of a Localization call, if its credentials allow localizing (access_control.h).
  StatusOr<Caller> Authorize(const grpc::CallbackServerContext& context, std::string_view call) const;
  // The model is acquired when a request is accepted, so that a queued request also holds its
  // version: an unload or reload waits for it instead of failing it. The request's model name,
  // version and request id are checked first (length and characters: they are echoed).
  StatusOr<ModelManager::Handle> AcquireModel(const v1::LocalizeRequest& request) const;

  // One request, on a worker: checks deadline and cancellation, validates, localizes, fills
  // the response, records metrics and the log line. `model` is released when it returns.
  grpc::Status Process(grpc::CallbackServerContext* context, const v1::LocalizeRequest& request,
                       StatusOr<ModelManager::Handle> model, v1::LocalizeResponse* response,
                       std::chrono::steady_clock::time_point accepted);
  // A request refused before it ran (full queue): metrics and log line.
  void RecordRefused(const v1::LocalizeRequest& request, const grpc::Status& status);

  const ServingState& state() const { return state_; }

 private:
  ServingState state_;
};

// ModelStatusInfo -> the API's ModelStatus; the host path only `with_path` (admin callers).
void FillModelStatus(const ModelStatusInfo& info, bool with_path, v1::ModelStatus* out);
// Every hosted model.
void FillModelList(const ModelManager& models, bool with_paths, v1::ListModelsResponse* out);

}  // namespace cpfloc::server
