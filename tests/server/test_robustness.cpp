// Robustness of the real cairn-server binary: deadlines, cancelled and
// vanished clients, concurrent Localize streams against serial results, and
// a SIGKILL during ingest followed by a restart and a resumed ingest. Data:
// the real KITTI 08 loop pair (and transformed copies of it).
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <thread>

#include "support/data.h"
#include "client/cairn_client.h"
#include "api/convert.h"
#include "io/kitti.h"
#include "map/submap_builder.h"
#include "support/kitti_fixtures.h"
#include "support/server_process.h"

namespace cairn {
namespace {

using client::Client;
using client::ClientConfig;
using testing::SingleScanSubmap;
using testing::TransformedCloud;
using Clock = std::chrono::steady_clock;

const std::string kData = CAIRN_SHARED_DATA;
const std::string kSession = "kitti";
const std::string kMatch = "kitti/000720";
const std::string kMirror = "kitti/mirror";
const std::string kShifted = "kitti/shifted";
constexpr int kStreamLimit = 16;  // the suite server's --max-concurrent-streams

bool HaveData() { return std::filesystem::exists(kData + "/kitti08_loop_pair/000720.bin"); }

PointCloud Scan(const std::string& name) {
  auto c = ReadKittiBin(kData + "/kitti08_loop_pair/" + name);
  EXPECT_TRUE(c.ok()) << c.error();
  return c.ok() ? *c : PointCloud{};
}

PointCloud SubmapCloud(const PointCloud& scan) {
  auto c = SingleScanSubmap(scan);
  EXPECT_TRUE(c.ok()) << c.error();
  return c.ok() ? *c : PointCloud{};
}

v1::Submap WireSubmap(const std::string& id, const std::string& session, const v1::PointCloud& geometry, double x_m,
                      double y_m) {
  v1::Submap s;
  s.set_id(id);
  s.set_session_id(session);
  *s.mutable_origin() = api::FromPose(PoseFromQuaternion(Eigen::Quaterniond::Identity(), {x_m, y_m, 0}));
  s.set_time_ns(1'000'000'000);
  *s.mutable_geometry() = geometry;
  return s;
}

v1::PointCloud Draco(const PointCloud& cloud) {
  auto g = api::DracoCloud(cloud);
  EXPECT_TRUE(g.ok()) << g.error();
  return g.ok() ? *g : v1::PointCloud{};
}

std::unique_ptr<v1::MapService::Stub> Stub(const std::string& target) {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(64 << 20);
  args.SetMaxSendMessageSize(64 << 20);
  // A private channel per call site: closing it is what a vanishing client does.
  args.SetInt("grpc.use_local_subchannel_pool", 1);
  return v1::MapService::NewStub(grpc::CreateCustomChannel(target, grpc::InsecureChannelCredentials(), args));
}

v1::Scan WireScan(uint64_t seq, const v1::PointCloud& cloud) {
  v1::Scan s;
  s.set_sequence(seq);
  *s.mutable_cloud() = cloud;
  return s;
}

class RobustnessTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!HaveData()) return;
    server_ = new testing::ServerProcess(
        {"--log-level", "warn", "--shutdown-grace-s", "2", "--max-concurrent-streams", std::to_string(kStreamLimit)});
    ASSERT_TRUE(server_->started()) << server_->error();
    ClientConfig cc;
    cc.target = server_->target();
    client_ = new Client(cc);
    ASSERT_TRUE(client_->WaitConnected(std::chrono::seconds(10)));
    const PointCloud scan = Scan("000720.bin");
    const PointCloud match = SubmapCloud(scan);
    PointCloud mirror = match;
    for (auto& p : mirror.xyz) p.y() = -p.y();
    const PointCloud shifted = SubmapCloud(TransformedCloud(scan, 0, {18.f, 6.f, 0.f}));
    ASSERT_TRUE(client_->CreateSession(kSession, "KITTI 08", "HDL-64E").ok());
    auto st = client_->IngestSubmaps({WireSubmap(kMatch, kSession, Draco(match), 0, 0),
                                      WireSubmap(kMirror, kSession, Draco(mirror), 500, 0),
                                      WireSubmap(kShifted, kSession, Draco(shifted), 1000, 0)});
    ASSERT_TRUE(st.ok()) << st.error_message();
    st = client_->CommitSession(kSession);
    ASSERT_TRUE(st.ok()) << st.error_message();

    // Queries: the loop pair and rotated / shifted copies, Draco as the client sends by default.
    const PointCloud q = Scan("001500.bin");
    queries_ = new std::vector<v1::PointCloud>{Draco(q), Draco(scan), Draco(TransformedCloud(q, 0.5, {1.f, -2.f, 0.f})),
                                               Draco(TransformedCloud(scan, -1.0, {0.5f, 0.5f, 0.f}))};
    full_raw_ = new v1::PointCloud(api::RawCloud(q));
  }
  static void TearDownTestSuite() {
    delete client_;
    if (server_) {
      EXPECT_EQ(server_->Stop(), 0) << "cairn-server did not exit cleanly on SIGTERM";
    }
    delete server_;
    delete queries_;
    delete full_raw_;
    client_ = nullptr;
    server_ = nullptr;
  }
  void SetUp() override {
    CAIRN_NEED_DATA(HaveData(), "no ../shared/data/kitti08_loop_pair");
    ASSERT_NE(client_, nullptr);
  }

  // The server answers a good query correctly and is SERVING.
  static void ExpectHealthy() {
    int health = -1;
    auto hs = client_->HealthCheck("", &health);
    ASSERT_TRUE(hs.ok()) << hs.error_message();
    EXPECT_EQ(health, 1);
    v1::LocalizationResult r;
    auto st = client_->QueryPlace(WireScan(1, (*queries_)[0]), &r);
    ASSERT_TRUE(st.ok()) << st.error_message();
    ASSERT_GE(r.candidates_size(), 1);
    EXPECT_EQ(r.candidates(0).submap_id(), kMatch);
  }

  // Waits (up to 20 s) until all kStreamLimit slots are free: a closed
  // stream's slot is released when its server-side handler returns, which
  // can be just after the client has moved on.
  static grpc::Status WaitForFreeSlots() {
    grpc::Status st;
    const auto until = Clock::now() + std::chrono::seconds(20);
    do {
      st = OpenStreamsAtOnce(kStreamLimit);
      if (st.ok() || st.error_code() != grpc::StatusCode::RESOURCE_EXHAUSTED) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(250));
    } while (Clock::now() < until);
    return st;
  }

  // Opens `n` Localize streams at once and gets one inline-error result on
  // each for a tiny scan: every stream was admitted. Returns the first
  // non-OK stream status, OK if all were served.
  static grpc::Status OpenStreamsAtOnce(int n) {
    PointCloud tiny;
    for (int i = 0; i < 10; ++i) tiny.push_back(Eigen::Vector3f(i, 0, 0), 0.f);
    auto stub = Stub(server_->target());
    std::vector<std::unique_ptr<grpc::ClientContext>> ctx;
    std::vector<std::unique_ptr<grpc::ClientReaderWriter<v1::LocalizeRequest, v1::LocalizeResponse>>> streams;
    for (int i = 0; i < n; ++i) {
      ctx.push_back(std::make_unique<grpc::ClientContext>());
      ctx.back()->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
      streams.push_back(stub->Localize(ctx.back().get()));
    }
    grpc::Status first;
    for (int i = 0; i < n; ++i) {
      v1::LocalizeRequest req;
      *req.mutable_scan() = WireScan(i, api::RawCloud(tiny));
      streams[i]->Write(req);
      v1::LocalizeResponse resp;
      const bool got = streams[i]->Read(&resp);
      if (got) {
        EXPECT_EQ(resp.result().sequence(), static_cast<uint64_t>(i));
        EXPECT_EQ(resp.result().error_code(), static_cast<int>(grpc::StatusCode::INVALID_ARGUMENT));
      }
    }
    for (int i = 0; i < n; ++i) {
      streams[i]->WritesDone();
      v1::LocalizeResponse drain;
      while (streams[i]->Read(&drain)) {
      }
      auto st = streams[i]->Finish();
      if (!st.ok() && first.ok()) first = st;
    }
    return first;
  }

  static testing::ServerProcess* server_;
  static Client* client_;
  static std::vector<v1::PointCloud>* queries_;
  static v1::PointCloud* full_raw_;
};

testing::ServerProcess* RobustnessTest::server_ = nullptr;
Client* RobustnessTest::client_ = nullptr;
std::vector<v1::PointCloud>* RobustnessTest::queries_ = nullptr;
v1::PointCloud* RobustnessTest::full_raw_ = nullptr;

TEST_F(RobustnessTest, ShortDeadlineGivesDeadlineExceededAndTheServerKeepsServing) {
  auto stub = Stub(server_->target());
  for (int i = 0; i < 3; ++i) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(20));
    auto stream = stub->Localize(&ctx);
    v1::LocalizeRequest req;
    *req.mutable_scan() = WireScan(i, *full_raw_);  // a full raw scan: far more than 20 ms of work
    stream->Write(req);
    v1::LocalizeResponse resp;
    EXPECT_FALSE(stream->Read(&resp)) << "a result within 20 ms of a full-scan localization";
    auto st = stream->Finish();
    EXPECT_EQ(st.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED) << st.error_message();
  }
  {  // the unary form too
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(20));
    v1::QueryPlaceRequest req;
    *req.mutable_scan() = WireScan(9, *full_raw_);
    v1::QueryPlaceResponse resp;
    auto st = stub->QueryPlace(&ctx, req, &resp);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED) << st.error_message();
  }
  ExpectHealthy();
}

TEST_F(RobustnessTest, CancelledAndVanishedStreamsLeaveTheServerHealthyAndFreeTheirSlots) {
  // Cancelled mid-stream: one scan answered, the next in flight when the client cancels.
  for (int i = 0; i < kStreamLimit + 4; ++i) {
    auto stub = Stub(server_->target());
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    auto stream = stub->Localize(&ctx);
    v1::LocalizeRequest req;
    if (i == 0) {
      *req.mutable_scan() = WireScan(100, (*queries_)[0]);
      ASSERT_TRUE(stream->Write(req));
      v1::LocalizeResponse resp;
      ASSERT_TRUE(stream->Read(&resp));
      EXPECT_EQ(resp.result().sequence(), 100u);
      EXPECT_EQ(resp.result().error_code(), 0) << resp.result().error_message();
    }
    *req.mutable_scan() = WireScan(101, (*queries_)[i % queries_->size()]);
    stream->Write(req);
    if (i % 2 == 0) std::this_thread::sleep_for(std::chrono::milliseconds(30));  // let the server start on it
    ctx.TryCancel();
    v1::LocalizeResponse resp;
    while (stream->Read(&resp)) {
    }
    EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::CANCELLED);
  }
  // Vanished: the client sends a scan and drops its stream, context and
  // channel without half-closing or finishing.
  for (int i = 0; i < kStreamLimit + 4; ++i) {
    auto stub = Stub(server_->target());
    auto ctx = std::make_unique<grpc::ClientContext>();
    auto stream = stub->Localize(ctx.get());
    v1::LocalizeRequest req;
    *req.mutable_scan() = WireScan(200 + i, (*queries_)[i % queries_->size()]);
    stream->Write(req);
    if (i % 4 == 0) std::this_thread::sleep_for(std::chrono::milliseconds(30));
    stream.reset();
    ctx.reset();
    stub.reset();
  }
  ExpectHealthy();
  // Every slot of the stream limit is free again once the abandoned work
  // drains: all kStreamLimit streams are admitted at once.
  const grpc::Status st = WaitForFreeSlots();
  EXPECT_TRUE(st.ok()) << "abandoned streams still hold slots: " << st.error_message();
  // And one more than the limit is refused, so the check above means something.
  EXPECT_EQ(OpenStreamsAtOnce(kStreamLimit + 1).error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
}

struct Summary {
  int error_code = -1;
  std::vector<std::string> ids;
  bool valid = false;
  Eigen::Vector3d t{0, 0, 0};
  Eigen::Vector4d q{0, 0, 0, 0};
  double fitness = 0;
};

Summary Summarize(const v1::LocalizationResult& r) {
  Summary s;
  s.error_code = r.error_code();
  for (const auto& c : r.candidates()) s.ids.push_back(c.submap_id());
  const auto& p = r.pose_prior();
  s.valid = p.valid();
  s.t = {p.pose().translation_m().x(), p.pose().translation_m().y(), p.pose().translation_m().z()};
  s.q = {p.pose().rotation().x(), p.pose().rotation().y(), p.pose().rotation().z(), p.pose().rotation().w()};
  s.fitness = p.fitness();
  return s;
}

TEST_F(RobustnessTest, SixteenConcurrentStreamsGiveTheSerialResults) {
  const size_t nq = queries_->size();
  // Serial reference: one stream, one scan at a time.
  std::vector<Summary> serial(nq);
  {
    auto stream = client_->OpenLocalize();
    for (size_t i = 0; i < nq; ++i) {
      ASSERT_TRUE(stream->Send(WireScan(i, (*queries_)[i])));
      v1::LocalizationResult r;
      ASSERT_TRUE(stream->Read(&r));
      ASSERT_EQ(r.sequence(), i);
      ASSERT_EQ(r.error_code(), 0) << r.error_message();
      ASSERT_GE(r.candidates_size(), 1);
      serial[i] = Summarize(r);
    }
    ASSERT_TRUE(stream->Finish().ok());
  }
  EXPECT_EQ(serial[0].ids[0], kMatch);
  EXPECT_EQ(serial[1].ids[0], kMatch);

  // Earlier tests' streams may still be draining on the server.
  const grpc::Status free_slots = WaitForFreeSlots();
  ASSERT_TRUE(free_slots.ok()) << "slots still held before the test: " << free_slots.error_message();
  constexpr int kStreams = 16, kPerStream = 2;
  std::vector<std::vector<std::pair<size_t, Summary>>> got(kStreams);
  std::vector<grpc::Status> status(kStreams);
  std::atomic<int> ready{0};
  std::vector<std::thread> threads;
  for (int s = 0; s < kStreams; ++s) {
    threads.emplace_back([&, s] {
      auto stream = client_->OpenLocalize();
      ready.fetch_add(1);
      while (ready.load() < kStreams) std::this_thread::yield();
      for (int k = 0; k < kPerStream; ++k) {  // pipelined: all scans sent before reading
        const size_t qi = (s + k) % nq;
        if (!stream->Send(WireScan(1000 * s + qi, (*queries_)[qi]))) break;
      }
      for (int k = 0; k < kPerStream; ++k) {
        v1::LocalizationResult r;
        if (!stream->Read(&r)) break;
        got[s].emplace_back(r.sequence() % 1000, Summarize(r));
      }
      status[s] = stream->Finish();
    });
  }
  for (auto& t : threads) t.join();
  for (int s = 0; s < kStreams; ++s) {
    ASSERT_TRUE(status[s].ok()) << "stream " << s << ": " << status[s].error_message();
    ASSERT_EQ(got[s].size(), static_cast<size_t>(kPerStream)) << "stream " << s;
    for (const auto& [qi, r] : got[s]) {
      ASSERT_LT(qi, nq);
      const Summary& ref = serial[qi];
      EXPECT_EQ(r.error_code, 0);
      EXPECT_EQ(r.ids, ref.ids) << "stream " << s << " query " << qi;
      EXPECT_EQ(r.valid, ref.valid);
      EXPECT_LT((r.t - ref.t).norm(), 1e-6) << "stream " << s << " query " << qi;
      EXPECT_LT((r.q - ref.q).norm(), 1e-6) << "stream " << s << " query " << qi;
      EXPECT_NEAR(r.fitness, ref.fitness, 1e-6);
    }
  }
}

// The cairn-server child of this process serving `store` (ServerProcess
// keeps its pid private; the test needs it to SIGKILL the server).
pid_t ServerPid(const std::string& store) {
  for (const auto& e : std::filesystem::directory_iterator("/proc")) {
    const std::string name = e.path().filename();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream stat(e.path() / "stat");
    std::string line;
    if (!std::getline(stat, line)) continue;
    const auto close = line.rfind(')');
    if (close == std::string::npos) continue;
    char state = 0;
    int ppid = 0;
    if (std::sscanf(line.c_str() + close + 1, " %c %d", &state, &ppid) != 2 || ppid != getpid()) continue;
    std::ifstream cmd(e.path() / "cmdline");
    std::string args((std::istreambuf_iterator<char>(cmd)), std::istreambuf_iterator<char>());
    if (args.find(std::string(CAIRN_SERVER_BIN) + '\0') != std::string::npos &&
        args.find('\0' + store + '\0') != std::string::npos)
      return static_cast<pid_t>(std::stoi(name));
  }
  return -1;
}

TEST(ServerCrash, SigkillDuringIngestLosesNothingAcknowledgedAndDuplicatesNothing) {
  CAIRN_NEED_DATA(HaveData(), "no ../shared/data/kitti08_loop_pair");
  const auto dir = std::filesystem::temp_directory_path() / ("cairn-crash-" + std::to_string(getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string store = (dir / "map.db").string();
  const std::vector<std::string> flags = {"--log-level", "warn", "--shutdown-grace-s", "2"};
  const v1::PointCloud geometry = Draco(SubmapCloud(Scan("000720.bin")));
  const v1::PointCloud query = Draco(Scan("001500.bin"));
  // Eight submaps of one drive: the same geometry placed 100 m apart.
  std::vector<v1::Submap> drive;
  std::vector<std::string> all_ids;
  for (int i = 0; i < 8; ++i) {
    drive.push_back(WireSubmap("drive/" + std::to_string(i), "drive", geometry, 2000 + 100.0 * i, 0));
    all_ids.push_back(drive.back().id());
  }
  const std::vector<v1::Submap> acked_part(drive.begin(), drive.begin() + 3);
  std::set<std::string> acked;

  {
    testing::ServerProcess server(flags, store);
    ASSERT_TRUE(server.started()) << server.error();
    const pid_t pid = ServerPid(store);
    ASSERT_GT(pid, 0) << "cairn-server child not found in /proc";
    ClientConfig cc;
    cc.target = server.target();
    cc.ingest_retries = 0;
    Client c(cc);
    ASSERT_TRUE(c.CreateSession("base", "base", "HDL-64E").ok());
    ASSERT_TRUE(c.IngestSubmaps({WireSubmap("base/000720", "base", geometry, 0, 0)}).ok());
    ASSERT_TRUE(c.CommitSession("base").ok());
    ASSERT_TRUE(c.CreateSession("drive", "drive", "HDL-64E").ok());
    client::IngestReport report;
    auto st = c.IngestSubmaps(acked_part, &report);
    ASSERT_TRUE(st.ok()) << st.error_message();
    acked.insert(report.stored_ids.begin(), report.stored_ids.end());
    ASSERT_EQ(acked.size(), 3u);

    // The rest, one submap per message (one store transaction each); the
    // server is killed while the stream is open and messages are in flight.
    auto stub = Stub(server.target());
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    v1::IngestSubmapsResponse resp;
    auto writer = stub->IngestSubmaps(&ctx, &resp);
    for (size_t i = 3; i < drive.size(); ++i) {
      v1::IngestSubmapsRequest req;
      *req.add_submaps() = drive[i];
      if (!writer->Write(req)) break;
      if (i == 5) {
        std::this_thread::sleep_for(std::chrono::milliseconds(300));
        ASSERT_EQ(kill(pid, SIGKILL), 0);
        break;
      }
    }
    writer->WritesDone();
    st = writer->Finish();
    EXPECT_FALSE(st.ok()) << "the stream was acknowledged although the server was killed mid-stream";
    EXPECT_EQ(server.Stop(std::chrono::milliseconds(2000)), -1) << "killed, not exited";
  }
  {
    testing::ServerProcess server(flags, store);
    ASSERT_TRUE(server.started()) << server.error();
    ClientConfig cc;
    cc.target = server.target();
    Client c(cc);
    ASSERT_TRUE(c.WaitConnected(std::chrono::seconds(10)));
    // The open session is invisible: only the committed submap is counted and queryable.
    v1::GetMapInfoResponse info;
    ASSERT_TRUE(c.GetMapInfo(&info).ok());
    EXPECT_EQ(info.submap_count(), 1u);
    EXPECT_EQ(info.indexed_submaps(), 1u);
    v1::LocalizationResult r;
    auto st = c.QueryPlace(WireScan(1, query), &r);
    ASSERT_TRUE(st.ok()) << st.error_message();
    for (const auto& cand : r.candidates()) EXPECT_EQ(cand.session_id(), "base") << cand.submap_id();
    std::vector<std::string> drop;
    std::vector<v1::Submap> fresh;
    v1::GetRegionRequest region;
    region.mutable_circle()->set_center_x_m(2000);
    region.mutable_circle()->set_radius_m(1000);
    ASSERT_TRUE(c.GetRegion(region, &drop, &fresh).ok());
    EXPECT_TRUE(fresh.empty()) << fresh.size() << " submaps of the open session served by GetRegion";

    // Resume: the same session, the same ids.
    v1::CreateSessionResponse created;
    ASSERT_TRUE(c.CreateSession("drive", "drive", "HDL-64E", &created).ok());
    EXPECT_TRUE(created.resumed());
    client::IngestReport report;
    st = c.IngestSubmaps(drive, &report);
    ASSERT_TRUE(st.ok()) << st.error_message();
    const std::set<std::string> stored(report.stored_ids.begin(), report.stored_ids.end());
    const std::set<std::string> present(report.already_present_ids.begin(), report.already_present_ids.end());
    EXPECT_EQ(stored.size(), report.stored_ids.size()) << "an id stored twice";
    EXPECT_EQ(present.size(), report.already_present_ids.size());
    for (const auto& id : acked) {
      EXPECT_TRUE(present.count(id)) << id << " was acknowledged before the kill but is not in the store";
      EXPECT_FALSE(stored.count(id)) << id << " stored again";
    }
    std::set<std::string> both = stored;
    both.insert(present.begin(), present.end());
    EXPECT_EQ(both.size(), stored.size() + present.size()) << "an id both stored and present";
    EXPECT_EQ(both, std::set<std::string>(all_ids.begin(), all_ids.end()));
    std::printf("after the kill: %zu of %zu drive submaps were already stored (3 acknowledged)\n", present.size(),
                all_ids.size());

    v1::CommitSessionResponse commit;
    st = c.CommitSession("drive", &commit);
    ASSERT_TRUE(st.ok()) << st.error_message();
    EXPECT_EQ(commit.submap_count(), drive.size());
    EXPECT_EQ(commit.indexed_submaps(), drive.size() + 1);
    ASSERT_TRUE(c.GetMapInfo(&info).ok());
    EXPECT_EQ(info.submap_count(), drive.size() + 1);
    std::vector<v1::Submap> back;
    st = c.GetSubmaps(all_ids, &back);
    ASSERT_TRUE(st.ok()) << st.error_message();
    ASSERT_EQ(back.size(), drive.size());
    for (size_t i = 0; i < back.size(); ++i) {
      EXPECT_EQ(back[i].id(), all_ids[i]);
      EXPECT_EQ(back[i].geometry().draco().blob(), geometry.draco().blob()) << "geometry of " << all_ids[i];
      EXPECT_NEAR(back[i].origin().translation_m().x(), 2000 + 100.0 * i, 1e-9);
    }
    std::vector<v1::Session> sessions;
    ASSERT_TRUE(c.ListSessions(&sessions).ok());
    EXPECT_EQ(sessions.size(), 2u);
    EXPECT_EQ(server.Stop(), 0);
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace cairn
