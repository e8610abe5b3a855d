// The gRPC transport floor of a Localize call: castle-sized requests sent to an in-process
// server whose Localize does nothing but (optionally) keep a core busy for a fixed time, over the
// same loopback TCP and with the HTTP/2 settings of cpfloc-server and cpfloc-client
// (cpfloc/transport.h). What cpfloc-server adds on top of this figure is its own request path;
// this figure is the price of moving the request at all on this machine.
//
// transport_bench --queries LIST --features DB [--calls N] [--concurrency N]
//                 [--client stub|bytes|spin] [--server parse|raw] [--work-ms MS]
//                 [--work-clock cpu|wall] [--localize MODEL] [--workers N] [--target tcp|unix]
//                 [--retain-mb MB] [--serve FILE]
//   --client   stub: the generated stub (serializes every call); bytes: pre-serialized
//              request, blocking wait (what cpfloc-client does); spin: pre-serialized, the
//              client polls instead of sleeping (no wake-up of an idle client thread)
//   --server   parse: a LocalizeRequest is parsed (as cpfloc-server does); raw: bytes only
//   --work-ms  busy time per request before the answer, on a pool of --workers threads
//              (0 = answer at once on gRPC's thread)
//   --work-clock  cpu (default): MS of the worker thread's CPU time, a fixed amount of work as a
//              localization is; wall: until MS of wall time passed (less work when preempted)
//   --localize MODEL  instead of --work-ms: each request is converted and localized in MODEL (a
//              .cpfm file) on the pool, and the pose answered, as cpfloc-server's worker does but
//              without its request path (limits, admission, metrics, logs): the floor of a server
//              whose requests cost a real localization, with its memory traffic and cache sharing
//   --retain-mb  util/allocator.h (0: the C library's defaults)
//   --serve FILE  no client: serve (Localize, LocalizeStream, GetModelStatus) until SIGTERM,
//              the address written to FILE, for a client in another process (cpfloc-client load)
#include <grpcpp/generic/async_generic_service.h>
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>
#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <boost/asio/post.hpp>
#include <boost/asio/thread_pool.hpp>
#include <chrono>
#include <cstdio>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "client/request_conversion.h"
#include "colmap/query_list.h"
#include "cpfloc/transport.h"
#include "cpfloc/v1/localization.grpc.pb.h"
#include "features/query_source.h"
#include "model/model.h"
#include "pipeline/localizer.h"
#include "server/grpc_status.h"
#include "server/request_conversion.h"
#include "util/allocator.h"
#include "util/progress.h"
#include "util/timer.h"

namespace {

using Clock = std::chrono::steady_clock;
namespace v1 = cpfloc::v1;
constexpr const char* kMethod = "/cpfloc.v1.Localization/Localize";

// Busy for `ms` milliseconds of this thread's CPU time, as a localization needs a fixed amount
// of work: a wall-clock spin would do less work whenever its core is shared (a preempted spin
// still sees its deadline pass), which flatters the floor exactly when clients and the proxy
// compete for the cores. `wall_clock` keeps that old reading reachable.
void Spin(double ms, bool wall_clock) {
  if (wall_clock) {
    const cpfloc::Timer timer;
    while (timer.ElapsedMs() < ms) {
    }
    return;
  }
  const double until = cpfloc::ThreadCpuMs() + ms;
  while (cpfloc::ThreadCpuMs() < until) {
  }
}

class ParsingService final : public v1::Localization::CallbackService {
 public:
  // `localizer` (may be null): every unary request is localized instead of the busy time.
  ParsingService(double work_ms, bool wall_clock, size_t workers, const cpfloc::Localizer* localizer)
      : work_ms_(work_ms), wall_clock_(wall_clock), localizer_(localizer), pool_(workers) {}

  // Runs `done` as the real server does: on the pool after the busy time.
  template <typename Done>
  void AfterWork(Done done) {
    if (work_ms_ <= 0.0) return done();
    boost::asio::post(pool_, [this, done] {
      Spin(work_ms_, wall_clock_);
      done();
    });
  }

 private:
  // Every frame answered after the busy time, in order (as cpfloc-server's stream).
  class StreamReactor final : public grpc::ServerBidiReactor<v1::LocalizeRequest, v1::LocalizeResponse> {
   public:
    explicit StreamReactor(ParsingService* service) : service_(service) { StartRead(&request_); }
    void OnReadDone(bool ok) override {
      if (!ok) return Finish(grpc::Status::OK);
      response_.set_request_id(request_.request_id());
      service_->AfterWork([this] { StartWrite(&response_); });
    }
    void OnWriteDone(bool ok) override {
      if (!ok) return Finish(grpc::Status::OK);
      StartRead(&request_);
    }
    void OnDone() override { delete this; }

   private:
    ParsingService* service_;
    v1::LocalizeRequest request_;
    v1::LocalizeResponse response_;
  };

  grpc::ServerBidiReactor<v1::LocalizeRequest, v1::LocalizeResponse>* LocalizeStream(
      grpc::CallbackServerContext*) override {
    return new StreamReactor(this);
  }

  // Any model "exists", so that cpfloc-client load can be pointed at this server.
  grpc::ServerUnaryReactor* GetModelStatus(grpc::CallbackServerContext* context,
                                           const v1::GetModelStatusRequest* request,
                                           v1::ModelStatus* response) override {
    response->set_name(request->model());
    response->set_state(v1::MODEL_STATE_READY);
    grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
    reactor->Finish(grpc::Status::OK);
    return reactor;
  }

  grpc::ServerUnaryReactor* Localize(grpc::CallbackServerContext* context, const v1::LocalizeRequest* request,
                                     v1::LocalizeResponse* response) override {
    grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
    if (localizer_ == nullptr) {
      AfterWork([reactor] { reactor->Finish(grpc::Status::OK); });
      return reactor;
    }
    boost::asio::post(pool_, [this, reactor, request, response] {
      reactor->Finish(cpfloc::server::ToGrpcStatus(LocalizeOne(*request, response)));
    });
    return reactor;
  }

  cpfloc::Status LocalizeOne(const v1::LocalizeRequest& request, v1::LocalizeResponse* response) const {
    cpfloc::server::ConvertedRequest converted;
    if (auto s = cpfloc::server::ConvertRequest(request, localizer_->options(), {}, &converted); !s.ok()) return s;
    auto result = localizer_->Localize(converted.query, converted.options);
    if (!result.ok()) return result.status();
    cpfloc::server::FillResponse(*result, /*return_inliers=*/false, response);
    return cpfloc::Status::Ok();
  }

  double work_ms_;
  bool wall_clock_;
  const cpfloc::Localizer* localizer_;
  boost::asio::thread_pool pool_;
};

class RawService final : public grpc::CallbackGenericService {
  grpc::ServerGenericBidiReactor* CreateReactor(grpc::GenericCallbackServerContext*) override {
    class Reactor final : public grpc::ServerGenericBidiReactor {
     public:
      Reactor() {
        grpc::Slice empty("");
        response_ = grpc::ByteBuffer(&empty, 1);
        StartRead(&request_);
      }
      void OnReadDone(bool ok) override {
        if (!ok) return Finish(grpc::Status::OK);
        StartWriteAndFinish(&response_, grpc::WriteOptions(), grpc::Status::OK);
      }
      void OnDone() override { delete this; }

     private:
      grpc::ByteBuffer request_, response_;
    };
    return new Reactor();
  }
};

// One unary call of pre-serialized bytes on its own completion queue; `spin` polls it.
grpc::Status CallBytes(grpc::GenericStub& stub, const grpc::ByteBuffer& request, bool spin) {
  grpc::ClientContext context;
  grpc::CompletionQueue queue;
  grpc::ByteBuffer response;
  grpc::Status status;
  auto call = stub.PrepareUnaryCall(&context, kMethod, request, &queue);
  call->StartCall();
  call->Finish(&response, &status, call.get());
  void* tag = nullptr;
  bool ok = false;
  if (spin) {
    while (queue.AsyncNext(&tag, &ok, gpr_time_0(GPR_CLOCK_MONOTONIC)) !=
           grpc::CompletionQueue::GOT_EVENT) {
    }
  } else {
    queue.Next(&tag, &ok);
  }
  queue.Shutdown();
  while (queue.Next(&tag, &ok)) {
  }
  return status;
}

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(p * (v.size() - 1) + 0.5))];
}

int Usage() {
  std::fprintf(stderr,
               "usage: transport_bench --queries LIST --features DB [--calls N] [--concurrency N] "
               "[--client stub|bytes|spin] [--server parse|raw] [--work-ms MS] [--work-clock cpu|wall] "
               "[--localize MODEL] [--workers N] "
               "[--target tcp|unix] [--retain-mb MB] [--serve FILE]\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::map<std::string, std::string> args{
      {"--calls", "300"},  {"--concurrency", "1"}, {"--client", "bytes"}, {"--server", "parse"},
      {"--work-ms", "0"},  {"--workers", "1"},     {"--target", "tcp"},   {"--retain-mb", "256"},
      {"--work-clock", "cpu"}};
  for (int i = 1; i + 1 < argc; i += 2) args[argv[i]] = argv[i + 1];
  if (argc % 2 == 0 || !args.count("--queries") || !args.count("--features")) return Usage();
  const std::string client_mode = args["--client"], server_mode = args["--server"];
  if ((client_mode != "stub" && client_mode != "bytes" && client_mode != "spin") ||
      (server_mode != "parse" && server_mode != "raw") ||
      (args["--work-clock"] != "cpu" && args["--work-clock"] != "wall")) {
    return Usage();
  }
  cpfloc::Progress::SetQuiet(true);
  if (auto s = cpfloc::RetainFreedMemory(std::stoul(args["--retain-mb"]) << 20); !s.ok()) {
    return std::fprintf(stderr, "%s\n", s.ToString().c_str()), 1;
  }
  auto list = cpfloc::colmap::ReadQueryList(args["--queries"]);
  auto source = cpfloc::QuerySource::Open(args["--features"]);
  if (!list.ok() || !source.ok()) {
    std::fprintf(stderr, "%s\n", (!list.ok() ? list.status() : source.status()).ToString().c_str());
    return 1;
  }
  std::vector<v1::LocalizeRequest> requests;
  std::vector<grpc::ByteBuffer> serialized;
  size_t bytes = 0;
  for (const auto& entry : *list) {
    auto query = (*source)->Load(entry);
    if (!query.ok()) return std::fprintf(stderr, "%s\n", query.status().ToString().c_str()), 1;
    cpfloc::client::RequestSettings settings;
    settings.model = "castle";
    auto request = cpfloc::client::MakeLocalizeRequest(query->view(), settings, "");
    if (!request.ok()) return std::fprintf(stderr, "%s\n", request.status().ToString().c_str()), 1;
    bytes += request->ByteSizeLong();
    grpc::Slice slice(request->SerializeAsString());
    serialized.emplace_back(&slice, 1);
    requests.push_back(std::move(request).value());
  }

  std::unique_ptr<cpfloc::Localizer> localizer;
  if (args.count("--localize")) {
    auto model = cpfloc::Model::Open(args["--localize"]);
    if (!model.ok()) return std::fprintf(stderr, "%s\n", model.status().ToString().c_str()), 1;
    auto created = cpfloc::Localizer::Create(*model);
    if (!created.ok()) return std::fprintf(stderr, "%s\n", created.status().ToString().c_str()), 1;
    localizer = std::move(created).value();
  }
  ParsingService parsing(std::stod(args["--work-ms"]), args["--work-clock"] == "wall",
                         std::stoul(args["--workers"]), localizer.get());
  RawService raw;
  grpc::ServerBuilder builder;
  int port = 0;
  const std::string unix_path = "/tmp/cpfloc-transport-bench-" + std::to_string(getpid()) + ".sock";
  if (args["--target"] == "unix") {
    builder.AddListeningPort("unix:" + unix_path, grpc::InsecureServerCredentials());
  } else {
    builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
  }
  cpfloc::transport::ApplyServerSettings(&builder, 64 << 20);
  if (server_mode == "raw") builder.RegisterCallbackGenericService(&raw);
  else builder.RegisterService(&parsing);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (!server) return std::fprintf(stderr, "cannot start the server\n"), 1;
  const std::string target =
      args["--target"] == "unix" ? "unix:" + unix_path : "127.0.0.1:" + std::to_string(port);

  if (args.count("--serve")) {
    // Serve until SIGTERM / SIGINT, the address in the --serve file: another process (e.g.
    // cpfloc-client load) is the client, as it is for cpfloc-server.
    sigset_t signals;
    sigemptyset(&signals);
    sigaddset(&signals, SIGTERM);
    sigaddset(&signals, SIGINT);
    pthread_sigmask(SIG_BLOCK, &signals, nullptr);
    const std::string temp = args["--serve"] + ".tmp";
    std::FILE* file = std::fopen(temp.c_str(), "w");
    if (file == nullptr || std::fprintf(file, "%s\n", target.c_str()) < 0 || std::fclose(file) != 0 ||
        std::rename(temp.c_str(), args["--serve"].c_str()) != 0) {
      return std::fprintf(stderr, "cannot write --serve '%s'\n", args["--serve"].c_str()), 1;
    }
    int signal = 0;
    sigwait(&signals, &signal);
    server->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(5));
    if (args["--target"] == "unix") unlink(unix_path.c_str());
    return 0;
  }

  grpc::ChannelArguments channel_args;
  cpfloc::transport::ApplyClientSettings(&channel_args, 64 << 20);
  auto channel = grpc::CreateCustomChannel(target, grpc::InsecureChannelCredentials(), channel_args);
  auto stub = v1::Localization::NewStub(channel);
  grpc::GenericStub generic(channel);

  const int calls = std::stoi(args["--calls"]);
  const int concurrency = std::max(1, std::stoi(args["--concurrency"]));
  std::atomic<int> next{-20 * concurrency};  // 20 warm-up calls per client thread
  std::atomic<bool> failed{false};
  std::mutex mutex;
  std::vector<double> latencies;
  Clock::time_point first_measured{};
  auto client = [&] {
    for (int k = next++; k < calls && !failed; k = next++) {
      const size_t q = static_cast<size_t>(k + 20 * concurrency) % requests.size();
      const auto start = Clock::now();
      grpc::Status status;
      if (client_mode == "stub") {
        grpc::ClientContext context;
        v1::LocalizeResponse response;
        status = stub->Localize(&context, requests[q], &response);
      } else {
        status = CallBytes(generic, serialized[q], client_mode == "spin");
      }
      const double ms = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
      if (!status.ok()) {
        std::fprintf(stderr, "call failed: %s\n", status.error_message().c_str());
        failed = true;
      }
      if (k < 0) continue;
      std::lock_guard lock(mutex);
      if (latencies.empty()) first_measured = start;
      latencies.push_back(ms);
    }
  };
  std::vector<std::thread> threads;
  for (int t = 0; t < concurrency; ++t) threads.emplace_back(client);
  for (auto& t : threads) t.join();
  const double seconds = std::chrono::duration<double>(Clock::now() - first_measured).count();
  server->Shutdown();
  if (args["--target"] == "unix") unlink(unix_path.c_str());
  if (failed || latencies.empty()) return 1;
  std::printf("transport_bench client=%s server=%s work_ms=%s work_clock=%s localize=%s workers=%s concurrency=%d "
              "target=%s retain_mb=%s: %zu calls, %.0f KB per request, round trip median %.3f ms, p90 %.3f ms, "
              "%.1f calls/s\n",
              client_mode.c_str(), server_mode.c_str(), args["--work-ms"].c_str(),
              args["--work-clock"].c_str(), args.count("--localize") ? args["--localize"].c_str() : "no",
              args["--workers"].c_str(), concurrency, args["--target"].c_str(),
              args["--retain-mb"].c_str(), latencies.size(), bytes / 1024.0 / requests.size(),
              Percentile(latencies, 0.5), Percentile(latencies, 0.9), latencies.size() / seconds);
  return 0;
}
