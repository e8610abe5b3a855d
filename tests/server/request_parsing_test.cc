// ParseLocalizeRequest allocates by the bytes that arrived, not by what a field declares. Its own
// executable: it replaces the global operator new / delete to see the largest allocation.
#include "server/request_parsing.h"

#include <gtest/gtest.h>
#include <grpcpp/support/byte_buffer.h>
#include <grpcpp/support/slice.h>

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <new>
#include <string>
#include <vector>

namespace {
std::atomic<bool> g_counting{false};
std::atomic<size_t> g_largest{0};

void* Allocate(size_t size) {
  if (g_counting.load(std::memory_order_relaxed)) {
    size_t seen = g_largest.load(std::memory_order_relaxed);
    while (size > seen && !g_largest.compare_exchange_weak(seen, size)) {
    }
  }
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
}  // namespace

// Both halves are replaced, so that every delete meets the malloc of its own new.
void* operator new(size_t size) { return Allocate(size); }
void* operator new[](size_t size) { return Allocate(size); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t) noexcept { std::free(p); }

namespace cpfloc::server {
namespace {

// The largest single allocation made while parsing `bytes`.
size_t LargestAllocationParsing(const grpc::ByteBuffer& bytes, bool* parsed) {
  v1::LocalizeRequest request;
  g_largest = 0;
  g_counting = true;
  *parsed = ParseLocalizeRequest(bytes, &request);
  g_counting = false;
  return g_largest.load();
}

// `data` cut into slices of `slice_bytes`, as gRPC hands a large message over.
grpc::ByteBuffer InSlices(const std::string& data, size_t slice_bytes) {
  std::vector<grpc::Slice> slices;
  for (size_t at = 0; at < data.size(); at += slice_bytes) {
    slices.emplace_back(data.data() + at, std::min(slice_bytes, data.size() - at));
  }
  return grpc::ByteBuffer(slices.data(), slices.size());
}

void AppendVarint(uint64_t value, std::string* out) {
  while (value >= 0x80) {
    out->push_back(static_cast<char>((value & 0x7f) | 0x80));
    value >>= 7;
  }
  out->push_back(static_cast<char>(value));
}

TEST(ParseLocalizeRequest, AFieldDeclaringMoreThanArrivedFailsWithoutReservingIt) {
  // `descriptors` declares 40 MB; 64 bytes follow (the soak's "garbage bytes" request is alike).
  std::string garbage;
  AppendVarint(v1::LocalizeRequest::kDescriptorsFieldNumber << 3 | 2, &garbage);
  AppendVarint(40'000'000, &garbage);
  garbage.append(64, '\x5a');
  bool parsed = true;
  const size_t largest = LargestAllocationParsing(InSlices(garbage, garbage.size()), &parsed);
  EXPECT_FALSE(parsed);
  // Without the bound protobuf reserves min(declared, 50 MB) for the field.
  EXPECT_LT(largest, size_t{1} << 20) << "the parse of " << garbage.size() << " bytes allocated " << largest;
}

TEST(ParseBoundedMessage, AnyMessageWithAHugeDeclaredFieldFailsWithoutReservingIt) {
  // GetModelStatusRequest.model (field 1) declaring 40 MB, 64 bytes following.
  std::string garbage;
  AppendVarint(1 << 3 | 2, &garbage);
  AppendVarint(40'000'000, &garbage);
  garbage.append(64, 'm');
  v1::GetModelStatusRequest request;
  g_largest = 0;
  g_counting = true;
  const bool parsed = ParseBoundedMessage(InSlices(garbage, garbage.size()), &request);
  g_counting = false;
  EXPECT_FALSE(parsed);
  EXPECT_LT(g_largest.load(), size_t{1} << 20);
  v1::GetModelStatusRequest good;
  good.set_model("castle");
  ASSERT_TRUE(ParseBoundedMessage(InSlices(good.SerializeAsString(), 3), &request));
  EXPECT_EQ(request.model(), "castle");
}

TEST(ParseLocalizeRequest, ARequestInManySlicesParsesWhole) {
  v1::LocalizeRequest original;
  original.set_model("castle");
  original.set_image_width(3072);
  original.set_image_height(2048);
  constexpr int kKeypoints = 3000;
  std::string keypoints(kKeypoints * 8, '\0'), descriptors(kKeypoints * 128, '\0');
  for (size_t i = 0; i < descriptors.size(); ++i) descriptors[i] = static_cast<char>(i * 31 % 251);
  for (size_t i = 0; i < keypoints.size(); ++i) keypoints[i] = static_cast<char>(i % 7);
  original.set_keypoints_f32(keypoints);
  original.set_descriptors(descriptors);
  const std::string bytes = original.SerializeAsString();
  for (const size_t slice_bytes : {size_t{1000}, size_t{8192}, bytes.size()}) {
    v1::LocalizeRequest parsed;
    ASSERT_TRUE(ParseLocalizeRequest(InSlices(bytes, slice_bytes), &parsed)) << slice_bytes << "-byte slices";
    EXPECT_EQ(parsed.SerializeAsString(), bytes) << slice_bytes << "-byte slices";
  }
  // What a well-formed request allocates is its own fields' size, nothing near the 50 MB cap.
  bool parsed = false;
  const size_t largest = LargestAllocationParsing(InSlices(bytes, 8192), &parsed);
  EXPECT_TRUE(parsed);
  EXPECT_LE(largest, 2 * descriptors.size());
}

TEST(ParseLocalizeRequest, TruncatedOrEmptyBytes) {
  v1::LocalizeRequest original;
  original.set_model("castle");
  original.set_descriptors(std::string(128, 'd'));
  const std::string bytes = original.SerializeAsString();
  v1::LocalizeRequest parsed;
  EXPECT_FALSE(ParseLocalizeRequest(InSlices(bytes.substr(0, bytes.size() - 10), 16), &parsed));
  // Zero bytes are the empty request (every field at its default: conversion refuses it) ...
  EXPECT_TRUE(ParseLocalizeRequest(grpc::ByteBuffer(nullptr, 0), &parsed));
  EXPECT_TRUE(parsed.model().empty());
  // ... while no payload at all is not a request.
  EXPECT_FALSE(ParseLocalizeRequest(grpc::ByteBuffer(), &parsed));
}

}  // namespace
}  // namespace cpfloc::server
