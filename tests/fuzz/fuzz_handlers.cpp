// The RPC handlers themselves: a real MapServiceImpl (learned model loaded)
// on a SQLite map in a temporary directory, reached through the server's
// in-process channel, fed request messages parsed from the fuzz bytes. Every
// check, conversion, store call, query and reply runs as for a network
// client. The map starts with a committed session "seed" (four street
// corners) and an open session "open", so requests that name them reach the
// store and the index. Built in the sanitizer build (CAIRN_SANITIZE with
// clang, scripts/test-sanitized.sh); run by scripts/fuzz.sh.
//
// Input: byte 0 picks the RPC (mod 13) and, for streams, how many times the
// message is sent (byte 0 / 13 mod 3, plus 1); the rest is the request.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>

#include <google/protobuf/stubs/logging.h>
#include <grpcpp/grpcpp.h>
#include <spdlog/spdlog.h>

#include "cairn/v1/cairn.grpc.pb.h"
#include "learned/learned_model.h"
#include "server/credentials.h"
#include "server/map_state.h"
#include "server/service.h"
#include "support/synthetic.h"

namespace {

using namespace cairn;
namespace fs = std::filesystem;

struct Harness {
  fs::path dir;
  server::ServerConfig config;
  std::unique_ptr<server::MapState> state;
  std::unique_ptr<server::Authorizer> auth;
  std::unique_ptr<server::WorkQueue> work, store_work;
  std::unique_ptr<server::Metrics> metrics;
  std::unique_ptr<server::MapServiceImpl> service;
  std::unique_ptr<grpc::Server> server;
  std::unique_ptr<v1::MapService::Stub> stub;
};

[[noreturn]] void Die(const std::string& what) {
  std::fprintf(stderr, "fuzz_handlers: set-up failed: %s\n", what.c_str());
  std::abort();
}

std::unique_ptr<grpc::ClientContext> Context() {
  auto ctx = std::make_unique<grpc::ClientContext>();
  ctx->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(8));
  return ctx;
}

void Seed(Harness& h) {
  auto check = [](const grpc::Status& st, const char* what) {
    if (!st.ok()) Die(std::string(what) + ": " + st.error_message());
  };
  for (const char* id : {"seed", "open"}) {
    v1::CreateSessionRequest req;
    req.set_id(id);
    req.set_sensor("os1-64");
    v1::CreateSessionResponse resp;
    check(h.stub->CreateSession(Context().get(), req, &resp), "CreateSession");
  }
  v1::IngestSubmapsRequest ing;
  for (int i = 0; i < 4; ++i)
    *ing.add_submaps() = testing::WireSubmap("seed/" + std::to_string(i), "seed", testing::Street(3000, 11 + i),
                                             testing::At(30.0 * i, 0, 0, 0.2 * i));
  auto ctx = Context();
  v1::IngestSubmapsResponse ing_resp;
  auto writer = h.stub->IngestSubmaps(ctx.get(), &ing_resp);
  writer->Write(ing);
  writer->WritesDone();
  check(writer->Finish(), "IngestSubmaps");
  v1::CommitSessionRequest commit;
  commit.set_session_id("seed");
  v1::CommitSessionResponse commit_resp;
  check(h.stub->CommitSession(Context().get(), commit, &commit_resp), "CommitSession");
}

Harness& Get() {
  static Harness* h = [] {
    auto* x = new Harness;
    x->dir = fs::temp_directory_path() / ("cairn-fuzz-handlers-" + std::to_string(::getpid()));
    fs::create_directories(x->dir);
    x->config.store_path = (x->dir / "map.db").string();
    x->config.workers = 1;
    x->config.follow_ms = 0;
    x->config.max_points_per_cloud = 200'000;
    StoreConfig store;
    store.spec = x->config.store_path;
    PlaceConfig place;
    auto model = LoadLearnedModel(std::string(CAIRN_SOURCE_DIR) + "/models/cairn-learned.safetensors");
    if (!model) Die(model.error());
    place.learned = std::make_shared<const LearnedModel>(std::move(model).value());
    auto state = server::MapState::Open(store, place);
    if (!state) Die(state.error());
    x->state = std::move(state).value();
    auto auth = server::MakeAuthConfig(x->config);
    if (!auth) Die(auth.error());
    x->auth = std::make_unique<server::Authorizer>(std::move(auth).value());
    x->work = std::make_unique<server::WorkQueue>(x->config.workers, x->config.max_queued_jobs);
    x->store_work = std::make_unique<server::WorkQueue>(1, x->config.max_queued_jobs);
    x->metrics = std::make_unique<server::Metrics>();
    x->service = std::make_unique<server::MapServiceImpl>(x->config, *x->state, *x->work, *x->store_work, *x->auth,
                                                         *x->metrics);
    grpc::ServerBuilder builder;
    builder.SetMaxReceiveMessageSize(x->config.max_message_bytes);
    builder.RegisterService(x->service.get());
    x->server = builder.BuildAndStart();
    if (!x->server) Die("the in-process server did not start");
    if (auto n = x->state->Rebuild(); !n) Die(n.error());
    grpc::ChannelArguments args;
    args.SetMaxReceiveMessageSize(x->config.max_message_bytes);
    args.SetMaxSendMessageSize(x->config.max_message_bytes);
    x->stub = v1::MapService::NewStub(x->server->InProcessChannel(args));
    Seed(*x);
    std::atexit([] { fs::remove_all(fs::temp_directory_path() / ("cairn-fuzz-handlers-" + std::to_string(::getpid()))); });
    return x;
  }();
  return *h;
}

// A status the handlers must never give for a request, whatever its bytes:
// INTERNAL or UNKNOWN means a handler failed in a way it did not report.
void CheckStatus(const grpc::Status& st, const char* rpc) {
  if (st.error_code() == grpc::StatusCode::INTERNAL || st.error_code() == grpc::StatusCode::UNKNOWN) {
    std::fprintf(stderr, "fuzz_handlers: %s answered %d: %s\n", rpc, int(st.error_code()), st.error_message().c_str());
    std::abort();
  }
}

using Stub = v1::MapService::Stub;

// Each RPC by its stub method: the request and response types follow from it.
template <class Req, class Resp>
void Unary(const void* body, int n, const char* rpc,
           grpc::Status (Stub::*call)(grpc::ClientContext*, const Req&, Resp*)) {
  Req req;
  if (!req.ParseFromArray(body, n)) return;
  Resp resp;
  CheckStatus((Get().stub.get()->*call)(Context().get(), req, &resp), rpc);
}

template <class Req, class Resp>
void ClientStream(const void* body, int n, int times, const char* rpc,
                  std::unique_ptr<grpc::ClientWriter<Req>> (Stub::*open)(grpc::ClientContext*, Resp*)) {
  Req req;
  if (!req.ParseFromArray(body, n)) return;
  auto ctx = Context();
  Resp resp;
  auto writer = (Get().stub.get()->*open)(ctx.get(), &resp);
  for (int i = 0; i < times && writer->Write(req); ++i) {
  }
  writer->WritesDone();
  CheckStatus(writer->Finish(), rpc);
}

template <class Req, class Resp>
void BidiStream(const void* body, int n, int times, const char* rpc,
                std::unique_ptr<grpc::ClientReaderWriter<Req, Resp>> (Stub::*open)(grpc::ClientContext*)) {
  Req req;
  if (!req.ParseFromArray(body, n)) return;
  auto ctx = Context();
  auto stream = (Get().stub.get()->*open)(ctx.get());
  Resp resp;
  for (int i = 0; i < times && stream->Write(req); ++i)
    if (!stream->Read(&resp)) break;
  stream->WritesDone();
  while (stream->Read(&resp)) {
  }
  CheckStatus(stream->Finish(), rpc);
}

template <class Req, class Resp>
void ServerStream(const void* body, int n, const char* rpc,
                  std::unique_ptr<grpc::ClientReader<Resp>> (Stub::*open)(grpc::ClientContext*, const Req&)) {
  Req req;
  if (!req.ParseFromArray(body, n)) return;
  auto ctx = Context();
  auto reader = (Get().stub.get()->*open)(ctx.get(), req);
  Resp resp;
  while (reader->Read(&resp)) {
  }
  CheckStatus(reader->Finish(), rpc);
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  google::protobuf::SetLogHandler(nullptr);  // bad UTF-8 in string fields is logged per input
  spdlog::set_level(spdlog::level::off);      // one call log line per input otherwise
  Get();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const void* body = data + 1;
  const int n = static_cast<int>(size - 1);
  const int times = 1 + (data[0] / 13) % 3;
  switch (data[0] % 13) {
    case 0: Unary(body, n, "CreateSession", &Stub::CreateSession); break;
    case 1: Unary(body, n, "CommitSession", &Stub::CommitSession); break;
    case 2: Unary(body, n, "AbortSession", &Stub::AbortSession); break;
    case 3: Unary(body, n, "ListSessions", &Stub::ListSessions); break;
    case 4: Unary(body, n, "DeleteSession", &Stub::DeleteSession); break;
    case 5: ClientStream(body, n, times, "IngestSubmaps", &Stub::IngestSubmaps); break;
    case 6: BidiStream(body, n, times, "IngestSubmapsAcked", &Stub::IngestSubmapsAcked); break;
    case 7: ClientStream(body, n, times, "IngestScans", &Stub::IngestScans); break;
    case 8: Unary(body, n, "QueryPlace", &Stub::QueryPlace); break;
    case 9: BidiStream(body, n, times, "Localize", &Stub::Localize); break;
    case 10: ServerStream(body, n, "GetSubmaps", &Stub::GetSubmaps); break;
    case 11: ServerStream(body, n, "GetRegion", &Stub::GetRegion); break;
    default: Unary(body, n, "GetMapInfo", &Stub::GetMapInfo); break;
  }
  return 0;
}
