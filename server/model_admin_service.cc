#include "server/model_admin_service.h"

#include <spdlog/spdlog.h>

#include "server/grpc_status.h"
#include "server/localization_service.h"
#include "server/raw_unary.h"
#include "util/untrusted_text.h"

namespace cpfloc::server {
namespace {

// Authorizes the call (the admin role, on the admin listener), parses its request bounded
// (raw_unary.h), then runs work(caller, request, response) -> Status on the admin pool and
// finishes the call with its status (and the serialized response when OK).
template <typename Request, typename Response, typename Work>
grpc::ServerUnaryReactor* RunOnAdminPool(const ServingState& state,
                                         grpc::CallbackServerContext* context,
                                         const grpc::ByteBuffer* request_bytes,
                                         grpc::ByteBuffer* response_bytes, std::string_view call,
                                         Work work) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  auto caller = state.access->Authorize(*context, Listener::kAdmin, Role::kAdmin, call);
  if (!caller.ok()) {
    reactor->Finish(ToGrpcStatus(caller.status()));
    return reactor;
  }
  auto typed = std::make_shared<RawUnaryCall<Request, Response>>();
  const Status parsed = ParseRawRequest(*request_bytes, call, &typed->request);
  if (!parsed.ok()) {
    reactor->Finish(ToGrpcStatus(parsed));
    return reactor;
  }
  const std::string who = caller->name;
  if (!state.admin->TrySubmit([reactor, work, who, typed, response_bytes] {
        const Status status = work(who, typed->request, &typed->response);
        reactor->Finish(FinishStatus(status, typed->response, response_bytes));
      })) {
    reactor->Finish(grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                                 "too many admin calls in progress; retry later"));
  }
  return reactor;
}

Status FillStatusOf(const ModelManager& models, const std::string& name, v1::ModelStatus* out) {
  CPFLOC_ASSIGN_OR_RETURN(ModelStatusInfo info, models.Get(name));
  FillModelStatus(info, /*with_path=*/true, out);
  return Status::Ok();
}

}  // namespace

grpc::ServerUnaryReactor* ModelAdminService::LoadModel(grpc::CallbackServerContext* context,
                                                       const grpc::ByteBuffer* request_bytes,
                                                       grpc::ByteBuffer* response_bytes) {
  return RunOnAdminPool<v1::LoadModelRequest, v1::ModelStatus>(
      state_, context, request_bytes, response_bytes, "ModelAdmin.LoadModel",
      [this](const std::string& who, const v1::LoadModelRequest& request,
             v1::ModelStatus* response) -> Status {
    CPFLOC_RETURN_IF_ERROR(CheckModelName("name", request.name()));
    if (!request.version().empty()) CPFLOC_RETURN_IF_ERROR(CheckVersionLabel("version", request.version()));
    if (request.path().empty()) return InvalidArgumentError("path is empty; name a model file");
    const ModelSpec spec{request.name(), request.version().empty() ? "1" : request.version(),
                         request.path(), ModelOrigin::kAdmin};
    spdlog::info("admin: {} loads model {} version {} from {}", who, spec.name, spec.version,
                 EchoUntrusted(spec.path, 1024));
    CPFLOC_RETURN_IF_ERROR(state_.models->Load(spec));
    return FillStatusOf(*state_.models, spec.name, response);
  });
}

grpc::ServerUnaryReactor* ModelAdminService::UnloadModel(grpc::CallbackServerContext* context,
                                                         const grpc::ByteBuffer* request_bytes,
                                                         grpc::ByteBuffer* response_bytes) {
  return RunOnAdminPool<v1::UnloadModelRequest, v1::UnloadModelResponse>(
      state_, context, request_bytes, response_bytes, "ModelAdmin.UnloadModel",
      [this](const std::string& who, const v1::UnloadModelRequest& request,
             v1::UnloadModelResponse* response) -> Status {
    CPFLOC_RETURN_IF_ERROR(CheckModelName("name", request.name()));
    spdlog::info("admin: {} unloads model {}", who, request.name());
    const auto timeout = request.drain_timeout_ms() > 0
                             ? std::chrono::milliseconds(request.drain_timeout_ms())
                             : state_.drain_timeout;
    CPFLOC_ASSIGN_OR_RETURN(const bool drained, state_.models->Unload(request.name(), timeout));
    response->set_name(request.name());
    response->set_drained(drained);
    return Status::Ok();
  });
}

grpc::ServerUnaryReactor* ModelAdminService::ReloadModel(grpc::CallbackServerContext* context,
                                                         const grpc::ByteBuffer* request_bytes,
                                                         grpc::ByteBuffer* response_bytes) {
  return RunOnAdminPool<v1::ReloadModelRequest, v1::ModelStatus>(
      state_, context, request_bytes, response_bytes, "ModelAdmin.ReloadModel",
      [this](const std::string& who, const v1::ReloadModelRequest& request,
             v1::ModelStatus* response) -> Status {
    CPFLOC_RETURN_IF_ERROR(CheckModelName("name", request.name()));
    if (!request.version().empty()) CPFLOC_RETURN_IF_ERROR(CheckVersionLabel("version", request.version()));
    spdlog::info("admin: {} reloads model {}{}{}", who, request.name(),
                 request.path().empty() ? "" : " from ", EchoUntrusted(request.path(), 1024));
    CPFLOC_RETURN_IF_ERROR(state_.models->Reload(request.name(), request.path(),
                                                 request.version(), ModelOrigin::kAdmin));
    return FillStatusOf(*state_.models, request.name(), response);
  });
}

grpc::ServerUnaryReactor* ModelAdminService::ListModels(grpc::CallbackServerContext* context,
                                                        const grpc::ByteBuffer* request_bytes,
                                                        grpc::ByteBuffer* response_bytes) {
  return HandleRawUnary<v1::ListModelsRequest, v1::ListModelsResponse>(
      context, request_bytes, response_bytes, "ModelAdmin.ListModels",
      [&](const v1::ListModelsRequest&, v1::ListModelsResponse* response) -> Status {
        CPFLOC_RETURN_IF_ERROR(
            state_.access->Authorize(*context, Listener::kAdmin, Role::kAdmin, "ModelAdmin.ListModels")
                .status());
        FillModelList(*state_.models, /*with_paths=*/true, response);
        return Status::Ok();
      });
}

}  // namespace cpfloc::server
