#pragma once
// Scaffolding the streaming RPCs share: admission under
// max_concurrent_streams, and a client stream handled one message at a time
// on a worker.
#include <string>

#include "server/service.h"

namespace cairn::server {

// A streaming call's admission: its caller's credentials and rate limit,
// then a slot under max_concurrent_streams, given back when its owner (a
// reactor) is destroyed.
class StreamSlot {
 public:
  StreamSlot() = default;
  StreamSlot(const StreamSlot&) = delete;
  StreamSlot& operator=(const StreamSlot&) = delete;
  ~StreamSlot() { Release(); }
  // Frees the slot; called as the call finishes, before its status goes
  // out, so a client that has seen the status can open a stream in its place.
  void Release() {
    if (svc_) svc_->ReleaseStream();
    svc_ = nullptr;
  }
  // OK when admitted; else the auth status, or RESOURCE_EXHAUSTED naming the limit.
  grpc::Status Acquire(MapServiceImpl* svc, grpc::CallbackServerContext* ctx, const char* method) {
    if (auto st = svc->Authorize(ctx, method, &caller_); !st.ok()) return st;
    if (!svc->AcquireStream())
      return Exhausted("too many concurrent streams (limit " + std::to_string(svc->config().max_concurrent_streams) +
                       "); retry later");
    svc_ = svc;
    return grpc::Status::OK;
  }
  const Caller& caller() const { return caller_; }

 private:
  MapServiceImpl* svc_ = nullptr;
  Caller caller_;
};

// A client stream whose messages are handled in order on a store worker
// (ingest): the
// next read starts only after a message was handled, so a stream holds one
// message in memory. A message's error ends the call, naming the message.
// Subclasses implement Handle, EndOfStream and Detail; create with New().
template <class Req, class Resp>
class OrderedReadReactor : public grpc::ServerReadReactor<Req> {
 public:
  template <class Derived, class... Args>
  static Derived* New(Args&&... args) {
    auto* r = new Derived(std::forward<Args>(args)...);
    r->Start();  // after construction: the first read may complete on another thread at once
    return r;
  }
  void OnReadDone(bool ok) override {
    const bool queued = svc_->store_work().TrySubmit([this, ok] {
      if (ctx_->IsCancelled()) return Done(Cancelled("cancelled by the client"));
      if (!ok) return Done(EndOfStream());  // the client half-closed
      if (auto st = Handle(req_); !st.ok())
        return Done(grpc::Status(st.error_code(), "message " + std::to_string(messages_) + ": " + st.error_message()));
      ++messages_;
      this->StartRead(&req_);
    });
    if (!queued) Done(Exhausted("server work queue is full; retry the stream later (ingest is idempotent)"));
  }
  void OnDone() override { delete this; }

 protected:
  OrderedReadReactor(MapServiceImpl* svc, grpc::CallbackServerContext* ctx, Resp* resp, const char* method)
      : svc_(svc), ctx_(ctx), resp_(resp), method_(method) {}
  virtual ~OrderedReadReactor() = default;
  virtual grpc::Status Handle(const Req& message) = 0;
  virtual grpc::Status EndOfStream() = 0;  // what the call finishes with after the last message
  virtual std::string Detail() const = 0;  // counters for the log line
  const Caller& caller() const { return slot_.caller(); }  // as authorized

  MapServiceImpl* svc_;
  grpc::CallbackServerContext* ctx_;
  Resp* resp_;

 private:
  void Start() {
    if (auto st = slot_.Acquire(svc_, ctx_, method_); !st.ok()) return Done(st);
    this->StartRead(&req_);
  }
  void Done(const grpc::Status& st) {
    svc_->LogCall(method_, ctx_, slot_.caller(), st, start_, Detail());
    slot_.Release();
    this->Finish(st);
  }

  const char* method_;
  Req req_;
  StreamSlot slot_;  // released when the call finishes
  int messages_ = 0;
  MapServiceImpl::Clock::time_point start_ = MapServiceImpl::Clock::now();
};

}  // namespace cairn::server
