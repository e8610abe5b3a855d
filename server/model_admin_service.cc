#include "server/model_admin_service.h"

#include "server/grpc_status.h"
#include "server/localization_service.h"

namespace cpfloc::server {
namespace {

// Runs `work` (returning the call's status) on the admin pool and finishes the call with it.
template <typename Work>
grpc::ServerUnaryReactor* RunOnAdminPool(const ServingState& state,
                                         grpc::CallbackServerContext* context, Work work) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  if (!state.admin->TrySubmit([reactor, work] { reactor->Finish(ToGrpcStatus(work())); })) {
    reactor->Finish(grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                                 "too many admin calls in progress; retry later"));
  }
  return reactor;
}

Status FillStatusOf(const ModelManager& models, const std::string& name, v1::ModelStatus* out) {
  CPFLOC_ASSIGN_OR_RETURN(ModelStatusInfo info, models.Get(name));
  FillModelStatus(info, out);
  return Status::Ok();
}

}  // namespace

grpc::ServerUnaryReactor* ModelAdminService::LoadModel(grpc::CallbackServerContext* context,
                                                       const v1::LoadModelRequest* request,
                                                       v1::ModelStatus* response) {
  return RunOnAdminPool(state_, context, [this, request, response]() -> Status {
    if (request->path().empty()) return InvalidArgumentError("path is empty; name a model file");
    const ModelSpec spec{request->name(), request->version().empty() ? "1" : request->version(),
                         request->path()};
    CPFLOC_RETURN_IF_ERROR(state_.models->Load(spec));
    return FillStatusOf(*state_.models, spec.name, response);
  });
}

grpc::ServerUnaryReactor* ModelAdminService::UnloadModel(grpc::CallbackServerContext* context,
                                                         const v1::UnloadModelRequest* request,
                                                         v1::UnloadModelResponse* response) {
  return RunOnAdminPool(state_, context, [this, request, response]() -> Status {
    const auto timeout = request->drain_timeout_ms() > 0
                             ? std::chrono::milliseconds(request->drain_timeout_ms())
                             : state_.drain_timeout;
    CPFLOC_ASSIGN_OR_RETURN(const bool drained, state_.models->Unload(request->name(), timeout));
    response->set_name(request->name());
    response->set_drained(drained);
    return Status::Ok();
  });
}

grpc::ServerUnaryReactor* ModelAdminService::ReloadModel(grpc::CallbackServerContext* context,
                                                         const v1::ReloadModelRequest* request,
                                                         v1::ModelStatus* response) {
  return RunOnAdminPool(state_, context, [this, request, response]() -> Status {
    CPFLOC_RETURN_IF_ERROR(state_.models->Reload(request->name(), request->path(), request->version()));
    return FillStatusOf(*state_.models, request->name(), response);
  });
}

}  // namespace cpfloc::server
