// The protocol as an outside client meets it, against the real cairn-server
// on loopback, with synthetic clouds (no ../shared/data needed): health and
// reflection, hostile payloads (a Draco header claiming 1.2e9 points),
// extreme values, the id grammar, log fields, statuses, acknowledged
// ingest, region bounds, and the CLI's file names and map-frame precision.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <sstream>
#include <thread>
#include <condition_variable>
#include <mutex>

#include <grpcpp/generic/generic_stub.h>

#include "api/convert.h"
#include "client/cairn_client.h"
#include "codec/draco_codec.h"
#include "codec/packed_codec.h"
#include "common/crc32.h"
#include "grpc/reflection/v1/reflection.grpc.pb.h"
#include "support/server_process.h"
#include "support/synthetic.h"

namespace cairn {
namespace {

namespace fs = std::filesystem;
using client::Client;
using client::ClientConfig;
using testing::At;
using testing::Street;
using testing::WireSubmap;

// A valid CRND frame around a valid Draco payload whose own header claims
// `draco_points` points (the frame keeps the true count, CRC recomputed):
// the outside client's crash payload.
std::string LyingDracoBlob(const PointCloud& cloud, uint32_t draco_points) {
  auto blob = EncodeDraco(cloud);
  EXPECT_TRUE(blob.ok()) << blob.error();
  std::string b = *blob;
  // Draco header: "DRACO", major, minor, encoder type, method, u16 flags; then i32 points.
  const size_t at = kDracoHeaderBytes + 11;
  std::memcpy(b.data() + at, &draco_points, 4);
  const uint32_t crc = Crc32(std::string_view(b).substr(kDracoHeaderBytes));
  std::memcpy(b.data() + 16, &crc, 4);
  return b;
}

bool Has(const std::string& s, const std::string& what) { return s.find(what) != std::string::npos; }

class ProtocolTest : public ::testing::Test {
 protected:
  void SetUp() override {
    server_ = std::make_unique<testing::ServerProcess>(std::vector<std::string>{"--log-level", "info"});
    ASSERT_TRUE(server_->started()) << server_->error();
    Connect();
  }
  void Connect() {
    ClientConfig cc;
    cc.target = server_->target();
    cc.deadline = std::chrono::milliseconds(30'000);
    client_ = std::make_unique<Client>(cc);
    ASSERT_TRUE(client_->WaitConnected(std::chrono::seconds(10)));
  }
  void ExpectServing() {
    int status = -1;
    auto st = client_->HealthCheck("", &status);
    ASSERT_TRUE(st.ok()) << st.error_message();
    EXPECT_EQ(status, 1) << "the server must still be SERVING";
  }
  // Runs the `cairn` CLI; returns its exit code.
  int Cli(const std::vector<std::string>& args) {
    std::string cmd = std::string(CAIRN_CLI_BIN) + " --server " + server_->target();
    for (const auto& a : args) cmd += " '" + a + "'";
    cmd += " > /dev/null 2>&1";
    const int rc = std::system(cmd.c_str());
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  }

  std::unique_ptr<testing::ServerProcess> server_;
  std::unique_ptr<Client> client_;
};

TEST_F(ProtocolTest, HealthAnswersForTheServerAndPerService) {
  int status = -1;
  ASSERT_TRUE(client_->HealthCheck("", &status).ok());
  EXPECT_EQ(status, 1);
  auto st = client_->HealthCheck("cairn.v1.MapService", &status);
  ASSERT_TRUE(st.ok()) << st.error_message();
  EXPECT_EQ(status, 1) << "Kubernetes probes and load balancers ask per service";
  EXPECT_EQ(client_->HealthCheck("no.such.Service", &status).error_code(), grpc::StatusCode::NOT_FOUND);
}

// gRPC's own v1alpha, spoken as raw bytes: ServerReflectionRequest{list_services: ""}.
TEST_F(ProtocolTest, ReflectionV1AlphaListsTheMapService) {
  grpc::GenericStub stub(client_->channel());
  grpc::CompletionQueue cq;
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  auto call = stub.PrepareCall(&ctx, "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo", &cq);
  auto step = [&cq](intptr_t want) {
    void* tag = nullptr;
    bool ok = false;
    return cq.Next(&tag, &ok) && reinterpret_cast<intptr_t>(tag) == want && ok;
  };
  call->StartCall(reinterpret_cast<void*>(1));
  ASSERT_TRUE(step(1));
  const char request[] = {0x3a, 0x00};
  grpc::Slice slice(request, sizeof request);
  grpc::ByteBuffer out(&slice, 1);
  call->Write(out, reinterpret_cast<void*>(2));
  ASSERT_TRUE(step(2));
  grpc::ByteBuffer in;
  call->Read(&in, reinterpret_cast<void*>(3));
  ASSERT_TRUE(step(3));
  std::vector<grpc::Slice> slices;
  ASSERT_TRUE(in.Dump(&slices).ok());
  std::string bytes;
  for (const auto& s : slices) bytes.append(reinterpret_cast<const char*>(s.begin()), s.size());
  EXPECT_TRUE(Has(bytes, "cairn.v1.MapService"));
  EXPECT_TRUE(Has(bytes, "grpc.health.v1.Health"));
  call->WritesDone(reinterpret_cast<void*>(4));
  ASSERT_TRUE(step(4));
  grpc::Status st;
  call->Finish(&st, reinterpret_cast<void*>(5));
  ASSERT_TRUE(step(5));
  EXPECT_TRUE(st.ok()) << st.error_message();
  cq.Shutdown();
  void* tag;
  bool ok;
  while (cq.Next(&tag, &ok)) {
  }
}

TEST_F(ProtocolTest, ReflectionV1ListsServicesAndServesTheApiDescriptor) {
  auto stub = grpc::reflection::v1::ServerReflection::NewStub(client_->channel());
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  auto stream = stub->ServerReflectionInfo(&ctx);
  grpc::reflection::v1::ServerReflectionRequest req;
  grpc::reflection::v1::ServerReflectionResponse resp;
  req.set_list_services("");
  ASSERT_TRUE(stream->Write(req));
  ASSERT_TRUE(stream->Read(&resp));
  std::set<std::string> names;
  for (const auto& s : resp.list_services_response().service()) names.insert(s.name());
  EXPECT_TRUE(names.count("cairn.v1.MapService"));
  EXPECT_TRUE(names.count("grpc.reflection.v1.ServerReflection"));

  req.set_file_containing_symbol("cairn.v1.MapService");
  ASSERT_TRUE(stream->Write(req));
  ASSERT_TRUE(stream->Read(&resp));
  ASSERT_GT(resp.file_descriptor_response().file_descriptor_proto_size(), 0);
  google::protobuf::FileDescriptorProto file;
  ASSERT_TRUE(file.ParseFromString(resp.file_descriptor_response().file_descriptor_proto(0)));
  EXPECT_EQ(file.name(), "cairn/v1/cairn.proto");
  bool has_service = false;
  for (const auto& s : file.service()) has_service |= s.name() == "MapService";
  EXPECT_TRUE(has_service);

  req.set_file_containing_symbol("cairn.v1.NoSuchThing");
  ASSERT_TRUE(stream->Write(req));
  ASSERT_TRUE(stream->Read(&resp));
  EXPECT_EQ(resp.error_response().error_code(), static_cast<int>(grpc::StatusCode::NOT_FOUND));
  stream->WritesDone();
  EXPECT_TRUE(stream->Finish().ok());
}

// Issue item 1: 18 KB of request made Draco allocate for 1.2e9 points.
TEST_F(ProtocolTest, DracoPayloadClaimingBillionsOfPointsIsRefusedOnEveryPath) {
  const std::string bomb = LyingDracoBlob(Street(), 1'200'000'000u);
  ASSERT_TRUE(client_->CreateSession("bomb", "bomb", "none").ok());
  {  // IngestSubmaps
    v1::Submap s = WireSubmap("bomb/0", "bomb", Street(), At(0, 0, 0));
    s.mutable_geometry()->mutable_draco()->set_blob(bomb);
    auto st = client_->IngestSubmaps({s});
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << st.error_message();
    EXPECT_TRUE(Has(st.error_message(), "submaps[0].geometry.draco.blob")) << st.error_message();
    EXPECT_TRUE(Has(st.error_message(), "1200000000")) << st.error_message();
  }
  v1::Scan scan;
  scan.mutable_cloud()->mutable_draco()->set_blob(bomb);
  {  // QueryPlace
    v1::LocalizationResult r;
    auto st = client_->QueryPlace(scan, &r);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << st.error_message();
    EXPECT_TRUE(Has(st.error_message(), "scan.cloud.draco.blob")) << st.error_message();
  }
  {  // Localize: the error comes inline
    auto stream = client_->OpenLocalize();
    ASSERT_TRUE(stream->Send(scan));
    v1::LocalizationResult r;
    ASSERT_TRUE(stream->Read(&r));
    EXPECT_EQ(r.error_code(), static_cast<int>(grpc::StatusCode::INVALID_ARGUMENT)) << r.error_message();
    EXPECT_TRUE(Has(r.error_message(), "scan.cloud.draco.blob")) << r.error_message();
    EXPECT_TRUE(stream->Finish().ok());
  }
  {  // IngestScans: a chunk
    client::PosedScan p;
    p.cloud = Street();
    p.pose = At(0, 0, 0);
    auto messages = client_->ScanMessages("bomb", 0, p);
    ASSERT_EQ(messages.size(), 1u);
    messages[0].mutable_cloud()->mutable_draco()->set_blob(bomb);
    auto stub = v1::MapService::NewStub(client_->channel());
    grpc::ClientContext ctx;
    v1::IngestScansResponse resp;
    auto writer = stub->IngestScans(&ctx, &resp);
    writer->Write(messages[0]);
    writer->WritesDone();
    auto st = writer->Finish();
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << st.error_message();
    EXPECT_TRUE(Has(st.error_message(), "cloud.draco.blob")) << st.error_message();
  }
  ExpectServing();
  v1::GetMapInfoResponse info;
  ASSERT_TRUE(client_->GetMapInfo(&info).ok());
  EXPECT_EQ(info.submap_count(), 0u);
}

// Issue item 6: the server trusted the error bound a Draco frame claims.
TEST_F(ProtocolTest, DracoFrameClaimingATighterBoundThanItsQuantizationIsRefused) {
  DracoEncodeConfig coarse;
  coarse.max_error_m = 0.5;
  auto blob = EncodeDraco(Street(), coarse);
  ASSERT_TRUE(blob.ok()) << blob.error();
  std::string lie = *blob;
  const float claimed = 0.001f;  // the frame's max error (not covered by the CRC)
  std::memcpy(lie.data() + 20, &claimed, 4);
  ASSERT_TRUE(client_->CreateSession("liar", "liar", "none").ok());
  v1::Submap s = WireSubmap("liar/0", "liar", Street(), At(0, 0, 0));
  s.mutable_geometry()->mutable_draco()->set_blob(lie);
  auto st = client_->IngestSubmaps({s});
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << st.error_message();
  EXPECT_TRUE(Has(st.error_message(), "claims")) << st.error_message();
  s.mutable_geometry()->mutable_draco()->set_blob(*blob);  // the honest frame is taken
  st = client_->IngestSubmaps({s});
  EXPECT_TRUE(st.ok()) << st.error_message();
}

// Packed scans (the CLI's default form) localize as the same points sent
// raw do; a damaged or lying packed frame is refused naming the field; a
// packed submap is stored as Draco like a raw one.
TEST_F(ProtocolTest, PackedScansLocalizeLikeRawOnesAndBadFramesAreRefused) {
  ASSERT_TRUE(client_->CreateSession("pk", "packed", "none").ok());
  const PointCloud here = Street(3000, 7), there = Street(3000, 8);
  v1::Submap packed_submap = WireSubmap("pk/1", "pk", there, At(200, 0, 0));
  *packed_submap.mutable_geometry() = api::PackedCloud(there).value();
  ASSERT_TRUE(client_->IngestSubmaps({WireSubmap("pk/0", "pk", here, At(0, 0, 0)), packed_submap}).ok());
  ASSERT_TRUE(client_->CommitSession("pk").ok());
  std::vector<v1::Submap> got;
  ASSERT_TRUE(client_->GetSubmaps({"pk/1"}, &got).ok());
  ASSERT_EQ(got.size(), 1u);
  ASSERT_TRUE(got[0].geometry().has_draco());
  auto stored = api::DecodeCloud(got[0].geometry(), 100'000, "geometry");
  ASSERT_TRUE(stored.ok()) << stored.error();
  EXPECT_EQ(stored->size(), there.size());

  for (const PointCloud* scan : {&here, &there}) {
    v1::Scan raw, packed;
    *raw.mutable_cloud() = api::RawCloud(*scan);
    *packed.mutable_cloud() = api::PackedCloud(*scan).value();
    v1::LocalizationResult a, b;
    ASSERT_TRUE(client_->QueryPlace(raw, &a).ok());
    ASSERT_TRUE(client_->QueryPlace(packed, &b).ok());
    ASSERT_GT(a.candidates_size(), 0);
    ASSERT_GT(b.candidates_size(), 0);
    EXPECT_EQ(b.candidates(0).submap_id(), a.candidates(0).submap_id());
    EXPECT_EQ(b.candidates(0).submap_id(), scan == &here ? "pk/0" : "pk/1");
    EXPECT_NEAR(b.pose_prior().pose().translation_m().x(), a.pose_prior().pose().translation_m().x(), 0.05);
  }

  const std::string good = api::PackedCloud(here).value().packed().blob();
  std::string flipped = good, lie = good;
  flipped[kPackedHeaderBytes + 10] ^= 0x33;
  const float claimed = 0.0001f;
  std::memcpy(lie.data() + 20, &claimed, 4);
  for (const auto& [bytes, needle] : {std::pair{flipped, "checksum"}, std::pair{lie, "cannot hold"}}) {
    v1::Scan q;
    q.mutable_cloud()->mutable_packed()->set_blob(bytes);
    v1::LocalizationResult r;
    auto st = client_->QueryPlace(q, &r);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << st.error_message();
    EXPECT_TRUE(Has(st.error_message(), "scan.cloud.packed.blob")) << st.error_message();
    EXPECT_TRUE(Has(st.error_message(), needle)) << st.error_message();
  }
  ExpectServing();
}

// Issue item 2: finite but absurd values.
TEST_F(ProtocolTest, AbsurdCoordinatesAndTranslationsAreRefusedNamingTheField) {
  ASSERT_TRUE(client_->CreateSession("far", "far", "none").ok());
  {  // one point at 3e38 among 3,000
    PointCloud c = Street();
    c.xyz[1234].x() = 3e38f;
    auto st = client_->IngestSubmaps({WireSubmap("far/raw", "far", c, At(0, 0, 0), /*draco=*/false)});
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << st.error_message();
    EXPECT_TRUE(Has(st.error_message(), "submaps[0].geometry.raw: point 1234")) << st.error_message();
    EXPECT_TRUE(Has(st.error_message(), "max_coordinate_m")) << st.error_message();
    // The client's encoder refuses to write a 1 cm bound it cannot keep.
    auto d = api::DracoCloud(c);
    EXPECT_FALSE(d.ok());
  }
  {  // a translation of 1e300
    auto st = client_->IngestSubmaps({WireSubmap("far/t", "far", Street(), At(1e300, 0, 0))});
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << st.error_message();
    EXPECT_TRUE(Has(st.error_message(), "submaps[0].origin.translation_m")) << st.error_message();
  }
  {  // a scan with a far point
    PointCloud c = Street();
    c.xyz[7].z() = -2e6f;
    v1::Scan q;
    *q.mutable_cloud() = api::RawCloud(c);
    v1::LocalizationResult r;
    auto st = client_->QueryPlace(q, &r);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << st.error_message();
    EXPECT_TRUE(Has(st.error_message(), "scan.cloud.raw: point 7")) << st.error_message();
  }
  // UTM-sized origins are fine, and the extent stays finite.
  ASSERT_TRUE(client_->IngestSubmaps({WireSubmap("far/utm", "far", Street(), At(500000, 5000000, 100))}).ok());
  ASSERT_TRUE(client_->CommitSession("far").ok());
  v1::GetMapInfoResponse info;
  ASSERT_TRUE(client_->GetMapInfo(&info).ok());
  EXPECT_EQ(info.submap_count(), 1u);
  EXPECT_TRUE(std::isfinite(info.extent().max_m().x()) && std::isfinite(info.extent().min_m().y()));
  EXPECT_NEAR(info.extent().min_m().y(), 5000000 - 20, 1.0);
}

// Issue item 4: ids become file names, log fields and SQL values.
TEST_F(ProtocolTest, IdsOutsideTheGrammarAreRefused) {
  const std::vector<std::string> bad = {
      "..", "a/../b", std::string("nul\0id", 6), "new\nline", "tab\tid", "a//b", "/lead", "trail/",
      ".",  "sp ace", std::string(257, 'a'),     "é"};
  for (const auto& id : bad) {
    auto st = client_->CreateSession(id, "n", "s");
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << "id " << ::testing::PrintToString(id);
    EXPECT_TRUE(Has(st.error_message(), "id ")) << st.error_message();
  }
  ASSERT_TRUE(client_->CreateSession("ok-1.2:3", "n", "s").ok());
  for (const auto& id : bad) {
    auto st = client_->IngestSubmaps({WireSubmap(id, "ok-1.2:3", Street(), At(0, 0, 0))});
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << "id " << ::testing::PrintToString(id);
    EXPECT_TRUE(Has(st.error_message(), "submaps[0].id")) << st.error_message();
  }
  std::vector<v1::Submap> got;
  EXPECT_EQ(client_->GetSubmaps({"ok/../x"}, &got).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(client_->DeleteSession("a\nb").error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  ExpectServing();
}

// Issue item 4 (logs) and 5: what the log says happened did happen.
TEST_F(ProtocolTest, LogLinesCannotBeForgedAndSayWhatHappened) {
  // With a learned model the server echoes a query's learned-features kind
  // in its error: a client-chosen string that reaches the log.
  server_ = std::make_unique<testing::ServerProcess>(
      std::vector<std::string>{"--log-level", "info", "--learned-model", CAIRN_LEARNED_MODEL});
  ASSERT_TRUE(server_->started()) << server_->error();
  Connect();
  const std::string forged = "x\ncall method=DeleteSession peer=ipv4:1.2.3.4 status=OK ms=0.1";
  EXPECT_EQ(client_->DeleteSession(forged).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  {  // a learned-features kind is echoed in the error message: escaped in the log
    v1::Scan q;
    q.mutable_learned_features()->set_kind(forged);
    v1::LocalizationResult r;
    EXPECT_FALSE(client_->QueryPlace(q, &r).ok());
  }
  {  // an empty Localize request says what QueryPlace says
    grpc::ClientContext ctx;
    auto stub = v1::MapService::NewStub(client_->channel());
    auto raw = stub->Localize(&ctx);
    ASSERT_TRUE(raw->Write(v1::LocalizeRequest{}));
    v1::LocalizeResponse resp;
    ASSERT_TRUE(raw->Read(&resp));
    EXPECT_EQ(resp.result().error_message(), "scan is missing");
    v1::LocalizationResult r;
    EXPECT_EQ(client_->QueryPlace(v1::Scan{}, &r).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    raw->WritesDone();
    EXPECT_TRUE(raw->Finish().ok());
  }
  {  // a cancelled Localize and an ingest stream whose client vanished
    auto stub = v1::MapService::NewStub(client_->channel());
    grpc::ClientContext lctx;
    auto loc = stub->Localize(&lctx);
    lctx.TryCancel();
    v1::LocalizeResponse lr;
    EXPECT_FALSE(loc->Read(&lr));
    loc->Finish();
    ASSERT_TRUE(client_->CreateSession("gone", "gone", "none").ok());
    grpc::ClientContext ictx;
    v1::IngestSubmapsResponse ir;
    auto ing = stub->IngestSubmaps(&ictx, &ir);
    v1::IngestSubmapsRequest m;
    *m.add_submaps() = WireSubmap("gone/0", "gone", Street(), At(0, 0, 0));
    ing->Write(m);
    ictx.TryCancel();
    ing->Finish();
  }
  // The server logs a call when it finishes: wait for both lines.
  std::string log;
  for (int i = 0; i < 100; ++i) {
    log = server_->Log();
    if (Has(log, "method=Localize") && Has(log, "method=IngestSubmaps")) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  std::istringstream lines(log);
  std::string line;
  int cancelled_localize = 0, ingest_lines = 0;
  while (std::getline(lines, line)) {
    // Every record starts with spdlog's "[time]": a line that does not is a forged record.
    if (!line.empty()) {
      EXPECT_EQ(line[0], '[') << "forged: " << line;
    }
    if (Has(line, "method=DeleteSession")) {
      EXPECT_TRUE(Has(line, "status=INVALID_ARGUMENT")) << line;
    }
    if (Has(line, "method=Localize") && Has(line, "results=0")) {
      EXPECT_TRUE(Has(line, "status=CANCELLED")) << "a cancelled stream logged as: " << line;
      ++cancelled_localize;
    }
    if (Has(line, "method=IngestSubmaps ")) {
      ++ingest_lines;
      EXPECT_TRUE(Has(line, "status=CANCELLED")) << "a vanished ingest client logged as: " << line;
    }
  }
  EXPECT_EQ(cancelled_localize, 1) << log;
  EXPECT_EQ(ingest_lines, 1) << log;
  EXPECT_TRUE(Has(log, "\\ncall method=DeleteSession")) << "the forged text is there, escaped";
}

// Issue item 5: bytes that do not parse as the request.
// One unary call of raw bytes to `method`; returns its status.
grpc::Status RawUnaryCall(const std::shared_ptr<grpc::Channel>& channel, const std::string& method,
                          const std::string& bytes) {
  grpc::GenericStub stub(channel);
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  grpc::Slice slice(bytes.data(), bytes.size());
  grpc::ByteBuffer request(&slice, 1), response;
  std::mutex mu;
  std::condition_variable cv;
  bool done = false;
  grpc::Status status(grpc::StatusCode::DEADLINE_EXCEEDED, "no answer within 15 s");
  stub.UnaryCall(&ctx, method, grpc::StubOptions(), &request, &response, [&](grpc::Status st) {
    std::lock_guard<std::mutex> lock(mu);
    status = st;
    done = true;
    cv.notify_one();
  });
  std::unique_lock<std::mutex> lock(mu);
  cv.wait_for(lock, std::chrono::seconds(15), [&] { return done; });
  return status;
}

TEST_F(ProtocolTest, UnparseableRequestBytesGetAStatusThatSaysSo) {
  const std::string garbage = "\xff\xff\xff\xff\x0f not a protobuf";
  const grpc::Status status = RawUnaryCall(client_->channel(), "/cairn.v1.MapService/QueryPlace", garbage);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << status.error_message();
  EXPECT_NE(status.error_message().find("cairn.v1.QueryPlaceRequest"), std::string::npos) << status.error_message();
  ExpectServing();
  // A method the server does not have stays UNIMPLEMENTED.
  EXPECT_EQ(RawUnaryCall(client_->channel(), "/cairn.v1.MapService/NoSuchMethod", garbage).error_code(),
            grpc::StatusCode::UNIMPLEMENTED);
}

// Issue item 6: a broken bulk ingest resumes where it broke off.
TEST_F(ProtocolTest, AcknowledgedBatchesSurviveACrashAndAResumeSendsOnlyTheRest) {
  ASSERT_TRUE(client_->CreateSession("bulk", "bulk", "none").ok());
  std::vector<v1::Submap> submaps;
  for (int i = 0; i < 4; ++i)
    submaps.push_back(WireSubmap("bulk/" + std::to_string(i), "bulk", Street(3000, 10 + i), At(30.0 * i, 0, 0)));
  {  // two messages acknowledged, then the server dies
    auto stub = v1::MapService::NewStub(client_->channel());
    grpc::ClientContext ctx;
    auto stream = stub->IngestSubmapsAcked(&ctx);
    for (int m = 0; m < 2; ++m) {
      v1::IngestSubmapsRequest req;
      *req.add_submaps() = submaps[m];
      ASSERT_TRUE(stream->Write(req));
      v1::IngestSubmapsAck ack;
      ASSERT_TRUE(stream->Read(&ack));
      EXPECT_EQ(ack.message_index(), uint64_t(m));
      ASSERT_EQ(ack.stored_ids_size(), 1);
      EXPECT_EQ(ack.stored_ids(0), submaps[m].id());
    }
    const std::string store = (server_->dir() / "map.db").string();
    const fs::path keep = fs::temp_directory_path() / ("cairn-acked-" + std::to_string(getpid()) + ".db");
    server_->Kill();
    ctx.TryCancel();
    stream->Finish();
    for (const char* ext : {"", "-wal", "-shm"})
      if (fs::exists(store + ext))
        fs::copy_file(store + ext, keep.string() + ext, fs::copy_options::overwrite_existing);
    server_ = std::make_unique<testing::ServerProcess>(std::vector<std::string>{}, keep.string());
    ASSERT_TRUE(server_->started()) << server_->error();
    Connect();
  }
  client::IngestReport report;
  auto st = client_->IngestSubmaps(submaps, &report);
  ASSERT_TRUE(st.ok()) << st.error_message();
  EXPECT_EQ(std::set<std::string>(report.already_present_ids.begin(), report.already_present_ids.end()),
            (std::set<std::string>{"bulk/0", "bulk/1"}));
  EXPECT_EQ(std::set<std::string>(report.stored_ids.begin(), report.stored_ids.end()),
            (std::set<std::string>{"bulk/2", "bulk/3"}));
  v1::CommitSessionResponse commit;
  ASSERT_TRUE(client_->CommitSession("bulk", &commit).ok());
  EXPECT_EQ(commit.submap_count(), 4u);
}

// Issue item 7: the served box is the box of the rotated points.
TEST_F(ProtocolTest, RegionBoundsAreTheBoxOfTheRotatedPoints) {
  ASSERT_TRUE(client_->CreateSession("rot", "rot", "none").ok());
  // A long wall along the submap's x axis, the submap turned by 45 degrees.
  PointCloud wall;
  for (int i = 0; i < 2000; ++i) wall.push_back(Eigen::Vector3f(-25.f + 0.025f * i, 0.1f * (i % 3), 0.002f * i), 1.f);
  const Pose origin = At(100, 200, 0, M_PI / 4);
  ASSERT_TRUE(client_->IngestSubmaps({WireSubmap("rot/0", "rot", wall, origin)}).ok());
  ASSERT_TRUE(client_->CommitSession("rot").ok());
  std::vector<v1::Submap> got;
  ASSERT_TRUE(client_->GetSubmaps({"rot/0"}, &got).ok());
  ASSERT_EQ(got.size(), 1u);
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e18), hi = -lo;
  for (const auto& p : wall.xyz) {
    const Eigen::Vector3d m = origin * p.cast<double>();
    lo = lo.cwiseMin(m);
    hi = hi.cwiseMax(m);
  }
  const auto& b = got[0].bounds_map();
  const double slack = 0.02;  // the 1 cm storage bound, both ways
  EXPECT_NEAR(b.min_m().x(), lo.x(), slack);
  EXPECT_NEAR(b.min_m().y(), lo.y(), slack);
  EXPECT_NEAR(b.max_m().x(), hi.x(), slack);
  EXPECT_NEAR(b.max_m().y(), hi.y(), slack);
  EXPECT_NEAR(b.max_m().z(), hi.z(), slack);
}

// Issue items 3 and 4 through the CLI: file names that cannot collide or
// escape, and map-frame files that keep centimetres at UTM coordinates.
TEST_F(ProtocolTest, FetchWritesOneFilePerIdInsideTheFolderAtFullPrecision) {
  ASSERT_TRUE(client_->CreateSession("s", "s", "none").ok());
  ASSERT_TRUE(client_->CreateSession("s_a", "s_a", "none").ok());
  const Pose utm = At(500000, 5000000, 100, 0.3);
  const PointCloud cloud = Street();
  ASSERT_TRUE(client_
                  ->IngestSubmaps({WireSubmap("s/a/b", "s", cloud, utm), WireSubmap("s/.x", "s", cloud, utm),
                                   WireSubmap("s_a/b", "s_a", cloud, utm)})
                  .ok());
  ASSERT_TRUE(client_->CommitSession("s").ok());
  ASSERT_TRUE(client_->CommitSession("s_a").ok());
  const fs::path out = server_->dir() / "fetched";
  std::set<std::string> beside;  // what the folder around `out` holds; fetch must add nothing there
  for (const auto& e : fs::directory_iterator(server_->dir())) beside.insert(e.path().filename().string());
  beside.insert("fetched");
  for (const std::string format : {"ply", "pcd"}) {
    fs::remove_all(out);
    ASSERT_EQ(
        Cli({"fetch", "--around", "500000,5000000", "--radius", "100", "--out", out.string(), "--format", format}), 0);
    std::set<std::string> files;
    for (const auto& e : fs::directory_iterator(out)) files.insert(e.path().filename().string());
    EXPECT_EQ(files, (std::set<std::string>{"s%2Fa%2Fb." + format, "s%2F.x." + format, "s_a%2Fb." + format}));
    std::set<std::string> around;
    for (const auto& e : fs::directory_iterator(server_->dir())) around.insert(e.path().filename().string());
    for (const auto& name : around) EXPECT_TRUE(beside.count(name) || name.rfind("map.db", 0) == 0) << name;
    // The decoded map-frame points, as doubles, against the originals placed at `utm`.
    std::ifstream f(out / ("s_a%2Fb." + format), std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    const std::string end = format == "ply" ? "end_header\n" : "DATA binary\n";
    const size_t at = bytes.find(end);
    ASSERT_NE(at, std::string::npos);
    EXPECT_TRUE(Has(bytes.substr(0, at), format == "ply" ? "property double x" : "SIZE 8 8 8 4"));
    const char* p = bytes.data() + at + end.size();
    const size_t n = (bytes.size() - (at + end.size())) / 28;
    ASSERT_EQ(n, cloud.size());
    // Points come back reordered (kd-tree coding): match each to its nearest original.
    std::vector<Eigen::Vector3d> originals;
    for (const auto& q : cloud.xyz) originals.push_back(utm * q.cast<double>());
    double worst = 0;
    for (size_t i = 0; i < n; i += 7) {
      double xyz[3];
      std::memcpy(xyz, p + i * 28, 24);
      const Eigen::Vector3d m(xyz[0], xyz[1], xyz[2]);
      double best = 1e18;
      for (const auto& o : originals) best = std::min(best, (o - m).norm());
      worst = std::max(worst, best);
    }
    EXPECT_LE(worst, 0.0105) << format << ": map-frame points must keep the 1 cm storage bound";
  }
}

}  // namespace
}  // namespace cairn
