#include "client/localization_client.h"

#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>

#include <algorithm>
#include <chrono>
#include <fstream>
#include <random>
#include <sstream>
#include <thread>

#include "client/request_conversion.h"
#include "client/retry_policy.h"
#include "cpfloc/transport.h"
#include "cpfloc/v1/localization.grpc.pb.h"

namespace cpfloc::client {

std::string GrpcCodeName(int code) {
  static const char* const kNames[] = {
      "OK",        "CANCELLED",          "UNKNOWN",           "INVALID_ARGUMENT", "DEADLINE_EXCEEDED",
      "NOT_FOUND", "ALREADY_EXISTS",     "PERMISSION_DENIED", "RESOURCE_EXHAUSTED",
      "FAILED_PRECONDITION",             "ABORTED",           "OUT_OF_RANGE",     "UNIMPLEMENTED",
      "INTERNAL",  "UNAVAILABLE",        "DATA_LOSS",         "UNAUTHENTICATED"};
  if (code >= 0 && code < static_cast<int>(std::size(kNames))) return kNames[code];
  return "CODE_" + std::to_string(code);
}

namespace {

using Clock = std::chrono::steady_clock;

double MillisecondsSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

// The gRPC code kept as the Status code (the numbering is shared); the message says where and
// how often it was tried, and names the code for codes cpfloc::StatusCode has no name for.
Status FromGrpc(const grpc::Status& status, const std::string& call, const ConnectionOptions& options,
                uint32_t attempts) {
  const int code = static_cast<int>(status.error_code());
  std::ostringstream message;
  message << call << " on server '" << options.target << "'";
  if (attempts > 1) message << " (" << attempts << " attempts)";
  message << ": ";
  const std::string name = GrpcCodeName(code);
  if (std::string(StatusCodeName(static_cast<StatusCode>(code))) != name) message << name << ": ";
  message << status.error_message();
  if (status.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED) {
    message << " (deadline " << options.deadline_seconds << " s per attempt; raise --deadline)";
  }
  return Status(static_cast<StatusCode>(code), message.str());
}

std::chrono::system_clock::time_point DeadlineFromNow(double seconds) {
  return std::chrono::system_clock::now() +
         std::chrono::duration_cast<std::chrono::system_clock::duration>(std::chrono::duration<double>(seconds));
}

// Sleeps `seconds` in short steps; false when `stop` was raised meanwhile.
bool SleepUnlessStopped(double seconds, const std::atomic<bool>* stop) {
  const auto until = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  while (Clock::now() < until) {
    if (stop != nullptr && stop->load(std::memory_order_relaxed)) return false;
    std::this_thread::sleep_until(std::min(until, Clock::now() + std::chrono::milliseconds(10)));
  }
  return stop == nullptr || !stop->load(std::memory_order_relaxed);
}

// Waits up to `seconds` for the channel to become READY, in short steps; false when `stop` was
// raised meanwhile.
bool WaitForConnectionUnlessStopped(grpc::Channel& channel, double seconds, const std::atomic<bool>* stop) {
  const auto until = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  while (Clock::now() < until) {
    if (stop != nullptr && stop->load(std::memory_order_relaxed)) return false;
    const auto step = std::min(until - Clock::now(), std::chrono::duration_cast<Clock::duration>(std::chrono::milliseconds(20)));
    if (channel.WaitForConnected(std::chrono::system_clock::now() +
                                 std::chrono::duration_cast<std::chrono::system_clock::duration>(step))) {
      return true;
    }
  }
  return stop == nullptr || !stop->load(std::memory_order_relaxed);
}

double UnitRandom() {
  thread_local std::mt19937_64 engine{std::random_device{}()};
  return std::uniform_real_distribution<double>(0.0, 1.0)(engine);
}

}  // namespace

// One reference-counted slice: every send of the request shares it.
struct WireRequest {
  grpc::Slice bytes;
};

namespace {

constexpr const char* kLocalizeMethod = "/cpfloc.v1.Localization/Localize";
constexpr const char* kLocalizeStreamMethod = "/cpfloc.v1.Localization/LocalizeStream";

// The request's bytes followed by a serialized message holding only `request_id`: protobuf
// merges concatenated messages (the last value of a field wins), so the server reads the
// prepared request with this id, and the ~1 MB of features are neither copied nor serialized.
grpc::ByteBuffer WithRequestId(const WireRequest& wire, const std::string& request_id) {
  if (request_id.empty()) {
    grpc::Slice shared = wire.bytes;
    return grpc::ByteBuffer(&shared, 1);
  }
  v1::LocalizeRequest id_only;
  id_only.set_request_id(request_id);
  grpc::Slice slices[2] = {wire.bytes, grpc::Slice(id_only.SerializeAsString())};
  return grpc::ByteBuffer(slices, 2);
}

// Ends a completion queue whose operations are all done: gRPC requires it drained before it is
// destroyed.
void ShutdownAndDrain(grpc::CompletionQueue& queue) {
  queue.Shutdown();
  void* tag = nullptr;
  bool ok = false;
  while (queue.Next(&tag, &ok)) {
  }
}

// False when the server's bytes are not a LocalizeResponse.
bool ParseLocalizeResponse(grpc::ByteBuffer& reply, v1::LocalizeResponse* response) {
  return grpc::SerializationTraits<v1::LocalizeResponse>::Deserialize(&reply, response).ok();
}

// The bearer token of --token-file: its first line, without surrounding blanks.
StatusOr<std::string> ReadTokenFile(const std::string& path) {
  std::ifstream in(path);
  std::string token;
  if (!in || !std::getline(in, token)) return NotFoundError("--token-file '" + path + "' cannot be read");
  while (!token.empty() && (token.back() == '\r' || token.back() == ' ' || token.back() == '\t')) token.pop_back();
  while (!token.empty() && (token.front() == ' ' || token.front() == '\t')) token.erase(token.begin());
  const bool printable = std::all_of(token.begin(), token.end(), [](char c) { return c > 0x20 && c < 0x7f; });
  if (token.empty() || !printable) {
    return InvalidArgumentError("--token-file '" + path +
                                "': the first line must be the token (visible ASCII, no spaces)");
  }
  return token;
}

}  // namespace

struct LocalizationClient::Impl {
  ConnectionOptions options;
  std::string token;  // empty: no authorization metadata
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<v1::Localization::Stub> stub;
  std::unique_ptr<v1::ModelAdmin::Stub> admin_stub;
  std::unique_ptr<grpc::GenericStub> generic_stub;  // Localize with pre-serialized requests

  // The credentials of every call, and the model a Localization call is about: a proxy routes
  // the call by it (transport::kModelMetadataKey) to a replica serving that model.
  void AddMetadata(grpc::ClientContext* context, const std::string& model = "") const {
    if (!token.empty()) context->AddMetadata("authorization", "Bearer " + token);
    if (!model.empty()) context->AddMetadata(transport::kModelMetadataKey, model);
  }

  // Runs `call(context)` once, with the deadline and the credentials (ModelAdmin calls).
  template <typename Call>
  grpc::Status Once(Call&& call) const {
    grpc::ClientContext context;
    context.set_deadline(DeadlineFromNow(options.deadline_seconds));
    AddMetadata(&context);
    return call(&context);
  }

  // A ModelAdmin call answering a ModelStatus (LoadModel, ReloadModel), once.
  template <typename Request>
  StatusOr<ModelInfo> ModelStatusCall(const std::string& call, const Request& request,
                                      grpc::Status (v1::ModelAdmin::Stub::*method)(grpc::ClientContext*, const Request&,
                                                                                   v1::ModelStatus*)) const {
    v1::ModelStatus response;
    const grpc::Status status =
        Once([&](grpc::ClientContext* context) { return (admin_stub.get()->*method)(context, request, &response); });
    if (!status.ok()) return FromGrpc(status, call + " of model '" + request.name() + "'", options, 1);
    return FromModelStatus(response);
  }

  // A blocking unary Localize of already serialized bytes (what the typed stub does after
  // serializing).
  grpc::Status LocalizeBytes(grpc::ClientContext* context, const grpc::ByteBuffer& request,
                             v1::LocalizeResponse* response) const {
    grpc::CompletionQueue queue;
    grpc::ByteBuffer reply;
    grpc::Status status;
    auto call = generic_stub->PrepareUnaryCall(context, kLocalizeMethod, request, &queue);
    call->StartCall();
    call->Finish(&reply, &status, call.get());
    void* tag = nullptr;
    bool ok = false;
    queue.Next(&tag, &ok);
    ShutdownAndDrain(queue);
    if (status.ok() && !ParseLocalizeResponse(reply, response)) {
      return grpc::Status(grpc::StatusCode::INTERNAL, "the server's LocalizeResponse does not parse");
    }
    return status;
  }

  // Runs `call(context)` with a fresh context and deadline per attempt, retrying transient codes;
  // `model` (empty: none) goes with every attempt as the routing metadata.
  template <typename Call>
  grpc::Status WithRetries(const std::string& model, Call&& call, uint32_t* attempts, double* latency_ms,
                           const std::atomic<bool>* stop) const {
    grpc::Status status;
    for (uint32_t attempt = 1;; ++attempt) {
      grpc::ClientContext context;
      context.set_deadline(DeadlineFromNow(options.deadline_seconds));
      AddMetadata(&context, model);
      const auto start = Clock::now();
      status = call(&context);
      if (latency_ms != nullptr) *latency_ms = MillisecondsSince(start);
      *attempts = attempt;
      const auto code = static_cast<StatusCode>(status.error_code());
      const bool broken = IsBrokenStream(code, status.error_message());
      if (status.ok() || !(IsRetryable(code) || broken) || attempt >= options.max_attempts) {
        return status;
      }
      const double backoff = BackoffSeconds(options, attempt, UnitRandom());
      if (status.error_code() == grpc::StatusCode::UNAVAILABLE || broken) {
        // A channel in TRANSIENT_FAILURE fails calls at once without reconnecting; ask it to
        // connect and spend the backoff waiting for it (returns early once it is READY).
        channel->GetState(/*try_to_connect=*/true);
        if (!WaitForConnectionUnlessStopped(*channel, backoff, stop)) return status;
      } else if (!SleepUnlessStopped(backoff, stop)) {
        return status;
      }
    }
  }
};

LocalizationClient::LocalizationClient(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
LocalizationClient::~LocalizationClient() = default;

StatusOr<std::unique_ptr<LocalizationClient>> LocalizationClient::Create(const ConnectionOptions& options) {
  CPFLOC_RETURN_IF_ERROR(options.Validate());
  std::shared_ptr<grpc::ChannelCredentials> credentials;
  grpc::ChannelArguments args;
  if (options.uses_tls()) {
    grpc::SslCredentialsOptions ssl;  // empty roots: the system's
    if (!options.tls_ca_file.empty()) {
      CPFLOC_ASSIGN_OR_RETURN(ssl.pem_root_certs, transport::ReadPemFile("--tls-ca", options.tls_ca_file));
    }
    if (!options.tls_cert_file.empty()) {
      CPFLOC_ASSIGN_OR_RETURN(ssl.pem_cert_chain, transport::ReadPemFile("--tls-cert", options.tls_cert_file));
      CPFLOC_ASSIGN_OR_RETURN(ssl.pem_private_key, transport::ReadPemFile("--tls-key", options.tls_key_file));
    }
    credentials = grpc::SslCredentials(ssl);
    if (!options.tls_server_name.empty()) args.SetSslTargetNameOverride(options.tls_server_name);
  } else {
    credentials = grpc::InsecureChannelCredentials();
  }
  transport::ApplyClientSettings(&args, options.max_message_bytes);
  // Reconnect about as eagerly as our own retries, so a retry can find a server that came back.
  // (GRPC_ARG_MIN_RECONNECT_BACKOFF_MS is left alone: gRPC also uses it as the connect timeout.)
  const int backoff_ms = std::max(1, static_cast<int>(options.initial_backoff_seconds * 1000.0));
  args.SetInt(GRPC_ARG_INITIAL_RECONNECT_BACKOFF_MS, backoff_ms);
  args.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS,
              std::max(backoff_ms, static_cast<int>(options.max_backoff_seconds * 1000.0)));
  auto impl = std::make_unique<Impl>();
  impl->options = options;
  if (!options.token_file.empty()) {
    CPFLOC_ASSIGN_OR_RETURN(impl->token, ReadTokenFile(options.token_file));
  }
  impl->channel = grpc::CreateCustomChannel(options.target, credentials, args);
  if (impl->channel == nullptr) {
    return InvalidArgumentError("--server '" + options.target + "' is not a usable gRPC target");
  }
  impl->stub = v1::Localization::NewStub(impl->channel);
  impl->admin_stub = v1::ModelAdmin::NewStub(impl->channel);
  impl->generic_stub = std::make_unique<grpc::GenericStub>(impl->channel);
  return std::unique_ptr<LocalizationClient>(new LocalizationClient(std::move(impl)));
}

StatusOr<PreparedRequest> LocalizationClient::Prepare(const QueryView& query, const RequestSettings& settings) {
  CPFLOC_ASSIGN_OR_RETURN(v1::LocalizeRequest request, MakeLocalizeRequest(query, settings, ""));
  PreparedRequest prepared;
  prepared.wire_ = std::make_shared<const WireRequest>(WireRequest{grpc::Slice(request.SerializeAsString())});
  prepared.model_ = settings.model;
  return prepared;
}

StatusOr<RemoteResult> LocalizationClient::Localize(const PreparedRequest& prepared, const std::string& request_id,
                                                    const std::atomic<bool>* stop) const {
  if (prepared.wire_ == nullptr) return InvalidArgumentError("empty PreparedRequest");
  const grpc::ByteBuffer request = WithRequestId(*prepared.wire_, request_id);
  v1::LocalizeResponse response;
  uint32_t attempts = 0;
  double latency_ms = 0.0;
  const grpc::Status status = impl_->WithRetries(
      prepared.model(),
      [&](grpc::ClientContext* context) {
        response.Clear();
        return impl_->LocalizeBytes(context, request, &response);
      },
      &attempts, &latency_ms, stop);
  if (!status.ok()) {
    return FromGrpc(status, "Localize with model '" + prepared.model() + "'", impl_->options, attempts);
  }
  RemoteResult result = FromLocalizeResponse(response);
  result.latency_ms = latency_ms;
  result.attempts = attempts;
  return result;
}

StatusOr<RemoteResult> LocalizationClient::Localize(const QueryView& query, const RequestSettings& settings,
                                                    const std::string& request_id) const {
  CPFLOC_ASSIGN_OR_RETURN(const PreparedRequest prepared, Prepare(query, settings));
  return Localize(prepared, request_id);
}

// A LocalizeStream driven through its own completion queue: each step starts one operation and
// waits for it, which keeps the class blocking and single-threaded.
struct LocalizationStream::Impl {
  ConnectionOptions options;
  grpc::ClientContext context;
  grpc::CompletionQueue queue;
  std::unique_ptr<grpc::GenericClientAsyncReaderWriter> call;
  bool ended = false;      // a read or write failed, or Close ran
  Status final_status;     // after the end

  // Waits for the operation tagged `tag`; false when it failed (the stream is over).
  bool Await(void* tag) {
    void* got = nullptr;
    bool ok = false;
    if (!queue.Next(&got, &ok) || got != tag) return false;
    return ok;
  }
  // Collects the server's final status once the stream is over.
  Status Finish(const std::string& what) {
    if (!ended) {
      ended = true;
      grpc::Status status;
      int tag = 0;
      call->Finish(&status, &tag);
      Await(&tag);
      final_status = status.ok() ? Status::Ok() : FromGrpc(status, what, options, 1);
      ShutdownAndDrain(queue);
    }
    return final_status;
  }
};

LocalizationStream::LocalizationStream(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

LocalizationStream::~LocalizationStream() {
  if (impl_ != nullptr && !impl_->ended) (void)Close();
}

StatusOr<RemoteResult> LocalizationStream::Localize(const PreparedRequest& prepared,
                                                    const std::string& request_id) {
  if (prepared.wire_ == nullptr) return InvalidArgumentError("empty PreparedRequest");
  const std::string what = "LocalizeStream frame with model '" + prepared.model() + "'";
  if (impl_->ended) {
    return impl_->final_status.ok() ? FailedPreconditionError("the stream is closed") : impl_->final_status;
  }
  const auto start = Clock::now();
  int write_tag = 0, read_tag = 0;
  impl_->call->Write(WithRequestId(*prepared.wire_, request_id), &write_tag);
  grpc::ByteBuffer reply;
  bool answered = impl_->Await(&write_tag);
  if (answered) {
    impl_->call->Read(&reply, &read_tag);
    answered = impl_->Await(&read_tag);
  }
  if (!answered) {
    const Status ended = impl_->Finish(what);
    return ended.ok() ? UnavailableError(what + ": the server ended the stream") : ended;
  }
  v1::LocalizeResponse response;
  if (!ParseLocalizeResponse(reply, &response)) {
    return InternalError(what + ": the server's LocalizeResponse does not parse");
  }
  RemoteResult result = FromLocalizeResponse(response);
  result.latency_ms = MillisecondsSince(start);
  result.attempts = 1;
  return result;
}

Status LocalizationStream::Close() {
  if (impl_->ended) return impl_->final_status;
  int tag = 0;
  impl_->call->WritesDone(&tag);
  impl_->Await(&tag);
  return impl_->Finish("LocalizeStream");
}

StatusOr<std::unique_ptr<LocalizationStream>> LocalizationClient::OpenStream(const std::string& model,
                                                                             double stream_seconds) const {
  if (!(stream_seconds > 0.0)) {
    return InvalidArgumentError("stream deadline is " + std::to_string(stream_seconds) + " s; must be > 0");
  }
  if (model.empty()) return InvalidArgumentError("OpenStream: the stream's model is empty; name a served model");
  auto impl = std::make_unique<LocalizationStream::Impl>();
  impl->options = impl_->options;
  impl->context.set_deadline(DeadlineFromNow(stream_seconds));
  impl_->AddMetadata(&impl->context, model);
  impl->call = impl_->generic_stub->PrepareCall(&impl->context, kLocalizeStreamMethod, &impl->queue);
  int tag = 0;
  impl->call->StartCall(&tag);
  if (!impl->Await(&tag)) {
    const Status ended = impl->Finish("LocalizeStream");
    return ended.ok() ? UnavailableError("LocalizeStream on server '" + impl_->options.target + "' could not start")
                      : ended;
  }
  return std::unique_ptr<LocalizationStream>(new LocalizationStream(std::move(impl)));
}

StatusOr<ModelInfo> LocalizationClient::GetModelStatus(const std::string& model) const {
  v1::GetModelStatusRequest request;
  request.set_model(model);
  v1::ModelStatus response;
  uint32_t attempts = 0;
  const grpc::Status status = impl_->WithRetries(
      model,
      [&](grpc::ClientContext* context) { return impl_->stub->GetModelStatus(context, request, &response); },
      &attempts, nullptr, nullptr);
  if (!status.ok()) return FromGrpc(status, "GetModelStatus of model '" + model + "'", impl_->options, attempts);
  return FromModelStatus(response);
}

StatusOr<std::vector<ModelInfo>> LocalizationClient::ListModels() const {
  v1::ListModelsRequest request;
  v1::ListModelsResponse response;
  uint32_t attempts = 0;
  const grpc::Status status = impl_->WithRetries(
      "",
      [&](grpc::ClientContext* context) {
        return impl_->options.admin ? impl_->admin_stub->ListModels(context, request, &response)
                                    : impl_->stub->ListModels(context, request, &response);
      },
      &attempts, nullptr, nullptr);
  if (!status.ok()) return FromGrpc(status, "ListModels", impl_->options, attempts);
  std::vector<ModelInfo> models;
  for (const auto& m : response.models()) models.push_back(FromModelStatus(m));
  return models;
}

StatusOr<ModelInfo> LocalizationClient::LoadModel(const std::string& name, const std::string& path,
                                                  const std::string& version) const {
  v1::LoadModelRequest request;
  request.set_name(name);
  request.set_path(path);
  request.set_version(version);
  return impl_->ModelStatusCall("LoadModel", request, &v1::ModelAdmin::Stub::LoadModel);
}

StatusOr<bool> LocalizationClient::UnloadModel(const std::string& name, uint32_t drain_timeout_ms) const {
  v1::UnloadModelRequest request;
  request.set_name(name);
  request.set_drain_timeout_ms(drain_timeout_ms);
  v1::UnloadModelResponse response;
  const grpc::Status status = impl_->Once(
      [&](grpc::ClientContext* context) { return impl_->admin_stub->UnloadModel(context, request, &response); });
  if (!status.ok()) return FromGrpc(status, "UnloadModel of model '" + name + "'", impl_->options, 1);
  return response.drained();
}

StatusOr<ModelInfo> LocalizationClient::ReloadModel(const std::string& name, const std::string& path,
                                                    const std::string& version) const {
  v1::ReloadModelRequest request;
  request.set_name(name);
  request.set_path(path);
  request.set_version(version);
  return impl_->ModelStatusCall("ReloadModel", request, &v1::ModelAdmin::Stub::ReloadModel);
}

const ConnectionOptions& LocalizationClient::options() const { return impl_->options; }

}  // namespace cpfloc::client
