#include "server/localization_service.h"

#include <spdlog/spdlog.h>

#include <optional>

#include "cpfloc/transport.h"
#include "server/grpc_status.h"
#include "server/raw_unary.h"
#include "server/request_parsing.h"
#include "util/timer.h"
#include "util/untrusted_text.h"

namespace cpfloc::server {
namespace {

using Clock = std::chrono::steady_clock;

double MsSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

const char* CodeName(grpc::StatusCode code) {
  return StatusCodeName(static_cast<StatusCode>(static_cast<int>(code)));
}

size_t NumKeypoints(const v1::LocalizeRequest& request) {
  return request.keypoints_xy_size() > 0 ? request.keypoints_xy_size() / 2
                                         : request.keypoints_f32().size() / 8;
}

// Results of unknown models share one label so that arbitrary names cannot blow up the metrics.
constexpr const char* kUnknownModelLabel = "_unknown";

grpc::Status SerializeLocalizeResponse(const v1::LocalizeResponse& response, grpc::ByteBuffer* out) {
  bool own_buffer = false;
  return grpc::SerializationTraits<v1::LocalizeResponse>::Serialize(response, out, &own_buffer);
}

grpc::Status UnparseableStatus(const std::string& what, size_t bytes) {
  return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                      "cannot parse cpfloc.v1.LocalizeRequest from " + what + " (" +
                          std::to_string(bytes) + " bytes)");
}

}  // namespace

// Frames of one stream are answered one after the other, which keeps them in order. The
// reactor can be finished from two sides: its own callbacks and the drain (another thread), so
// Finish goes through FinishOnce under `mutex_`.
class LocalizeStreamReactor final : public grpc::ServerBidiReactor<grpc::ByteBuffer, grpc::ByteBuffer> {
 public:
  LocalizeStreamReactor(LocalizationService* service, grpc::CallbackServerContext* context)
      : service_(service), context_(context) {
    service_->AddStream(this);  // before anything can finish the stream: OnDone removes it
    // The credentials are the call's: checked once, for every frame of the stream.
    auto caller = service_->Authorize(*context, "Localization.LocalizeStream");
    if (!caller.ok()) {
      FinishOnce(ToGrpcStatus(caller.status()));
      return;
    }
    caller_ = std::move(caller).value();
    StartReading();
  }

  void OnReadDone(bool ok) override {
    if (!ok) {  // the client closed its side (or the call ended)
      FinishOnce(grpc::Status::OK);
      return;
    }
    {
      std::lock_guard lock(mutex_);
      reading_ = false;
      if (finished_) return;
    }
    service_->MarkArrival();
    ++frame_;
    request_.Clear();
    if (!ParseLocalizeRequest(request_bytes_, &request_)) {
      const grpc::Status status = UnparseableStatus("frame " + std::to_string(frame_) + " of the stream",
                                                    request_bytes_.Length());
      service_->RecordRejected(status, "stream frame " + std::to_string(frame_));
      FinishOnce(status);
      return;
    }
    request_bytes_.Clear();
    if (service_->draining()) {
      FinishOnce(ShuttingDownStatus());
      return;
    }
    accepted_ = Clock::now();
    response_.Clear();
    auto ticket = service_->state().in_flight->Admit(caller_.client_key, caller_.name);
    if (!ticket.ok()) {
      const grpc::Status refused = ToGrpcStatus(ticket.status());
      service_->RecordRefused(request_, refused);
      FinishOnce(refused);
      return;
    }
    ticket_ = std::move(ticket).value();
    model_ = service_->AcquireModel(*context_, request_);
    if (!service_->state().workers->TrySubmit([this] { Run(); })) {
      model_.reset();
      ticket_.reset();
      const grpc::Status refused(grpc::StatusCode::RESOURCE_EXHAUSTED,
                                 "the server's work queue is full; retry later");
      service_->RecordRefused(request_, refused);
      FinishOnce(refused);
    }
  }

  void OnWriteDone(bool ok) override {
    if (!ok) {
      FinishOnce(grpc::Status(grpc::StatusCode::CANCELLED, "the stream was closed"));
      return;
    }
    StartReading();  // a draining server ends the stream here, after the frame it computed
  }

  void OnDone() override {
    service_->RemoveStream(this);
    delete this;
  }

  // The drain: ends the stream now if it is waiting for the client's next frame. A stream
  // computing a frame ends after answering it (OnWriteDone).
  // (The caller holds the service's stream list, which OnDone must take before it deletes this.)
  void FinishIfIdle() {
    {
      std::lock_guard lock(mutex_);
      if (!reading_ || finished_) return;
      finished_ = true;
    }
    Finish(ShuttingDownStatus());  // the pending read keeps the reactor alive until it fails
  }

 private:
  // Finish() schedules OnDone, which deletes this reactor, on another thread as soon as no
  // operation is pending: so Finish is called after the lock is released (ThreadSanitizer caught
  // the unlock of a deleted mutex_), and nothing of the reactor is touched after it.
  void StartReading() {
    {
      std::lock_guard lock(mutex_);
      if (finished_) return;
      // Checked under the lock: a drain that began after this check finds the stream reading.
      if (!service_->draining()) {
        reading_ = true;
        // Under the lock, so that a drain finds the read already pending (it keeps the reactor
        // alive). gRPC never runs OnReadDone inside StartRead, so this cannot deadlock.
        StartRead(&request_bytes_);
        return;
      }
      finished_ = true;
    }
    Finish(ShuttingDownStatus());
  }

  void FinishOnce(const grpc::Status& status) {
    {
      std::lock_guard lock(mutex_);
      if (finished_) return;
      finished_ = true;
    }
    Finish(status);
  }

  void Run() {
    const grpc::Status status =
        service_->Process(context_, request_, std::move(*model_), &response_, accepted_, &prior_state_);
    model_.reset();
    ticket_.reset();  // before the answer: the client may send its next frame at once
    if (!status.ok()) {
      FinishOnce(status);
      return;
    }
    response_bytes_.Clear();  // the previous frame's answer (gRPC serializes into an empty buffer only)
    const grpc::Status serialized = SerializeLocalizeResponse(response_, &response_bytes_);
    if (!serialized.ok()) {
      FinishOnce(serialized);
      return;
    }
    StartWrite(&response_bytes_);
  }

  LocalizationService* service_;
  grpc::CallbackServerContext* context_;
  grpc::ByteBuffer request_bytes_;
  grpc::ByteBuffer response_bytes_;
  v1::LocalizeRequest request_;
  v1::LocalizeResponse response_;
  std::optional<StatusOr<ModelManager::Handle>> model_;  // from accept until computed
  ClientInFlightLimiter::Ticket ticket_;                 // likewise
  Caller caller_;
  StreamPriorState prior_state_;  // frames run one at a time: no lock
  Clock::time_point accepted_;
  size_t frame_ = 0;  // 1 = the first frame
  std::mutex mutex_;
  bool reading_ = false;   // a read is pending: the stream is idle
  bool finished_ = false;  // Finish was called
};

namespace {

// What a unary call keeps between the handler and the worker.
// What a unary call keeps between the handler and the worker: the request, its answer, and
// from its acceptance until it is computed the model version and the client's in-flight slot.
struct UnaryCall {
  v1::LocalizeRequest request;
  v1::LocalizeResponse response;
  StatusOr<ModelManager::Handle> model = UnavailableError("not acquired");
  ClientInFlightLimiter::Ticket ticket;
};

}  // namespace

void FillModelStatus(const ModelStatusInfo& info, bool with_path, v1::ModelStatus* out) {
  out->set_name(info.spec.name);
  out->set_version(info.spec.version);
  switch (info.state) {
    case ModelState::kLoading: out->set_state(v1::MODEL_STATE_LOADING); break;
    case ModelState::kReady: out->set_state(v1::MODEL_STATE_READY); break;
    case ModelState::kUnloading: out->set_state(v1::MODEL_STATE_UNLOADING); break;
    case ModelState::kFailed: out->set_state(v1::MODEL_STATE_FAILED); break;
  }
  if (with_path) out->set_path(info.spec.path);
  out->set_file_bytes(info.file_bytes);
  out->set_derived_bytes(info.derived_bytes);
  out->set_num_points(info.num_points);
  out->set_num_images(info.num_images);
  out->set_num_words(info.num_words);
  out->set_num_entries(info.num_entries);
  out->set_load_ms(info.load_ms);
  out->set_loaded_unix_ms(info.loaded_unix_ms);
  out->set_error(info.error);
  out->set_requests_in_flight(info.requests_in_flight);
}

grpc::Status ShuttingDownStatus() {
  return grpc::Status(grpc::StatusCode::UNAVAILABLE,
                      "the server is shutting down; retry (another replica or after the restart)");
}

grpc::ServerUnaryReactor* LocalizationService::Localize(grpc::CallbackServerContext* context,
                                                        const grpc::ByteBuffer* request_bytes,
                                                        grpc::ByteBuffer* response_bytes) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  const Clock::time_point accepted = Clock::now();
  MarkArrival();
  if (draining()) {
    RecordRejected(ShuttingDownStatus(), "Localize");
    reactor->Finish(ShuttingDownStatus());
    return reactor;
  }
  auto call = std::make_shared<UnaryCall>();
  if (!ParseLocalizeRequest(*request_bytes, &call->request)) {
    const grpc::Status status = UnparseableStatus("the Localize request", request_bytes->Length());
    RecordRejected(status, "Localize");
    reactor->Finish(status);
    return reactor;
  }
  auto caller = Authorize(*context, "Localization.Localize");
  auto ticket = caller.ok() ? state_.in_flight->Admit(caller->client_key, caller->name)
                            : StatusOr<ClientInFlightLimiter::Ticket>(caller.status());
  if (!ticket.ok()) {
    const grpc::Status refused = ToGrpcStatus(ticket.status());
    RecordRefused(call->request, refused);
    reactor->Finish(refused);
    return reactor;
  }
  call->ticket = std::move(ticket).value();
  call->model = AcquireModel(*context, call->request);
  CallStarted();
  const bool submitted = state_.workers->TrySubmit([=, this] {
    grpc::Status status = Process(context, call->request, std::move(call->model), &call->response, accepted);
    call->ticket.reset();  // before the answer: the client may send its next request at once
    if (status.ok()) status = SerializeLocalizeResponse(call->response, response_bytes);
    reactor->Finish(status);
    CallEnded();
  });
  if (!submitted) {
    call->ticket.reset();
    const grpc::Status refused(grpc::StatusCode::RESOURCE_EXHAUSTED,
                               "the server's work queue is full (" +
                                   std::to_string(state_.workers->threads()) + " workers + " +
                                   std::to_string(state_.workers->queue_limit()) +
                                   " queued); retry later");
    RecordRefused(call->request, refused);
    reactor->Finish(refused);
    CallEnded();
  }
  return reactor;
}

grpc::ServerBidiReactor<grpc::ByteBuffer, grpc::ByteBuffer>* LocalizationService::LocalizeStream(
    grpc::CallbackServerContext* context) {
  return new LocalizeStreamReactor(this, context);
}

StatusOr<Caller> LocalizationService::Authorize(const grpc::CallbackServerContext& context,
                                                std::string_view call) const {
  return state_.access->Authorize(context, Listener::kPublic, Role::kLocalize, call);
}

void LocalizationService::AddStream(LocalizeStreamReactor* stream) {
  MarkArrival();
  std::lock_guard lock(streams_mutex_);
  streams_.insert(stream);
  CallStarted();
}

void LocalizationService::RemoveStream(LocalizeStreamReactor* stream) {
  std::lock_guard lock(streams_mutex_);
  streams_.erase(stream);
  CallEnded();
}

void LocalizationService::BeginDrain() {
  draining_.store(true, std::memory_order_release);
  // Under the lock a stream cannot reach OnDone (and be deleted) while it is being finished.
  std::lock_guard lock(streams_mutex_);
  for (LocalizeStreamReactor* stream : streams_) stream->FinishIfIdle();
}

void LocalizationService::RecordRejected(const grpc::Status& status, const std::string& what) {
  state_.metrics->RecordRequest(kUnknownModelLabel, CodeName(status.error_code()), 0.0);
  spdlog::warn("{} refused: status={} error={}", what, CodeName(status.error_code()), status.error_message());
}

Status CheckRoutedModel(const grpc::ServerContextBase& context, std::string_view model) {
  const auto& metadata = context.client_metadata();
  const auto [first, last] = metadata.equal_range(transport::kModelMetadataKey);
  for (auto it = first; it != last; ++it) {
    const std::string_view routed(it->second.data(), it->second.size());
    if (routed != model) {
      return InvalidArgumentError(std::string("the call's ") + transport::kModelMetadataKey + " metadata is '" +
                                  EchoUntrusted(routed) + "' but the request's model is '" +
                                  EchoUntrusted(model) +
                                  "'; a proxy routes by the metadata, so they must name the same model");
    }
  }
  return Status::Ok();
}

StatusOr<ModelManager::Handle> LocalizationService::AcquireModel(
    const grpc::CallbackServerContext& context, const v1::LocalizeRequest& request) const {
  if (request.model().empty()) return InvalidArgumentError("model is empty; name a served model");
  CPFLOC_RETURN_IF_ERROR(CheckModelName("model", request.model()));
  CPFLOC_RETURN_IF_ERROR(CheckRoutedModel(context, request.model()));
  if (!request.model_version().empty()) {
    CPFLOC_RETURN_IF_ERROR(CheckVersionLabel("model_version", request.model_version()));
  }
  CPFLOC_RETURN_IF_ERROR(CheckRequestId(request.request_id()));
  return state_.models->Acquire(request.model(), request.model_version());
}

void LocalizationService::RecordRefused(const v1::LocalizeRequest& request,
                                        const grpc::Status& status) {
  const auto known = state_.models->Get(request.model());  // not a handle: it would count in flight
  const std::string label = known.ok() && known->serving ? request.model() : kUnknownModelLabel;
  state_.metrics->RecordRequest(label, CodeName(status.error_code()), 0.0);
  spdlog::warn("request id={} model={} features={} status={} queue_depth={} error={}",
               EchoUntrusted(request.request_id()), EchoUntrusted(request.model()),
               NumKeypoints(request), CodeName(status.error_code()), state_.workers->queue_depth(),
               status.error_message());
}

grpc::Status LocalizationService::Process(grpc::CallbackServerContext* context,
                                          const v1::LocalizeRequest& request,
                                          StatusOr<ModelManager::Handle> handle_argument,
                                          v1::LocalizeResponse* response,
                                          Clock::time_point accepted,
                                          StreamPriorState* stream) {
  // A local, not the parameter: the caller may destroy a parameter only after Finish(), and
  // the version must be released before the client can see the answer.
  StatusOr<ModelManager::Handle> model_handle = std::move(handle_argument);
  const double queue_ms = MsSince(accepted);
  const Clock::time_point started = Clock::now();
  const double started_cpu_ms = ThreadCpuMs();
  std::string label = kUnknownModelLabel;
  std::string version;
  size_t inliers = 0;
  bool localized = false;

  if (model_handle.ok()) {
    label = (*model_handle)->spec.name;
    version = (*model_handle)->spec.version;
  }
  grpc::Status status = [&]() -> grpc::Status {
    // Expired or abandoned work is not started.
    if (std::chrono::system_clock::now() >= context->deadline()) {
      return grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                          "the deadline passed after " + std::to_string(queue_ms) +
                              " ms in the queue, before the request started");
    }
    if (context->IsCancelled()) {
      return grpc::Status(grpc::StatusCode::CANCELLED, "the call was cancelled before it started");
    }
    if (!model_handle.ok()) return ToGrpcStatus(model_handle.status());
    // The handle keeps this version mapped until the request is done, whatever reloads happen.
    const LoadedModel& model = **model_handle;
    ConvertedRequest converted;
    const Status valid = ConvertRequest(request, model.localizer->options(), state_.limits, &converted);
    if (!valid.ok()) return ToGrpcStatus(valid);
    // The server, not the client, decides how many threads a query gets: with nothing queued,
    // this request and the idle workers' cores, up to intra_query_threads.
    converted.options.intra_query_threads =
        IntraQueryThreads(state_.intra_query_threads, state_.workers->threads(),
                          state_.workers->running(), state_.workers->queue_depth());
    bool prior_from_stream = false;
    if (stream != nullptr) {
      if (request.reset_stream_prior()) stream->Reset();
      if (converted.query.prior == nullptr && !model.localizer->model().image_centre_index().empty()) {
        if (auto prior = stream->PriorFor(model.spec.name, request.timestamp_s(), accepted,
                                          converted.options.prior)) {
          converted.prior = *prior;
          converted.query.prior = &converted.prior;
          prior_from_stream = true;
        }
      }
    }
    auto result = model.localizer->Localize(converted.query, converted.options);
    if (!result.ok()) return ToGrpcStatus(result.status());
    if (stream != nullptr && result->success) {
      stream->Record(model.spec.name,
                     {result->camera_center.x(), result->camera_center.y(), result->camera_center.z()},
                     request.timestamp_s(), accepted);
    }
    if (std::chrono::system_clock::now() >= context->deadline()) {
      return grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                          "the deadline passed while the request was computed");
    }
    FillResponse(*result, request.return_inliers(), response);
    if (converted.query.prior != nullptr) {
      response->mutable_diagnostics()->set_prior_from_stream(prior_from_stream);
      response->mutable_diagnostics()->set_prior_radius_m(converted.prior.radius_m);
    }
    response->set_request_id(request.request_id());
    response->set_model(model.spec.name);
    response->set_model_version(model.spec.version);
    inliers = result->num_inliers;
    localized = result->success;
    return grpc::Status::OK;
  }();

  const double compute_ms = MsSince(started);
  const double worker_cpu_ms = ThreadCpuMs() - started_cpu_ms;
  const double total_ms = MsSince(accepted);
  if (status.ok()) {
    v1::ServerTimings* timings = response->mutable_timings();
    timings->set_queue_wait_ms(queue_ms);
    timings->set_compute_ms(compute_ms);
    timings->set_total_ms(total_ms);
    state_.metrics->RecordLocalized(label, localized);
  }
  state_.metrics->RecordRequest(label, CodeName(status.error_code()), total_ms / 1000.0);
  const auto level = status.ok() ? spdlog::level::info : spdlog::level::warn;
  spdlog::log(level,
              "request id={} model={} version={} features={} success={} inliers={} "
              "latency_ms={:.2f} queue_ms={:.2f} compute_ms={:.2f} worker_cpu_ms={:.2f} status={}{}{}",
              EchoUntrusted(request.request_id()), EchoUntrusted(request.model()), version,
              NumKeypoints(request), localized,
              inliers, total_ms, queue_ms, compute_ms, worker_cpu_ms, CodeName(status.error_code()),
              status.ok() ? "" : " error=", status.error_message());
  return status;
}

void FillModelList(const ModelManager& models, bool with_paths, v1::ListModelsResponse* out) {
  for (const ModelStatusInfo& info : models.List()) FillModelStatus(info, with_paths, out->add_models());
}

grpc::ServerUnaryReactor* LocalizationService::ListModels(grpc::CallbackServerContext* context,
                                                          const grpc::ByteBuffer* request_bytes,
                                                          grpc::ByteBuffer* response_bytes) {
  return HandleRawUnary<v1::ListModelsRequest, v1::ListModelsResponse>(
      context, request_bytes, response_bytes, "ListModels",
      [&](const v1::ListModelsRequest&, v1::ListModelsResponse* response) -> Status {
        CPFLOC_ASSIGN_OR_RETURN(const Caller caller, Authorize(*context, "Localization.ListModels"));
        FillModelList(*state_.models, caller.is_admin(), response);  // host paths only to admins
        return Status::Ok();
      });
}

grpc::ServerUnaryReactor* LocalizationService::GetModelStatus(
    grpc::CallbackServerContext* context, const grpc::ByteBuffer* request_bytes,
    grpc::ByteBuffer* response_bytes) {
  return HandleRawUnary<v1::GetModelStatusRequest, v1::ModelStatus>(
      context, request_bytes, response_bytes, "GetModelStatus",
      [&](const v1::GetModelStatusRequest& request, v1::ModelStatus* response) -> Status {
        CPFLOC_ASSIGN_OR_RETURN(const Caller caller, Authorize(*context, "Localization.GetModelStatus"));
        CPFLOC_RETURN_IF_ERROR(CheckModelName("model", request.model()));
        CPFLOC_RETURN_IF_ERROR(CheckRoutedModel(*context, request.model()));
        CPFLOC_ASSIGN_OR_RETURN(const ModelStatusInfo info, state_.models->Get(request.model()));
        FillModelStatus(info, caller.is_admin(), response);
        return Status::Ok();
      });
}

}  // namespace cpfloc::server
