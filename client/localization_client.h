// A connection to cpfloc-server: unary Localize with a deadline per attempt and retries with
// backoff for UNAVAILABLE / RESOURCE_EXHAUSTED, plus the model-status calls. Every call about a
// model carries it as x-cpfloc-model metadata, so that a proxy can route it (docs/DEPLOY.md). Thread-safe: one
// client serves all the threads of a load run. The gRPC types stay inside the .cc file.
#pragma once

#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "client/connection_options.h"
#include "client/remote_result.h"
#include "pipeline/query.h"
#include "util/status.h"

namespace cpfloc::client {

struct WireRequest;  // the serialized request (localization_client.cc)

// The API name of a gRPC status code ("UNAVAILABLE"); "CODE_<n>" for codes gRPC does not define.
std::string GrpcCodeName(int code);

// A request built and serialized once, sent many times (load runs) without being copied or
// serialized again; cheap to copy.
class PreparedRequest {
 public:
  PreparedRequest() = default;
  const std::string& model() const { return model_; }

 private:
  friend class LocalizationClient;
  friend class LocalizationStream;
  std::shared_ptr<const WireRequest> wire_;
  std::string model_;
};

// One LocalizeStream call, as a vehicle uses it: frames are sent one after the other on the same
// call and answered in order. Not thread-safe (one per sending thread). An error ends the
// stream: the server finishes it with that frame's status; open a new one to go on.
class LocalizationStream {
 public:
  ~LocalizationStream();  // closes the stream if it is still open
  LocalizationStream(const LocalizationStream&) = delete;
  LocalizationStream& operator=(const LocalizationStream&) = delete;

  // Sends one frame and waits for its answer. The error, when the stream ended, carries the
  // server's status for this frame; every later call fails at once.
  StatusOr<RemoteResult> Localize(const PreparedRequest& request, const std::string& request_id);
  // Half-closes and waits for the server's final status.
  Status Close();

 private:
  friend class LocalizationClient;
  struct Impl;
  explicit LocalizationStream(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

class LocalizationClient {
 public:
  // Validates the options and creates the channel (it connects on first use).
  static StatusOr<std::unique_ptr<LocalizationClient>> Create(const ConnectionOptions& options);
  ~LocalizationClient();
  LocalizationClient(const LocalizationClient&) = delete;
  LocalizationClient& operator=(const LocalizationClient&) = delete;

  static StatusOr<PreparedRequest> Prepare(const QueryView& query, const RequestSettings& settings);

  // The server's answer (a query that could not be localized is a result with success = false).
  // Errors carry the gRPC code (the values match cpfloc::StatusCode; see GrpcCodeName) and a
  // message naming the server, the call and the attempts. `stop`, when set during a backoff,
  // gives up the remaining retries.
  StatusOr<RemoteResult> Localize(const PreparedRequest& request, const std::string& request_id,
                                  const std::atomic<bool>* stop = nullptr) const;
  StatusOr<RemoteResult> Localize(const QueryView& query, const RequestSettings& settings,
                                  const std::string& request_id) const;

  // Opens a LocalizeStream for frames of `model` (sent as the call's x-cpfloc-model metadata,
  // on which a proxy routes the whole stream; the server refuses a frame of another model with
  // INVALID_ARGUMENT), whose deadline is `stream_seconds` from now (the whole stream).
  // Connection failures surface on the first Localize.
  StatusOr<std::unique_ptr<LocalizationStream>> OpenStream(const std::string& model, double stream_seconds) const;

  // NOT_FOUND when the server does not host `model`.
  StatusOr<ModelInfo> GetModelStatus(const std::string& model) const;
  // Through the admin listener (options().admin): ModelAdmin.ListModels, paths included.
  StatusOr<std::vector<ModelInfo>> ListModels() const;

  // ModelAdmin calls; the target must be the server's admin listener (UNIMPLEMENTED elsewhere).
  // Not retried: a load or unload is not repeated behind the caller's back.
  StatusOr<ModelInfo> LoadModel(const std::string& name, const std::string& path, const std::string& version) const;
  // Whether every request in flight finished before the model was released.
  StatusOr<bool> UnloadModel(const std::string& name, uint32_t drain_timeout_ms) const;
  StatusOr<ModelInfo> ReloadModel(const std::string& name, const std::string& path, const std::string& version) const;

  const ConnectionOptions& options() const;

 private:
  struct Impl;
  explicit LocalizationClient(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace cpfloc::client
