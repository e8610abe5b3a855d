#include "server/metrics_http_server.h"

#include <spdlog/spdlog.h>

#include <boost/asio/buffer.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/read_until.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/streambuf.hpp>
#include <boost/asio/write.hpp>
#include <algorithm>
#include <atomic>
#include <cctype>
#include <charconv>
#include <thread>

namespace cpfloc::server {

namespace asio = boost::asio;
using asio::ip::tcp;

Status SplitHostPort(const std::string& address, const std::string& field, std::string* host,
                     int* port) {
  const size_t colon = address.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == address.size()) {
    return InvalidArgumentError(field + " is '" + address + "'; expected HOST:PORT");
  }
  std::string h = address.substr(0, colon);
  if (h.size() >= 2 && h.front() == '[' && h.back() == ']') h = h.substr(1, h.size() - 2);
  int p = -1;
  const std::string port_text = address.substr(colon + 1);
  auto [end, error] = std::from_chars(port_text.data(), port_text.data() + port_text.size(), p);
  if (error != std::errc() || end != port_text.data() + port_text.size() || p < 0 || p > 65535) {
    return InvalidArgumentError(field + " is '" + address + "'; the port must be in [0, 65535]");
  }
  *host = h;
  *port = p;
  return Status::Ok();
}

namespace {

// One scrape: read the request head, answer, close.
class Connection : public std::enable_shared_from_this<Connection> {
 public:
  Connection(tcp::socket socket, const MetricsHttpServer::Renderer& render,
             const MetricsHttpServer::HealthCheck& live, const MetricsHttpServer::HealthCheck& ready,
             const MetricsHttpServer::Authorizer& authorize, std::atomic<size_t>& open)
      : socket_(std::move(socket)), timer_(socket_.get_executor()), render_(render), live_(live),
        ready_(ready), authorize_(authorize), open_(open), request_(8192) {
    ++open_;
  }
  ~Connection() { --open_; }

  void Start() {
    auto self = shared_from_this();
    timer_.expires_after(std::chrono::seconds(5));
    timer_.async_wait([self](const boost::system::error_code& error) {
      if (!error) {
        boost::system::error_code ignored;
        self->socket_.close(ignored);
      }
    });
    asio::async_read_until(socket_, request_, "\r\n\r\n",
                           [self](const boost::system::error_code& error, size_t) {
                             if (error) {
                               self->timer_.cancel();
                               return;
                             }
                             self->Respond();
                           });
  }

 private:
  void Respond() {
    std::istream stream(&request_);
    std::string method, target, line, authorization;
    stream >> method >> target;
    std::getline(stream, line);  // the rest of the request line
    while (std::getline(stream, line) && line != "\r" && !line.empty()) {
      const size_t colon = line.find(':');
      if (colon == std::string::npos) continue;
      std::string name = line.substr(0, colon);
      for (char& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      if (name == "authorization") {
        authorization = line.substr(colon + 1);
        if (!authorization.empty() && authorization.back() == '\r') authorization.pop_back();
      }
    }
    std::string body, status = "200 OK", type = "text/plain; version=0.0.4; charset=utf-8", extra;
    const bool metrics = target == "/metrics" || target.rfind("/metrics?", 0) == 0;
    const int allowed = metrics && authorize_ ? authorize_(authorization) : 200;
    if (method != "GET") {
      status = "405 Method Not Allowed";
      body = "only GET\n";
      type = "text/plain";
    } else if (metrics && allowed != 200) {
      status = allowed == 403 ? "403 Forbidden" : "401 Unauthorized";
      body = allowed == 403 ? "this token may not read the metrics\n"
                            : "send 'Authorization: Bearer TOKEN' (metrics.token_file)\n";
      type = "text/plain";
      if (allowed != 403) extra = "WWW-Authenticate: Bearer realm=\"cpfloc-metrics\"\r\n";
    } else if (metrics) {
      body = render_();
    } else if (target == "/healthz" || target == "/readyz") {
      const MetricsHttpServer::HealthCheck& check = target == "/healthz" ? live_ : ready_;
      const std::string reason = check ? check() : std::string();
      if (!reason.empty()) status = "503 Service Unavailable";
      body = reason.empty() ? "ok\n" : "not ready: " + reason + "\n";
      type = "text/plain";
    } else {
      status = "404 Not Found";
      body = "try /metrics, /healthz or /readyz\n";
      type = "text/plain";
    }
    response_ = "HTTP/1.0 " + status + "\r\nContent-Type: " + type +
                "\r\nContent-Length: " + std::to_string(body.size()) + "\r\n" + extra +
                "Connection: close\r\n\r\n" + body;
    auto self = shared_from_this();
    asio::async_write(socket_, asio::buffer(response_),
                      [self](const boost::system::error_code&, size_t) {
                        boost::system::error_code ignored;
                        self->socket_.shutdown(tcp::socket::shutdown_both, ignored);
                        self->socket_.close(ignored);
                        self->timer_.cancel();
                      });
  }

  tcp::socket socket_;
  asio::steady_timer timer_;
  const MetricsHttpServer::Renderer& render_;
  const MetricsHttpServer::HealthCheck& live_;
  const MetricsHttpServer::HealthCheck& ready_;
  const MetricsHttpServer::Authorizer& authorize_;
  std::atomic<size_t>& open_;
  asio::streambuf request_;
  std::string response_;
};

}  // namespace

struct MetricsHttpServer::Impl {
  // Declared before `io`: the connections that `io` still holds at destruction refer to them.
  Renderer render;
  HealthCheck live;
  HealthCheck ready;
  Authorizer authorize;
  std::atomic<size_t> open{0};
  std::atomic<uint64_t> accept_errors{0};
  int backoff_ms = 0;
  asio::io_context io;
  tcp::acceptor acceptor{io};
  asio::steady_timer retry{io};
  std::thread thread;

  void Accept() {
    if (open.load() >= kMaxConnections) {  // full: look again shortly, leave the rest queued
      RetryAfter(10);
      return;
    }
    acceptor.async_accept([this](const boost::system::error_code& error, tcp::socket socket) {
      if (error == asio::error::operation_aborted) return;
      if (error) {
        // EMFILE and the like: wait for descriptors to come back instead of spinning.
        ++accept_errors;
        backoff_ms = std::clamp(backoff_ms * 2, 10, 1000);
        if (accept_errors.load() == 1 || backoff_ms == 1000) {
          spdlog::warn("metrics listener: accept failed ({}); retrying in {} ms", error.message(), backoff_ms);
        }
        RetryAfter(backoff_ms);
        return;
      }
      backoff_ms = 0;
      std::make_shared<Connection>(std::move(socket), render, live, ready, authorize, open)->Start();
      Accept();
    });
  }

  void RetryAfter(int ms) {
    retry.expires_after(std::chrono::milliseconds(ms));
    retry.async_wait([this](const boost::system::error_code& error) {
      if (!error) Accept();
    });
  }
};

StatusOr<std::unique_ptr<MetricsHttpServer>> MetricsHttpServer::Start(const std::string& address,
                                                                       Renderer render, HealthCheck live,
                                                                       HealthCheck ready, Authorizer authorize) {
  std::string host;
  int port = 0;
  CPFLOC_RETURN_IF_ERROR(SplitHostPort(address, "metrics_listen", &host, &port));
  std::unique_ptr<MetricsHttpServer> server(new MetricsHttpServer());
  server->impl_ = std::make_unique<Impl>();
  Impl& impl = *server->impl_;
  impl.render = std::move(render);
  impl.live = std::move(live);
  impl.ready = std::move(ready);
  impl.authorize = std::move(authorize);
  boost::system::error_code error;
  const auto ip = asio::ip::make_address(host == "localhost" ? "127.0.0.1" : host, error);
  if (error) {
    return InvalidArgumentError("metrics_listen host '" + host + "' is not an IP address");
  }
  const tcp::endpoint endpoint(ip, static_cast<unsigned short>(port));
  impl.acceptor.open(endpoint.protocol(), error);
  if (!error) impl.acceptor.set_option(tcp::acceptor::reuse_address(true), error);
  if (!error) impl.acceptor.bind(endpoint, error);
  if (!error) impl.acceptor.listen(asio::socket_base::max_listen_connections, error);
  if (error) {
    return UnavailableError("cannot listen for metrics on '" + address + "': " + error.message());
  }
  const auto bound = impl.acceptor.local_endpoint();
  const std::string bound_host = bound.address().is_v6() ? "[" + bound.address().to_string() + "]"
                                                         : bound.address().to_string();
  server->address_ = bound_host + ":" + std::to_string(bound.port());
  impl.Accept();
  impl.thread = std::thread([&impl] { impl.io.run(); });
  return server;
}

void MetricsHttpServer::Stop() {
  if (!impl_ || !impl_->thread.joinable()) return;
  asio::post(impl_->io, [impl = impl_.get()] {
    boost::system::error_code ignored;
    impl->acceptor.close(ignored);
    impl->retry.cancel();
  });
  impl_->io.stop();
  impl_->thread.join();
}

uint64_t MetricsHttpServer::accept_errors() const { return impl_ ? impl_->accept_errors.load() : 0; }

MetricsHttpServer::~MetricsHttpServer() { Stop(); }

}  // namespace cpfloc::server
