// IngestScans against the real cairn-server: a short drive of posed scans
// (the real KITTI 08 scan 000720 placed along a straight path) streamed in
// chunks through a server whose message limit is below one raw scan.
#include <gtest/gtest.h>

#include <filesystem>

#include "support/data.h"
#include "client/cairn_client.h"
#include "api/convert.h"
#include "io/kitti.h"
#include "ingest/ingest.h"
#include "support/server_process.h"

namespace cairn {
namespace {

const std::string kData = CAIRN_SHARED_DATA;
const std::string kScan = kData + "/kitti08_loop_pair/000720.bin";
constexpr int kMessageLimit = 1 << 20;  // 1 MiB: a raw 000720 scan (~2 MB) must be chunked

std::vector<client::PosedScan> Drive(const PointCloud& scan, int n, double step_m) {
  std::vector<client::PosedScan> out(n);
  for (int i = 0; i < n; ++i) {
    out[i].pose = PoseFromQuaternion(Eigen::Quaterniond::Identity(), {step_m * i, 0, 0});
    out[i].time_ns = 1'000'000'000LL + i * 100'000'000LL;
    out[i].cloud = scan;
  }
  return out;
}

class IngestScansTest : public ::testing::Test {
 protected:
  void SetUp() override {
    CAIRN_NEED_DATA(std::filesystem::exists(kScan), kScan);
    auto c = ReadKittiBin(kScan);
    ASSERT_TRUE(c.ok()) << c.error();
    scan_ = std::move(c).value();
    ASSERT_GT(scan_.size() * api::kRawBytesPerPoint, size_t{kMessageLimit}) << "the scan must need chunking";
    server_ = std::make_unique<testing::ServerProcess>(
        std::vector<std::string>{"--max-message-bytes", std::to_string(kMessageLimit)});
    ASSERT_TRUE(server_->started()) << server_->error();
    client::ClientConfig cc;
    cc.target = server_->target();
    cc.scan_chunk_bytes = kMessageLimit / 2;
    client_ = std::make_unique<client::Client>(cc);
    ASSERT_TRUE(client_->WaitConnected(std::chrono::seconds(10)));
  }
  void TearDown() override {
    client_.reset();
    if (server_) {
      EXPECT_EQ(server_->Stop(), 0);
    }
  }

  // Sends `messages` on one IngestScans stream and returns the call's status.
  grpc::Status Send(const std::vector<v1::IngestScansRequest>& messages, v1::IngestScansResponse* resp) {
    auto stub = v1::MapService::NewStub(client_->channel());
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    auto writer = stub->IngestScans(&ctx, resp);
    for (const auto& m : messages)
      if (!writer->Write(m)) break;
    writer->WritesDone();
    return writer->Finish();
  }

  PointCloud scan_;
  std::unique_ptr<testing::ServerProcess> server_;
  std::unique_ptr<client::Client> client_;
};

TEST_F(IngestScansTest, ChunkedDriveBuildsSubmapsOnceAndCommitShowsThem) {
  const auto drive = Drive(scan_, 8, 2.0);  // 14 m of travel: submaps every 5 m
  ASSERT_GT(client_->ScanMessages("drive", 0, drive[0]).size(), 2u);
  ASSERT_TRUE(client_->CreateSession("drive", "straight", "HDL-64E").ok());

  client::IngestReport first;
  auto st = client_->IngestScans("drive", drive, &first);
  ASSERT_TRUE(st.ok()) << st.error_message();
  ASSERT_GE(first.stored_ids.size(), 2u);
  EXPECT_TRUE(first.already_present_ids.empty());
  for (size_t i = 0; i < first.stored_ids.size(); ++i) EXPECT_EQ(first.stored_ids[i], SubmapId("drive", i));

  // Open sessions are invisible to readers.
  std::vector<v1::Submap> got;
  EXPECT_EQ(client_->GetSubmaps({first.stored_ids[0]}, &got).error_code(), grpc::StatusCode::NOT_FOUND);

  // The same drive again stores nothing and reports every submap present.
  client::IngestReport again;
  st = client_->IngestScans("drive", drive, &again);
  ASSERT_TRUE(st.ok()) << st.error_message();
  EXPECT_TRUE(again.stored_ids.empty());
  EXPECT_EQ(again.already_present_ids, first.stored_ids);

  v1::CommitSessionResponse commit;
  st = client_->CommitSession("drive", &commit);
  ASSERT_TRUE(st.ok()) << st.error_message();
  EXPECT_EQ(commit.submap_count(), first.stored_ids.size());
  EXPECT_EQ(commit.indexed_submaps(), first.stored_ids.size());

  got.clear();
  st = client_->GetSubmaps(first.stored_ids, &got);
  ASSERT_TRUE(st.ok()) << st.error_message();
  ASSERT_EQ(got.size(), first.stored_ids.size());
  double last_x = -1;
  for (const auto& s : got) {
    EXPECT_EQ(s.session_id(), "drive");
    EXPECT_GT(s.point_count(), 1000u);
    EXPECT_TRUE(s.geometry().has_draco());
    // Origins are the reference scans' poses: along +x, in travel order, on the path.
    EXPECT_GT(s.origin().translation_m().x(), last_x);
    EXPECT_LE(s.origin().translation_m().x(), 14.0 + 1e-9);
    EXPECT_NEAR(s.origin().translation_m().y(), 0.0, 1e-9);
    last_x = s.origin().translation_m().x();
  }

  // The committed session takes no more scans.
  client::IngestReport late;
  EXPECT_EQ(client_->IngestScans("drive", drive, &late).error_code(), grpc::StatusCode::FAILED_PRECONDITION);
}

TEST_F(IngestScansTest, BrokenChunkingIsRejectedNamingTheField) {
  ASSERT_TRUE(client_->CreateSession("bad", "", "").ok());
  const auto drive = Drive(scan_, 2, 2.0);
  const auto chunks = client_->ScanMessages("bad", 0, drive[0]);
  ASSERT_GE(chunks.size(), 3u);
  const auto next = client_->ScanMessages("bad", 1, drive[1]);

  auto expect_invalid = [&](const std::vector<v1::IngestScansRequest>& messages, const std::string& what) {
    v1::IngestScansResponse resp;
    auto st = Send(messages, &resp);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << what << ": " << st.error_message();
    EXPECT_NE(st.error_message().find("chunk_index"), std::string::npos) << what << ": " << st.error_message();
    EXPECT_EQ(resp.stored_ids_size(), 0) << what;
  };
  expect_invalid({chunks[0], chunks[2], chunks[1]}, "out of order");
  expect_invalid({chunks[1], chunks[0]}, "not starting at 0");
  expect_invalid({chunks[0], chunks[1]}, "last chunk missing at the end of the stream");
  expect_invalid({chunks[0], next[0]}, "next scan before the last chunk");

  // Whole and in order, the same messages are accepted.
  std::vector<v1::IngestScansRequest> good = chunks;
  good.insert(good.end(), next.begin(), next.end());
  v1::IngestScansResponse resp;
  auto st = Send(good, &resp);
  EXPECT_TRUE(st.ok()) << st.error_message();
  EXPECT_EQ(resp.scans(), 2u);
}

TEST_F(IngestScansTest, DracoEncodedChunksAreReassembledAndStored) {
  client::ClientConfig cc = client_->config();
  cc.scans_draco = true;
  client::Client draco(cc);
  const auto drive = Drive(scan_, 3, 2.0);
  const auto messages = draco.ScanMessages("draco", 0, drive[0]);
  ASSERT_GT(messages.size(), 1u);
  for (const auto& m : messages) EXPECT_TRUE(m.cloud().has_draco());
  ASSERT_TRUE(draco.CreateSession("draco", "", "").ok());
  client::IngestReport report;
  auto st = draco.IngestScans("draco", drive, &report);
  ASSERT_TRUE(st.ok()) << st.error_message();
  ASSERT_FALSE(report.stored_ids.empty());
  EXPECT_EQ(report.stored_ids[0], SubmapId("draco", 0));
}

// A stream names its platform; the server builds its submaps for it: a
// hand-held session keeps the returns 1-2 m away that a car drops as its own.
TEST_F(IngestScansTest, PlatformOfTheStreamSetsTheNearReturnRadius) {
  PointCloud near = scan_;
  for (int i = 0; i < 720; ++i) {  // a ring 1.2 m around the sensor, 0.5 m down
    const double a = 2 * M_PI * i / 720;
    near.push_back(Eigen::Vector3f(1.2f * std::cos(a), 1.2f * std::sin(a), -0.5f), 0.3f);
  }
  const auto drive = Drive(near, 3, 2.0);
  auto near_points = [&](const std::string& session, const std::string& platform) -> size_t {
    client::ClientConfig cc = client_->config();
    cc.scans_platform = platform;
    client::Client c(cc);
    EXPECT_TRUE(c.CreateSession(session, "", "").ok());
    client::IngestReport report;
    auto st = c.IngestScans(session, drive, &report);
    EXPECT_TRUE(st.ok()) << st.error_message();
    EXPECT_TRUE(c.CommitSession(session).ok());
    std::vector<v1::Submap> got;
    st = c.GetSubmaps({SubmapId(session, 0)}, &got);
    EXPECT_TRUE(st.ok()) << st.error_message();
    if (got.size() != 1) return 0;
    auto cloud = api::DecodeCloud(got[0].geometry(), 1u << 22, "geometry");
    EXPECT_TRUE(cloud.ok()) << cloud.error();
    size_t n = 0;
    for (const auto& p : cloud->xyz) n += p.norm() < 1.5f;
    return n;
  };
  EXPECT_EQ(near_points("as-car", "car"), 0u);
  EXPECT_EQ(near_points("as-default", ""), 0u);  // the server's default_platform: car
  EXPECT_GT(near_points("as-handheld", "handheld"), 20u);

  // An unknown platform, or another one later in the stream, is refused naming the field.
  ASSERT_TRUE(client_->CreateSession("bad-platform", "", "").ok());
  auto first = client_->ScanMessages("bad-platform", 0, drive[0]);
  first[0].set_platform("hovercraft");
  v1::IngestScansResponse resp;
  auto st = Send(first, &resp);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(st.error_message().find("platform"), std::string::npos) << st.error_message();
  EXPECT_NE(st.error_message().find("handheld"), std::string::npos) << "names the known ones: " << st.error_message();
  first = client_->ScanMessages("bad-platform", 0, drive[0]);
  auto second = client_->ScanMessages("bad-platform", 1, drive[1]);
  first[0].set_platform("robot");
  second[0].set_platform("handheld");
  std::vector<v1::IngestScansRequest> both = first;
  both.insert(both.end(), second.begin(), second.end());
  st = Send(both, &resp);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(st.error_message().find("one platform per stream"), std::string::npos) << st.error_message();
  // A first message that names none takes the server's default (car): naming it later is the same platform.
  first[0].set_platform("");
  second[0].set_platform("car");
  both = first;
  both.insert(both.end(), second.begin(), second.end());
  st = Send(both, &resp);
  EXPECT_TRUE(st.ok()) << st.error_message();
  second[0].set_platform("handheld");
  both = first;
  both.insert(both.end(), second.begin(), second.end());
  st = Send(both, &resp);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(st.error_message().find("'car'"), std::string::npos) << st.error_message();
}

TEST_F(IngestScansTest, ScanOverThePointLimitIsRejected) {
  // Restart with a point limit below one scan: the limit applies over all chunks.
  client_.reset();
  ASSERT_EQ(server_->Stop(), 0);
  server_ = std::make_unique<testing::ServerProcess>(
      std::vector<std::string>{"--max-message-bytes", std::to_string(kMessageLimit), "--max-points-per-cloud",
                               std::to_string(scan_.size() - 1)});
  ASSERT_TRUE(server_->started()) << server_->error();
  client::ClientConfig cc;
  cc.target = server_->target();
  cc.scan_chunk_bytes = kMessageLimit / 2;
  client_ = std::make_unique<client::Client>(cc);
  ASSERT_TRUE(client_->CreateSession("big", "", "").ok());
  v1::IngestScansResponse resp;
  auto st = Send(client_->ScanMessages("big", 0, Drive(scan_, 1, 0)[0]), &resp);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(st.error_message().find("max_points_per_cloud"), std::string::npos) << st.error_message();
}

}  // namespace
}  // namespace cairn
