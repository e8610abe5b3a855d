// cpfloc.v1.ModelAdmin on the admin listener: load / unload / reload at run time, and the model
// list with paths. Every call needs the admin role (access_control.h); the paths it gives must
// resolve inside admin.allowed_roots (model_roots.h). Opening a model and waiting for a drain
// take a while, so they run on the admin pool rather than on gRPC's callback threads.
#pragma once

#include "cpfloc/v1/localization.grpc.pb.h"
#include "server/serving_state.h"

namespace cpfloc::server {

class ModelAdminService final : public v1::ModelAdmin::CallbackService {
 public:
  explicit ModelAdminService(ServingState state) : state_(state) {}

  grpc::ServerUnaryReactor* LoadModel(grpc::CallbackServerContext* context,
                                      const v1::LoadModelRequest* request,
                                      v1::ModelStatus* response) override;
  grpc::ServerUnaryReactor* UnloadModel(grpc::CallbackServerContext* context,
                                        const v1::UnloadModelRequest* request,
                                        v1::UnloadModelResponse* response) override;
  grpc::ServerUnaryReactor* ReloadModel(grpc::CallbackServerContext* context,
                                        const v1::ReloadModelRequest* request,
                                        v1::ModelStatus* response) override;
  grpc::ServerUnaryReactor* ListModels(grpc::CallbackServerContext* context,
                                       const v1::ListModelsRequest* request,
                                       v1::ListModelsResponse* response) override;

 private:
  ServingState state_;
};

}  // namespace cpfloc::server
