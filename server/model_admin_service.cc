#include "server/model_admin_service.h"

#include <spdlog/spdlog.h>

#include "server/grpc_status.h"
#include "server/localization_service.h"
#include "util/untrusted_text.h"

namespace cpfloc::server {
namespace {

// Authorizes the call (the admin role, on the admin listener), then runs `work` (returning the
// call's status) on the admin pool and finishes the call with it.
template <typename Work>
grpc::ServerUnaryReactor* RunOnAdminPool(const ServingState& state,
                                         grpc::CallbackServerContext* context,
                                         std::string_view call, Work work) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  auto caller = state.access->Authorize(*context, Listener::kAdmin, Role::kAdmin, call);
  if (!caller.ok()) {
    reactor->Finish(ToGrpcStatus(caller.status()));
    return reactor;
  }
  const std::string who = caller->name;
  if (!state.admin->TrySubmit([reactor, work, who] { reactor->Finish(ToGrpcStatus(work(who))); })) {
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
                                                       const v1::LoadModelRequest* request,
                                                       v1::ModelStatus* response) {
  return RunOnAdminPool(state_, context, "ModelAdmin.LoadModel",
                        [this, request, response](const std::string& who) -> Status {
    CPFLOC_RETURN_IF_ERROR(CheckModelName("name", request->name()));
    if (!request->version().empty()) CPFLOC_RETURN_IF_ERROR(CheckVersionLabel("version", request->version()));
    if (request->path().empty()) return InvalidArgumentError("path is empty; name a model file");
    const ModelSpec spec{request->name(), request->version().empty() ? "1" : request->version(),
                         request->path(), ModelOrigin::kAdmin};
    spdlog::info("admin: {} loads model {} version {} from {}", who, spec.name, spec.version,
                 EchoUntrusted(spec.path, 1024));
    CPFLOC_RETURN_IF_ERROR(state_.models->Load(spec));
    return FillStatusOf(*state_.models, spec.name, response);
  });
}

grpc::ServerUnaryReactor* ModelAdminService::UnloadModel(grpc::CallbackServerContext* context,
                                                         const v1::UnloadModelRequest* request,
                                                         v1::UnloadModelResponse* response) {
  return RunOnAdminPool(state_, context, "ModelAdmin.UnloadModel",
                        [this, request, response](const std::string& who) -> Status {
    CPFLOC_RETURN_IF_ERROR(CheckModelName("name", request->name()));
    spdlog::info("admin: {} unloads model {}", who, request->name());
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
  return RunOnAdminPool(state_, context, "ModelAdmin.ReloadModel",
                        [this, request, response](const std::string& who) -> Status {
    CPFLOC_RETURN_IF_ERROR(CheckModelName("name", request->name()));
    if (!request->version().empty()) CPFLOC_RETURN_IF_ERROR(CheckVersionLabel("version", request->version()));
    spdlog::info("admin: {} reloads model {}{}{}", who, request->name(),
                 request->path().empty() ? "" : " from ", EchoUntrusted(request->path(), 1024));
    CPFLOC_RETURN_IF_ERROR(state_.models->Reload(request->name(), request->path(),
                                                 request->version(), ModelOrigin::kAdmin));
    return FillStatusOf(*state_.models, request->name(), response);
  });
}

grpc::ServerUnaryReactor* ModelAdminService::ListModels(grpc::CallbackServerContext* context,
                                                        const v1::ListModelsRequest*,
                                                        v1::ListModelsResponse* response) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  auto caller = state_.access->Authorize(*context, Listener::kAdmin, Role::kAdmin, "ModelAdmin.ListModels");
  if (caller.ok()) FillModelList(*state_.models, /*with_paths=*/true, response);
  reactor->Finish(ToGrpcStatus(caller.status()));
  return reactor;
}

}  // namespace cpfloc::server
