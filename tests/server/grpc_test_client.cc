#include "server/grpc_test_client.h"

#include <arpa/inet.h>
#include <google/protobuf/unknown_field_set.h>
#include <grpcpp/generic/generic_stub.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <sstream>

#include "geometry/camera_model.h"

namespace cpfloc::testing {
namespace {

grpc::ByteBuffer ToBuffer(const std::string& bytes) {
  grpc::Slice slice(bytes);
  return grpc::ByteBuffer(&slice, 1);
}

std::string FromBuffer(const grpc::ByteBuffer& buffer) {
  std::vector<grpc::Slice> slices;
  (void)buffer.Dump(&slices);
  std::string out;
  for (const auto& s : slices) out.append(reinterpret_cast<const char*>(s.begin()), s.size());
  return out;
}

// A length-delimited protobuf field (tag < 16, length < 128): enough for these tiny requests.
std::string StringField(int field, const std::string& value) {
  std::string out;
  out += static_cast<char>((field << 3) | 2);
  out += static_cast<char>(value.size());
  out += value;
  return out;
}

bool Next(grpc::CompletionQueue* cq) {
  void* tag = nullptr;
  bool ok = false;
  const auto deadline = std::chrono::system_clock::now() + std::chrono::seconds(10);
  return cq->AsyncNext(&tag, &ok, deadline) == grpc::CompletionQueue::GOT_EVENT && ok;
}

}  // namespace

v1::LocalizeRequest MakeLocalizeRequest(const Query& query, const std::string& model,
                                        const std::string& request_id) {
  v1::LocalizeRequest request;
  request.set_model(model);
  request.set_image_width(query.image_width);
  request.set_image_height(query.image_height);
  request.mutable_keypoints_xy()->Add(query.keypoints_xy.begin(), query.keypoints_xy.end());
  request.set_descriptors(std::string(query.descriptors.begin(), query.descriptors.end()));
  if (query.intrinsics) {
    request.mutable_intrinsics()->set_model(CameraModel::ModelName(query.intrinsics->colmap_model_id));
    request.mutable_intrinsics()->mutable_params()->Add(query.intrinsics->params.begin(),
                                                        query.intrinsics->params.end());
  }
  request.set_request_id(request_id);
  return request;
}

std::shared_ptr<grpc::Channel> Connect(const std::string& address) {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(64 << 20);
  args.SetMaxSendMessageSize(64 << 20);
  return grpc::CreateCustomChannel(address, grpc::InsecureChannelCredentials(), args);
}

grpc::Status RawUnaryCall(grpc::Channel* channel, const std::string& method,
                          const std::string& request, std::string* response) {
  grpc::GenericStub stub(channel->shared_from_this());
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  grpc::CompletionQueue cq;
  auto call = stub.PrepareUnaryCall(&context, method, ToBuffer(request), &cq);
  call->StartCall();
  grpc::ByteBuffer reply;
  grpc::Status status;
  call->Finish(&reply, &status, reinterpret_cast<void*>(1));
  void* tag = nullptr;
  bool ok = false;
  cq.Next(&tag, &ok);
  if (status.ok()) *response = FromBuffer(reply);
  cq.Shutdown();
  while (cq.Next(&tag, &ok)) {
  }
  return status;
}

grpc::Status RawBidi(grpc::Channel* channel, const std::string& method,
                     const std::vector<std::string>& frames, std::vector<std::string>* responses) {
  grpc::GenericStub stub(channel->shared_from_this());
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
  grpc::CompletionQueue cq;
  auto call = stub.PrepareCall(&context, method, &cq);
  grpc::Status status;
  responses->clear();
  call->StartCall(reinterpret_cast<void*>(1));
  bool open = Next(&cq);
  for (size_t i = 0; open && i < frames.size(); ++i) {
    call->Write(ToBuffer(frames[i]), reinterpret_cast<void*>(2));
    open = Next(&cq);
    if (!open) break;
    grpc::ByteBuffer reply;
    call->Read(&reply, reinterpret_cast<void*>(3));
    open = Next(&cq);
    if (open) responses->push_back(FromBuffer(reply));
  }
  if (open) {
    call->WritesDone(reinterpret_cast<void*>(4));
    Next(&cq);
  }
  call->Finish(&status, reinterpret_cast<void*>(5));
  Next(&cq);
  cq.Shutdown();
  void* tag = nullptr;
  bool got = false;
  while (cq.Next(&tag, &got)) {
  }
  return status;
}

grpc::Status RawBidiOnce(grpc::Channel* channel, const std::string& method,
                         const std::string& request, std::string* response) {
  std::vector<std::string> responses;
  const grpc::Status status = RawBidi(channel, method, {request}, &responses);
  if (status.ok() && responses.empty()) return grpc::Status(grpc::StatusCode::UNKNOWN, "no response read");
  if (!responses.empty()) *response = responses.front();
  return status;
}

grpc::Status HealthCheck(grpc::Channel* channel, const std::string& service, int* serving_status) {
  std::string reply;
  grpc::Status status =
      RawUnaryCall(channel, "/grpc.health.v1.Health/Check", StringField(1, service), &reply);
  if (!status.ok()) return status;
  google::protobuf::UnknownFieldSet fields;
  if (!fields.ParseFromString(reply)) return grpc::Status(grpc::StatusCode::INTERNAL, "bad reply");
  *serving_status = 0;  // proto3: an absent enum is 0 (UNKNOWN)
  for (int i = 0; i < fields.field_count(); ++i) {
    if (fields.field(i).number() == 1) *serving_status = static_cast<int>(fields.field(i).varint());
  }
  return status;
}

grpc::Status ListServicesByReflection(grpc::Channel* channel, std::vector<std::string>* services) {
  std::string reply;
  // ServerReflectionRequest { list_services = 7: "*" }
  grpc::Status status = RawBidiOnce(
      channel, "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo",
      StringField(7, "*"), &reply);
  if (!status.ok()) return status;
  google::protobuf::UnknownFieldSet fields;
  if (!fields.ParseFromString(reply)) return grpc::Status(grpc::StatusCode::INTERNAL, "bad reply");
  for (int i = 0; i < fields.field_count(); ++i) {
    if (fields.field(i).number() != 6) continue;  // list_services_response
    google::protobuf::UnknownFieldSet list;
    list.ParseFromString(fields.field(i).length_delimited());
    for (int j = 0; j < list.field_count(); ++j) {
      google::protobuf::UnknownFieldSet service;
      service.ParseFromString(list.field(j).length_delimited());
      for (int k = 0; k < service.field_count(); ++k) {
        if (service.field(k).number() == 1) services->push_back(service.field(k).length_delimited());
      }
    }
  }
  return status;
}

int ListenOnLoopback(int* port) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t length = sizeof(addr);
  if (fd < 0 || bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0 || listen(fd, 16) != 0 ||
      getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &length) != 0) {
    if (fd >= 0) close(fd);
    return -1;
  }
  *port = ntohs(addr.sin_port);
  return fd;
}

std::string HttpGet(const std::string& address, const std::string& path, const std::string& headers) {
  const size_t colon = address.rfind(':');
  if (colon == std::string::npos) return "";
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(std::stoi(address.substr(colon + 1))));
  if (inet_pton(AF_INET, address.substr(0, colon).c_str(), &addr.sin_addr) != 1) return "";
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return "";
  timeval timeout{5, 0};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof(timeout));
  std::string out;
  if (connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) == 0) {
    const std::string request = "GET " + path + " HTTP/1.0\r\nHost: test\r\n" + headers + "\r\n";
    if (send(fd, request.data(), request.size(), 0) == static_cast<ssize_t>(request.size())) {
      char buffer[4096];
      for (ssize_t n; (n = recv(fd, buffer, sizeof(buffer), 0)) > 0;) out.append(buffer, n);
    }
  }
  close(fd);
  return out;
}

double MetricValue(const std::string& metrics_text, const std::string& series) {
  std::istringstream lines(metrics_text);
  for (std::string line; std::getline(lines, line);) {
    if (line.rfind(series + " ", 0) == 0) return std::stod(line.substr(series.size() + 1));
  }
  return -1;
}

}  // namespace cpfloc::testing
