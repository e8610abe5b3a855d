// Client helpers for the server tests: requests from castle queries, raw (schema-less) gRPC
// calls for the standard health and reflection services, and an HTTP GET for /metrics.
#pragma once

#include <grpcpp/grpcpp.h>

#include <memory>
#include <string>
#include <vector>

#include "cpfloc/v1/localization.grpc.pb.h"
#include "pipeline/query.h"

namespace cpfloc::testing {

v1::LocalizeRequest MakeLocalizeRequest(const Query& query, const std::string& model,
                                        const std::string& request_id);

std::shared_ptr<grpc::Channel> Connect(const std::string& address);

// One unary call with serialized bytes; returns the response bytes.
grpc::Status RawUnaryCall(grpc::Channel* channel, const std::string& method,
                          const std::string& request, std::string* response);
// A bidirectional call: per frame, writes it and reads one response; stops at the first failed
// read (the server ended the call), half-closes, and returns the final status.
grpc::Status RawBidi(grpc::Channel* channel, const std::string& method,
                     const std::vector<std::string>& frames, std::vector<std::string>* responses);
// A bidirectional call: writes `request`, reads one response, closes.
grpc::Status RawBidiOnce(grpc::Channel* channel, const std::string& method,
                         const std::string& request, std::string* response);

// grpc.health.v1.Health/Check: the status enum (1 SERVING, 2 NOT_SERVING) or the call's error.
grpc::Status HealthCheck(grpc::Channel* channel, const std::string& service, int* serving_status);
// grpc.reflection.v1alpha list_services: the service names.
grpc::Status ListServicesByReflection(grpc::Channel* channel, std::vector<std::string>* services);

// A TCP socket listening on 127.0.0.1 at a free port (that accepts nothing by itself); -1 on
// failure. `port` receives the port.
int ListenOnLoopback(int* port);

// Plain HTTP/1.0 GET; the whole response (head and body); "" when the connection fails.
// `headers`: extra header lines, each ending in "\r\n".
std::string HttpGet(const std::string& address, const std::string& path, const std::string& headers = "");
// The value of the sample line starting with `series` (e.g. `cpfloc_requests_total{model="a",
// status="OK"}`), or -1 when absent.
double MetricValue(const std::string& metrics_text, const std::string& series);

}  // namespace cpfloc::testing
