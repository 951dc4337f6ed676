// The /metrics HTTP endpoint (cpp-httplib, kept to this file).
#include <httplib.h>

#include <thread>

#include "server/metrics.h"

namespace cairn::server {

struct MetricsEndpoint::Impl {
  httplib::Server http;
  std::thread thread;
};

MetricsEndpoint::MetricsEndpoint(const Metrics& metrics, std::string listen)
    : metrics_(metrics), listen_(std::move(listen)) {}

MetricsEndpoint::~MetricsEndpoint() { Stop(); }

bool MetricsEndpoint::Start(std::string* error) {
  const size_t colon = listen_.rfind(':');
  if (colon == std::string::npos) {
    *error = "metrics_listen '" + listen_ + "' must be host:port";
    return false;
  }
  std::string host = listen_.substr(0, colon);
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
  int port = 0;
  try {
    port = std::stoi(listen_.substr(colon + 1));
  } catch (...) {
    *error = "metrics_listen '" + listen_ + "': the port is not a number";
    return false;
  }
  impl_ = std::make_unique<Impl>();
  impl_->http.Get("/metrics", [this](const httplib::Request&, httplib::Response& res) {
    res.set_content(metrics_.Render(), "text/plain; version=0.0.4; charset=utf-8");
  });
  impl_->http.Get("/healthz",
                  [](const httplib::Request&, httplib::Response& res) { res.set_content("ok\n", "text/plain"); });
  port_ = port == 0 ? impl_->http.bind_to_any_port(host) : (impl_->http.bind_to_port(host, port) ? port : -1);
  if (port_ <= 0) {
    *error = "cannot listen on metrics_listen " + listen_ + " (address in use or malformed?)";
    impl_.reset();
    return false;
  }
  impl_->thread = std::thread([this] { impl_->http.listen_after_bind(); });
  return true;
}

void MetricsEndpoint::Stop() {
  if (!impl_) return;
  impl_->http.stop();
  if (impl_->thread.joinable()) impl_->thread.join();
  impl_.reset();
}

}  // namespace cairn::server
