// The gRPC transport floor of a Localize call: castle-sized requests sent to an in-process
// server whose Localize answers at once, over the same loopback TCP, with the channel
// arguments cpfloc-server and cpfloc-client use. What the real server adds on top of this is
// our own request path; what this costs is the price of sending the request at all.
//
// transport_bench --queries LIST --features DB [--calls N] [--client stub|bytes]
//                 [--server parse|raw] [--target tcp|unix] [--retain-mb MB (0: glibc default)]
//                 [--work-ms MS (busy work before answering; parse only)] [--pool 0|1 (on a
//                 worker thread, as cpfloc-server)]
#include <grpcpp/generic/async_generic_service.h>
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>

#include <boost/asio/post.hpp>
#include <boost/asio/thread_pool.hpp>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <map>
#include <mutex>
#include <string>
#include <unistd.h>
#include <vector>

#include "client/request_conversion.h"
#include "colmap/query_list.h"
#include "cpfloc/transport.h"
#include "cpfloc/v1/localization.grpc.pb.h"
#include "features/query_source.h"
#include "util/allocator.h"
#include "util/progress.h"

namespace {

using Clock = std::chrono::steady_clock;
namespace v1 = cpfloc::v1;

// Busy for `ms` milliseconds, as a localization keeps its core busy.
void Spin(double ms) {
  const auto until = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                        std::chrono::duration<double, std::milli>(ms));
  while (Clock::now() < until) {
  }
}

// Parses the request (as cpfloc-server's service does) and answers an empty response after
// `work_ms` of busy work, on gRPC's thread or, as cpfloc-server does, on a worker thread.
class ParsingService final : public v1::Localization::CallbackService {
 public:
  ParsingService(double work_ms, bool on_pool) : work_ms_(work_ms), on_pool_(on_pool) {}

 private:
  grpc::ServerUnaryReactor* Localize(grpc::CallbackServerContext* context, const v1::LocalizeRequest*,
                                     v1::LocalizeResponse*) override {
    grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
    auto work = [this, reactor] {
      Spin(work_ms_);
      reactor->Finish(grpc::Status::OK);
    };
    if (on_pool_) boost::asio::post(pool_, work);
    else work();
    return reactor;
  }
  double work_ms_;
  bool on_pool_;
  boost::asio::thread_pool pool_{1};
};

// Takes the request's bytes without parsing them.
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

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

int Usage() {
  std::fprintf(stderr, "usage: transport_bench --queries LIST --features DB [--calls N] "
                       "[--client stub|bytes] [--server parse|raw] [--target tcp|unix] [--retain-mb MB] [--work-ms MS] [--pool 0|1]\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::map<std::string, std::string> args{
      {"--calls", "300"}, {"--client", "stub"}, {"--server", "parse"}, {"--target", "tcp"},
      {"--retain-mb", "256"}, {"--work-ms", "0"}, {"--pool", "0"}};
  for (int i = 1; i + 1 < argc; i += 2) args[argv[i]] = argv[i + 1];
  if (argc % 2 == 0 || !args.count("--queries") || !args.count("--features")) return Usage();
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
    std::string wire = request->SerializeAsString();
    grpc::Slice slice(wire);
    serialized.emplace_back(&slice, 1);
    requests.push_back(std::move(request).value());
  }

  ParsingService parsing(std::stod(args["--work-ms"]), args["--pool"] == "1");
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
  if (args["--server"] == "raw") builder.RegisterCallbackGenericService(&raw);
  else builder.RegisterService(&parsing);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (!server) return std::fprintf(stderr, "cannot start the server\n"), 1;
  const std::string target =
      args["--target"] == "unix" ? "unix:" + unix_path : "127.0.0.1:" + std::to_string(port);

  grpc::ChannelArguments channel_args;
  cpfloc::transport::ApplyClientSettings(&channel_args, 64 << 20);
  auto channel = grpc::CreateCustomChannel(target, grpc::InsecureChannelCredentials(), channel_args);
  auto stub = v1::Localization::NewStub(channel);
  grpc::GenericStub generic(channel);

  const int calls = std::stoi(args["--calls"]);
  std::vector<double> latencies;
  for (int k = -20; k < calls; ++k) {  // 20 warm-up calls
    const size_t q = static_cast<size_t>(k + 20) % requests.size();
    grpc::ClientContext context;
    const auto start = Clock::now();
    grpc::Status status;
    if (args["--client"] == "bytes") {
      std::mutex mutex;
      std::condition_variable done_cv;
      bool done = false;
      grpc::ByteBuffer response;
      generic.UnaryCall(&context, "/cpfloc.v1.Localization/Localize", grpc::StubOptions(),
                        &serialized[q], &response, [&](grpc::Status s) {
                          std::lock_guard lock(mutex);
                          status = s;
                          done = true;
                          done_cv.notify_one();
                        });
      std::unique_lock lock(mutex);
      done_cv.wait(lock, [&] { return done; });
    } else if (args["--client"] == "spin") {
      // Polls its completion queue instead of sleeping in it: no idle wake-up on the answer.
      grpc::CompletionQueue queue;
      grpc::ByteBuffer response;
      auto call = generic.PrepareUnaryCall(&context, "/cpfloc.v1.Localization/Localize", serialized[q], &queue);
      call->StartCall();
      call->Finish(&response, &status, call.get());
      void* tag = nullptr;
      bool ok = false;
      while (queue.AsyncNext(&tag, &ok, gpr_time_0(GPR_CLOCK_MONOTONIC)) != grpc::CompletionQueue::GOT_EVENT) {
      }
      queue.Shutdown();
      while (queue.Next(&tag, &ok)) {
      }
    } else {
      v1::LocalizeResponse response;
      status = stub->Localize(&context, requests[q], &response);
    }
    const double ms = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
    if (!status.ok()) return std::fprintf(stderr, "call failed: %s\n", status.error_message().c_str()), 1;
    if (k >= 0) latencies.push_back(ms);
  }
  server->Shutdown();
  if (args["--target"] == "unix") unlink(unix_path.c_str());
  std::vector<double> sorted = latencies;
  std::sort(sorted.begin(), sorted.end());
  std::printf("transport_bench client=%s server=%s target=%s retain_mb=%s work_ms=%s pool=%s: %zu calls, "
              "%.0f KB per request, round trip median %.3f ms, p90 %.3f ms\n",
              args["--client"].c_str(), args["--server"].c_str(), args["--target"].c_str(),
              args["--retain-mb"].c_str(), args["--work-ms"].c_str(), args["--pool"].c_str(),
              latencies.size(), bytes / 1024.0 / requests.size(), Median(latencies),
              sorted[sorted.size() * 9 / 10]);
  return 0;
}
