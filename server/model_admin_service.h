// cpfloc.v1.ModelAdmin on the admin listener: load / unload / reload at run time, and the model
// list with paths. Every call needs the admin role (access_control.h); the paths it gives must
// resolve inside admin.allowed_roots (model_roots.h). Opening a model and waiting for a drain
// take a while, so they run on the admin pool rather than on gRPC's callback threads.
#pragma once

#include "cpfloc/v1/localization.grpc.pb.h"
#include "server/serving_state.h"

namespace cpfloc::server {

// Every method takes its bytes raw and parses them bounded (raw_unary.h).
using ModelAdminServiceBase = v1::ModelAdmin::WithRawCallbackMethod_LoadModel<
    v1::ModelAdmin::WithRawCallbackMethod_UnloadModel<v1::ModelAdmin::WithRawCallbackMethod_ReloadModel<
        v1::ModelAdmin::WithRawCallbackMethod_ListModels<v1::ModelAdmin::Service>>>>;

class ModelAdminService final : public ModelAdminServiceBase {
 public:
  explicit ModelAdminService(ServingState state) : state_(state) {}

  // LoadModelRequest -> ModelStatus, UnloadModelRequest -> UnloadModelResponse,
  // ReloadModelRequest -> ModelStatus, ListModelsRequest -> ListModelsResponse.
  grpc::ServerUnaryReactor* LoadModel(grpc::CallbackServerContext* context,
                                      const grpc::ByteBuffer* request,
                                      grpc::ByteBuffer* response) override;
  grpc::ServerUnaryReactor* UnloadModel(grpc::CallbackServerContext* context,
                                        const grpc::ByteBuffer* request,
                                        grpc::ByteBuffer* response) override;
  grpc::ServerUnaryReactor* ReloadModel(grpc::CallbackServerContext* context,
                                        const grpc::ByteBuffer* request,
                                        grpc::ByteBuffer* response) override;
  grpc::ServerUnaryReactor* ListModels(grpc::CallbackServerContext* context,
                                       const grpc::ByteBuffer* request,
                                       grpc::ByteBuffer* response) override;

 private:
  ServingState state_;
};

}  // namespace cpfloc::server
