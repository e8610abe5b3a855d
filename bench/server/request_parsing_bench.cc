// The request-path cost of parsing a LocalizeRequest from gRPC's slices (docs/BENCHMARKS.md,
// "Server"): our bounded parse (server/request_parsing.h) against gRPC's default deserializer,
// which it replaced, on castle-sized requests (N keypoints: 8 + 128 bytes each) cut into 8 KB
// slices as gRPC hands them over.
#include <benchmark/benchmark.h>
#include <grpcpp/impl/codegen/proto_utils.h>
#include <grpcpp/support/byte_buffer.h>
#include <grpcpp/support/slice.h>

#include <algorithm>
#include <string>
#include <vector>

#include "server/request_parsing.h"

namespace cpfloc::server {
namespace {

grpc::ByteBuffer RequestOf(int keypoints) {
  v1::LocalizeRequest request;
  request.set_model("castle");
  request.set_image_width(3072);
  request.set_image_height(2048);
  request.set_keypoints_f32(std::string(static_cast<size_t>(keypoints) * 8, '\x01'));
  request.set_descriptors(std::string(static_cast<size_t>(keypoints) * 128, '\x02'));
  const std::string bytes = request.SerializeAsString();
  std::vector<grpc::Slice> slices;
  constexpr size_t kSlice = 8192;
  for (size_t at = 0; at < bytes.size(); at += kSlice) {
    slices.emplace_back(bytes.data() + at, std::min(kSlice, bytes.size() - at));
  }
  return grpc::ByteBuffer(slices.data(), slices.size());
}

void BM_BoundedParse(benchmark::State& state) {
  const grpc::ByteBuffer bytes = RequestOf(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    v1::LocalizeRequest request;
    if (!ParseLocalizeRequest(bytes, &request)) state.SkipWithError("parse failed");
    benchmark::DoNotOptimize(request.descriptors().data());
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) * static_cast<int64_t>(bytes.Length()));
}

void BM_GrpcDefaultParse(benchmark::State& state) {
  const grpc::ByteBuffer bytes = RequestOf(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    v1::LocalizeRequest request;
    grpc::ByteBuffer view(bytes);
    if (!grpc::SerializationTraits<v1::LocalizeRequest>::Deserialize(&view, &request).ok()) {
      state.SkipWithError("parse failed");
    }
    benchmark::DoNotOptimize(request.descriptors().data());
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) * static_cast<int64_t>(bytes.Length()));
}

BENCHMARK(BM_BoundedParse)->Arg(1000)->Arg(7000);
BENCHMARK(BM_GrpcDefaultParse)->Arg(1000)->Arg(7000);

}  // namespace
}  // namespace cpfloc::server

BENCHMARK_MAIN();
