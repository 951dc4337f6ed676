// The learned path through the real cairn-server: a server started with the
// committed weights stores latent clouds and Retriever descriptors at
// ingest, answers Retriever and fusion queries, accepts latent queries
// encoded by the client, and serves the latent clouds as light map data;
// bad learned input is refused naming the field.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <memory>

#include <unistd.h>

#include "support/data.h"
#include "client/cairn_client.h"
#include "api/convert.h"
#include "codec/latent_codec.h"
#include "geometry/cloud_distance.h"
#include "io/kitti.h"
#include "support/kitti_fixtures.h"
#include "support/server_process.h"
#include "localize/place_map.h"
#include "store/map_store.h"

namespace cairn {
namespace {

using client::Client;
using client::ClientConfig;

const std::string kData = CAIRN_SHARED_DATA;
const std::string kModel = CAIRN_LEARNED_MODEL;
const std::string kSession = "kitti";
const std::string kMatch = "kitti/000720";
const std::string kMirror = "kitti/mirror";
const std::string kShifted = "kitti/shifted";

bool HaveData() { return std::filesystem::exists(kData + "/kitti08_loop_pair/000720.bin"); }

PointCloud Scan(const std::string& name) {
  auto c = ReadKittiBin(kData + "/kitti08_loop_pair/" + name);
  EXPECT_TRUE(c.ok()) << c.error();
  return c.ok() ? *c : PointCloud{};
}

v1::Submap WireSubmap(const std::string& id, const PointCloud& scan, double x_m) {
  auto cloud = testing::SingleScanSubmap(scan);
  EXPECT_TRUE(cloud.ok()) << cloud.error();
  v1::Submap s;
  s.set_id(id);
  s.set_session_id(kSession);
  *s.mutable_origin() = api::FromPose(PoseFromQuaternion(Eigen::Quaterniond::Identity(), {x_m, 0, 0}));
  s.set_time_ns(1'000'000'000);
  auto g = api::DracoCloud(cloud.ok() ? *cloud : PointCloud{});
  EXPECT_TRUE(g.ok()) << g.error();
  if (g.ok()) *s.mutable_geometry() = *g;
  return s;
}

double WrapDeg(double d) { return std::remainder(d, 360.0); }

// A client of `server`, connected (null if it does not connect in 10 s).
std::unique_ptr<Client> Connect(const testing::ServerProcess& server) {
  ClientConfig cc;
  cc.target = server.target();
  auto c = std::make_unique<Client>(cc);
  if (!c->WaitConnected(std::chrono::seconds(10))) return nullptr;
  return c;
}

class LearnedServiceTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!HaveData()) return;
    ASSERT_TRUE(std::filesystem::exists(kModel)) << kModel << " is missing: run training/train.py (see README)";
    auto m = LoadLearnedModel(kModel);
    ASSERT_TRUE(m.ok()) << m.error();
    model_ = new LearnedModel(std::move(m).value());
    server_ = new testing::ServerProcess({"--log-level", "warn", "--learned-model", kModel});
    ASSERT_TRUE(server_->started()) << server_->error();
    ClientConfig cc;
    cc.target = server_->target();
    client_ = new Client(cc);
    ASSERT_TRUE(client_->WaitConnected(std::chrono::seconds(10)));
    const PointCloud scan = Scan("000720.bin");
    PointCloud shifted;
    for (size_t i = 0; i < scan.size(); ++i)
      shifted.push_back(scan.xyz[i] + Eigen::Vector3f(18.f, 6.f, 0.f), scan.intensity[i]);
    std::vector<v1::Submap> submaps{WireSubmap(kMatch, scan, 0),
                                    WireSubmap(kMirror, testing::TransformedCloud(scan, 0, {0, 0, 0}, true), 500),
                                    WireSubmap(kShifted, shifted, 1000)};
    ASSERT_TRUE(client_->CreateSession(kSession, "KITTI 08", "HDL-64E").ok());
    client::IngestReport report;
    auto st = client_->IngestSubmaps(submaps, &report);
    ASSERT_TRUE(st.ok()) << st.error_message();
    v1::CommitSessionResponse commit;
    st = client_->CommitSession(kSession, &commit);
    ASSERT_TRUE(st.ok()) << st.error_message();
  }
  static void TearDownTestSuite() {
    delete client_;
    if (server_) {
      EXPECT_EQ(server_->Stop(), 0);
    }
    delete server_;
    delete model_;
    client_ = nullptr;
    server_ = nullptr;
    model_ = nullptr;
  }
  void SetUp() override {
    CAIRN_NEED_DATA(HaveData(), "no ../shared/data/kitti08_loop_pair");
    ASSERT_NE(client_, nullptr);
  }
  // The scan turned by 90 degrees about the sensor: the same place seen with another heading.
  static PointCloud TurnedScan() { return testing::TransformedCloud(Scan("000720.bin"), M_PI / 2, {0, 0, 0}); }

  static testing::ServerProcess* server_;
  static Client* client_;
  static LearnedModel* model_;
};

testing::ServerProcess* LearnedServiceTest::server_ = nullptr;
Client* LearnedServiceTest::client_ = nullptr;
LearnedModel* LearnedServiceTest::model_ = nullptr;

TEST_F(LearnedServiceTest, MapRecordsTheRetrieverKind) {
  v1::GetMapInfoResponse info;
  ASSERT_TRUE(client_->GetMapInfo(&info).ok());
  std::set<std::string> kinds(info.descriptor_kinds().begin(), info.descriptor_kinds().end());
  EXPECT_TRUE(kinds.count("scan_context"));
  EXPECT_TRUE(kinds.count("retriever"));
}

TEST_F(LearnedServiceTest, RetrieverAndFusionFindTheTurnedScan) {
  for (auto kind : {v1::DESCRIPTOR_KIND_RETRIEVER, v1::DESCRIPTOR_KIND_FUSION}) {
    v1::Scan q;
    q.set_descriptor_kind(kind);
    *q.mutable_cloud() = api::RawCloud(TurnedScan());
    v1::LocalizationResult r;
    auto st = client_->QueryPlace(q, &r);
    ASSERT_TRUE(st.ok()) << st.error_message();
    ASSERT_GE(r.candidates_size(), 1);
    EXPECT_EQ(r.candidates(0).submap_id(), kMatch) << v1::DescriptorKind_Name(kind);
    EXPECT_EQ(r.descriptor_kind(), kind);
    for (const auto& c : r.candidates()) {
      EXPECT_GE(c.retriever_distance(), 0.f) << c.submap_id();
      std::printf("  %s rank %d %s retriever %.3f scan context %.3f\n", v1::DescriptorKind_Name(kind).c_str(), c.rank(),
                  c.submap_id().c_str(), c.retriever_distance(), c.scan_context_distance());
    }
    ASSERT_TRUE(r.pose_prior().valid());
    auto pose = api::ToPose(r.pose_prior().pose(), "pose");
    ASSERT_TRUE(pose.ok());
    EXPECT_LT(pose->translation().norm(), 0.2);
    EXPECT_NEAR(WrapDeg(Yaw(*pose) * 180 / M_PI), -90, 1.0);  // the query is the submap turned by +90 deg
  }
}

TEST_F(LearnedServiceTest, AQueryNamingNoDescriptorGetsFusion) {
  // The default (auto): fusion, as the server has a model and the map its descriptors.
  v1::Scan q;
  *q.mutable_cloud() = api::RawCloud(TurnedScan());
  v1::LocalizationResult r;
  auto st = client_->QueryPlace(q, &r);
  ASSERT_TRUE(st.ok()) << st.error_message();
  EXPECT_EQ(r.descriptor_kind(), v1::DESCRIPTOR_KIND_FUSION);
  ASSERT_GE(r.candidates_size(), 1);
  EXPECT_EQ(r.candidates(0).submap_id(), kMatch);
  EXPECT_GE(r.candidates(0).retriever_distance(), 0.f);
}

TEST_F(LearnedServiceTest, ClientEncodedLatentQueryIsSmallAndLocalizes) {
  const PointCloud scan = TurnedScan();
  auto lf = api::EncodeLatentQuery(*model_, scan);
  ASSERT_TRUE(lf.ok()) << lf.error();
  v1::Scan q;
  q.set_descriptor_kind(v1::DESCRIPTOR_KIND_RETRIEVER);
  *q.mutable_learned_features() = *lf;
  const size_t latent_bytes = q.ByteSizeLong();
  v1::Scan raw;
  *raw.mutable_cloud() = api::RawCloud(scan);
  std::printf("latent query %zu bytes, raw scan %zu bytes (%.0fx)\n", latent_bytes, raw.ByteSizeLong(),
              double(raw.ByteSizeLong()) / latent_bytes);
  EXPECT_LT(latent_bytes * 20, raw.ByteSizeLong());
  v1::LocalizationResult r;
  auto st = client_->QueryPlace(q, &r);
  ASSERT_TRUE(st.ok()) << st.error_message();
  ASSERT_GE(r.candidates_size(), 1);
  EXPECT_EQ(r.candidates(0).submap_id(), kMatch);
  // Registration runs on the decoded latent: coarser than the raw scan, still a usable prior.
  ASSERT_TRUE(r.pose_prior().valid());
  auto pose = api::ToPose(r.pose_prior().pose(), "pose");
  ASSERT_TRUE(pose.ok());
  std::printf("latent query pose: %.3f m, %.2f deg yaw, fitness %.2f\n", pose->translation().norm(),
              WrapDeg(Yaw(*pose) * 180 / M_PI), r.pose_prior().fitness());
  EXPECT_LT(pose->translation().norm(), 0.5);
  EXPECT_NEAR(WrapDeg(Yaw(*pose) * 180 / M_PI), -90, 2.0);
}

TEST_F(LearnedServiceTest, LearnedSubmapsAreLightAndDecodeOntoTheGeometry) {
  std::vector<v1::Submap> both, learned;
  auto st = client_->GetSubmaps({kMatch}, &both, v1::SUBMAP_ENCODING_BOTH);
  ASSERT_TRUE(st.ok()) << st.error_message();
  st = client_->GetSubmaps({kMatch}, &learned, v1::SUBMAP_ENCODING_LEARNED);
  ASSERT_TRUE(st.ok()) << st.error_message();
  ASSERT_EQ(both.size(), 1u);
  ASSERT_EQ(learned.size(), 1u);
  ASSERT_TRUE(both[0].geometry().has_draco());
  EXPECT_FALSE(learned[0].has_geometry());  // the light encoding carries the latent only
  ASSERT_EQ(learned[0].learned_features_size(), 1);
  ASSERT_EQ(both[0].learned_features_size(), 1);
  EXPECT_EQ(learned[0].learned_features(0).data(), both[0].learned_features(0).data());
  EXPECT_EQ(learned[0].point_count(), both[0].point_count());
  const size_t draco_bytes = both[0].geometry().draco().blob().size();
  const size_t latent_bytes = learned[0].learned_features(0).data().size();
  std::printf("submap %s: Draco %zu bytes, latent cloud %zu bytes (%.2fx)\n", kMatch.c_str(), draco_bytes, latent_bytes,
              double(latent_bytes) / draco_bytes);
  EXPECT_LT(latent_bytes, draco_bytes);

  // Decoded on the client, back in the submap frame, it lies on the stored geometry.
  auto decoded = api::DecodeLatentFeatures(*model_, learned[0].learned_features(0), 10'000'000, "submap");
  ASSERT_TRUE(decoded.ok()) << decoded.error();
  auto exact = api::DecodeCloud(both[0].geometry(), 10'000'000, "geometry");
  ASSERT_TRUE(exact.ok()) << exact.error();
  ASSERT_GT(decoded->size(), exact->size() / 4);
  const DistanceStats to_exact = Summarize(NearestDistances(*decoded, *exact, 2.f));
  // And covers it, inside the disc the latent keeps (the server's 40 m query radius).
  PointCloud inner;
  for (size_t i = 0; i < exact->size(); ++i)
    if (exact->xyz[i].head<2>().norm() < 35.f) inner.push_back(exact->xyz[i], 0.f);
  const DistanceStats to_decoded = Summarize(NearestDistances(inner, *decoded, 2.f));
  std::printf("decoded %zu points: to the geometry mean %.3f m p95 %.3f m; geometry within 35 m to them mean %.3f m\n",
              decoded->size(), to_exact.mean, to_exact.p95, to_decoded.mean);
  EXPECT_LT(to_exact.mean, 0.12);
  EXPECT_LT(to_exact.p95, 0.35);
  EXPECT_LT(to_decoded.mean, 0.15);
  // A wrong leveling would tilt it off: the leveling is the one ingest used.
  v1::LearnedFeatures unleveled = learned[0].learned_features(0);
  unleveled.clear_leveling();
  auto tilted = api::DecodeLatentFeatures(*model_, unleveled, 10'000'000, "submap");
  ASSERT_TRUE(tilted.ok()) << tilted.error();
  const double tilted_mean = Summarize(NearestDistances(*tilted, *exact, 2.f)).mean;
  std::printf("without the leveling: mean %.3f m\n", tilted_mean);
  EXPECT_LT(to_exact.mean + 0.01, tilted_mean);

  // A region streamed in the light encoding.
  client::RegionCache region(*client_, v1::SUBMAP_ENCODING_LEARNED);
  st = region.UpdateCircle(0, 0, 60);
  ASSERT_TRUE(st.ok()) << st.error_message();
  ASSERT_EQ(region.submaps().count(kMatch), 1u);
  EXPECT_FALSE(region.submaps().at(kMatch).has_geometry());
  EXPECT_EQ(region.submaps().at(kMatch).learned_features(0).data(), learned[0].learned_features(0).data());

  // The client refuses codes of other weights rather than decoding noise.
  auto foreign = DecodeLatentBlob(learned[0].learned_features(0).data());
  ASSERT_TRUE(foreign.ok()) << foreign.error();
  foreign->model ^= 0x1u;
  v1::LearnedFeatures other = learned[0].learned_features(0);
  other.set_data(EncodeLatentBlob(*foreign).value());
  auto refused = api::DecodeLatentFeatures(*model_, other, 10'000'000, "submap");
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.error().find("other weights"), std::string::npos) << refused.error();
}

TEST_F(LearnedServiceTest, BadEncodingIsRefused) {
  v1::GetSubmapsRequest req;
  req.add_ids(kMatch);
  req.set_encoding(static_cast<v1::SubmapEncoding>(9));
  grpc::ClientContext ctx;
  auto stub = v1::MapService::NewStub(client_->channel());
  auto reader = stub->GetSubmaps(&ctx, req);
  v1::GetSubmapsResponse resp;
  EXPECT_FALSE(reader->Read(&resp));
  auto st = reader->Finish();
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << st.error_message();
  EXPECT_NE(st.error_message().find("encoding"), std::string::npos) << st.error_message();
}

TEST_F(LearnedServiceTest, BadLearnedInputNamesTheField) {
  auto lf = api::EncodeLatentQuery(*model_, TurnedScan());
  ASSERT_TRUE(lf.ok()) << lf.error();
  auto expect_invalid = [&](v1::Scan q, const std::string& field) {
    v1::LocalizationResult r;
    auto st = client_->QueryPlace(q, &r);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << field << ": " << st.error_message();
    EXPECT_NE(st.error_message().find(field), std::string::npos) << st.error_message();
  };
  v1::Scan q;
  *q.mutable_learned_features() = *lf;
  q.mutable_learned_features()->set_kind("pointnetvlad");
  expect_invalid(q, "scan.learned_features.kind");
  q = {};
  *q.mutable_learned_features() = *lf;
  q.mutable_learned_features()->mutable_data()->at(kLatentHeaderBytes + 2) ^= 0x5a;  // corrupt payload: CRC mismatch
  expect_invalid(q, "scan.learned_features.data");
  q = {};
  *q.mutable_learned_features() = *lf;
  q.mutable_learned_features()->mutable_leveling()->Truncate(5);
  expect_invalid(q, "scan.learned_features.leveling");
  q = {};
  *q.mutable_learned_features() = *lf;
  *q.mutable_cloud() = api::RawCloud(Scan("000720.bin"));
  expect_invalid(q, "scan: give cloud or learned_features");
  q = {};
  // The same shape of codes from other weights: refused, not searched.
  auto foreign = DecodeLatentBlob(lf->data());
  ASSERT_TRUE(foreign.ok()) << foreign.error();
  EXPECT_EQ(foreign->model, model_->fingerprint);
  foreign->model ^= 0x1u;
  *q.mutable_learned_features() = *lf;
  q.mutable_learned_features()->set_data(EncodeLatentBlob(*foreign).value());
  expect_invalid(q, "other weights");
  q = {};
  *q.mutable_cloud() = api::RawCloud(Scan("000720.bin"));
  q.set_descriptor_kind(static_cast<v1::DescriptorKind>(42));
  expect_invalid(q, "scan.descriptor_kind");
}

TEST(LearnedServiceTravelFrame, IngestSubmapsStoresEachSubmapsDirectionOfTravel) {
  // A drive along +x by a sensor mounted 47 degrees to the left: travel lies
  // at -47 degrees in every submap frame. Sent without travel_yaw_rad, the
  // server estimates it from the session's neighbouring submaps; a given
  // value is kept. The stored latent records the yaw it was described in.
  CAIRN_NEED_DATA(HaveData(), "no ../shared/data/kitti08_loop_pair");
  const double mount = 0.82;
  // The store outlives the server process (read below after Stop()) and goes with `server`.
  testing::ServerProcess server({"--log-level", "warn", "--learned-model", kModel});
  ASSERT_TRUE(server.started()) << server.error();
  {
    auto client = Connect(server);
    ASSERT_TRUE(client);
    Client& c = *client;
    ASSERT_TRUE(c.CreateSession("mounted", "drive", "Velodyne Alpha Prime").ok());
    ASSERT_TRUE(c.CreateSession("given", "one submap", "HDL-64E").ok());
    const v1::Submap base = WireSubmap("unused", Scan("000720.bin"), 0);
    std::vector<v1::Submap> submaps;
    for (int i = 0; i < 3; ++i) {
      v1::Submap s = base;
      s.set_id("mounted/" + std::to_string(i));
      s.set_session_id("mounted");
      s.set_time_ns(1'000'000'000LL * (3 - i));  // sent out of time order: the server sorts by time
      *s.mutable_origin() = api::FromPose(
          PoseFromQuaternion(Eigen::Quaterniond(Eigen::AngleAxisd(mount, Eigen::Vector3d::UnitZ())), {-5.0 * i, 0, 0}));
      submaps.push_back(s);
    }
    v1::Submap given = base;
    given.set_id("given/0");
    given.set_session_id("given");
    given.set_travel_yaw_rad(0.3f);
    submaps.push_back(given);
    v1::Submap bad = given;
    bad.set_travel_yaw_rad(std::numeric_limits<float>::infinity());
    auto st = c.IngestSubmaps({bad});
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << st.error_message();
    EXPECT_NE(st.error_message().find("submaps[0].travel_yaw_rad"), std::string::npos) << st.error_message();
    st = c.IngestSubmaps(submaps);
    ASSERT_TRUE(st.ok()) << st.error_message();
    EXPECT_EQ(server.Stop(), 0);
  }
  auto store = OpenSqliteStore({(server.dir() / "map.db").string()});
  ASSERT_TRUE(store.ok()) << store.error();
  auto yaw_of = [&](const std::string& id) {
    auto r = (*store)->GetSubmap(id, /*include_uncommitted=*/true);
    EXPECT_TRUE(r.ok()) << id << ": " << r.error();
    if (!r.ok() || !r->local_features.count("latent")) return NAN;
    auto latent = DecodeLatentBlob(r->local_features.at("latent"));
    EXPECT_TRUE(latent.ok()) << latent.error();
    return latent.ok() ? latent->travel_yaw_rad : NAN;
  };
  // The drive goes from submap 2 (earliest, x = -10) to submap 0 (x = 0).
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(yaw_of("mounted/" + std::to_string(i)), -mount, 1e-4) << "submap " << i;
  EXPECT_NEAR(yaw_of("given/0"), 0.3, 1e-6);
}

TEST_F(LearnedServiceTest, ASentLatentCloudIsCheckedAgainstItsGeometryAndStoredAsSent) {
  // A submap copied from this server to another (GetSubmaps BOTH, then
  // IngestSubmaps with learned_features): the second server stores the
  // latent as sent and describes it as the first did. A latent that does
  // not encode the geometry it comes with is refused, naming the field.
  std::vector<v1::Submap> served, shifted;
  ASSERT_TRUE(client_->GetSubmaps({kMatch}, &served, v1::SUBMAP_ENCODING_BOTH).ok());
  ASSERT_TRUE(client_->GetSubmaps({kShifted}, &shifted, v1::SUBMAP_ENCODING_BOTH).ok());
  ASSERT_EQ(served.size(), 1u);
  ASSERT_EQ(served[0].learned_features_size(), 1);
  const v1::LearnedFeatures& latent = served[0].learned_features(0);

  // The client-side encoder gives the very bytes and leveling the server stored.
  auto geometry = api::DecodeCloud(served[0].geometry(), 10'000'000, "geometry");
  ASSERT_TRUE(geometry.ok()) << geometry.error();
  auto stored = DecodeLatentBlob(latent.data());
  ASSERT_TRUE(stored.ok()) << stored.error();
  auto own = api::EncodeLatentSubmap(*model_, *geometry, stored->travel_yaw_rad);
  ASSERT_TRUE(own.ok()) << own.error();
  EXPECT_EQ(own->data(), latent.data());
  ASSERT_EQ(own->leveling_size(), 9);
  for (int i = 0; i < 9; ++i) EXPECT_NEAR(own->leveling(i), latent.leveling(i), 1e-6) << i;

  testing::ServerProcess second({"--log-level", "warn", "--learned-model", kModel});
  ASSERT_TRUE(second.started()) << second.error();
  auto client = Connect(second);
  ASSERT_TRUE(client);
  ASSERT_TRUE(client->CreateSession("copy", "copied", "HDL-64E").ok());
  v1::Submap copy = served[0];
  copy.set_id("copy/0");
  copy.set_session_id("copy");
  copy.clear_bounds_map();
  copy.clear_point_count();
  auto expect_invalid = [&](const v1::Submap& s, const std::string& what) {
    auto st = client->IngestSubmaps({s});
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << what << ": " << st.error_message();
    EXPECT_NE(st.error_message().find("submaps[0].learned_features"), std::string::npos) << st.error_message();
    EXPECT_NE(st.error_message().find(what), std::string::npos) << st.error_message();
  };
  v1::Submap bad = copy;  // the latent of the shifted submap with this geometry
  *bad.mutable_learned_features(0) = shifted[0].learned_features(0);
  expect_invalid(bad, "encodes another cloud");
  bad = copy;  // the leveling tilted by 5 degrees
  const Eigen::Matrix3d tilt = Eigen::AngleAxisd(5.0 * M_PI / 180.0, Eigen::Vector3d::UnitX()).toRotationMatrix();
  Eigen::Matrix3d l;
  for (int i = 0; i < 9; ++i) l(i / 3, i % 3) = latent.leveling(i);
  l = tilt * l;
  for (int i = 0; i < 9; ++i) bad.mutable_learned_features(0)->set_leveling(i, l(i / 3, i % 3));
  expect_invalid(bad, "leveling is");
  bad = copy;
  *bad.add_learned_features() = latent;
  expect_invalid(bad, "send one");
  bad = copy;
  auto foreign = *stored;
  foreign.model ^= 0x1u;
  bad.mutable_learned_features(0)->set_data(EncodeLatentBlob(foreign).value());
  expect_invalid(bad, "other weights");

  // Nothing of the refused batches was stored; the good copy is.
  client::IngestReport report;
  auto st = client->IngestSubmaps({copy}, &report);
  ASSERT_TRUE(st.ok()) << st.error_message();
  ASSERT_EQ(report.stored_ids.size(), 1u);
  v1::CommitSessionResponse commit;
  ASSERT_TRUE(client->CommitSession("copy", &commit).ok());
  EXPECT_EQ(commit.submap_count(), 1u);
  std::vector<v1::Submap> again;
  ASSERT_TRUE(client->GetSubmaps({"copy/0"}, &again, v1::SUBMAP_ENCODING_BOTH).ok());
  ASSERT_EQ(again.size(), 1u);
  ASSERT_EQ(again[0].learned_features_size(), 1);
  EXPECT_EQ(again[0].learned_features(0).data(), latent.data());  // travel yaw included: taken from the latent
  for (int i = 0; i < 9; ++i) EXPECT_NEAR(again[0].learned_features(0).leveling(i), latent.leveling(i), 1e-6) << i;
  EXPECT_EQ(again[0].geometry().draco().blob(), served[0].geometry().draco().blob());

  // Both servers describe it alike: a Retriever query finds it at the same distance.
  v1::Scan q;
  q.set_descriptor_kind(v1::DESCRIPTOR_KIND_RETRIEVER);
  *q.mutable_cloud() = api::RawCloud(TurnedScan());
  v1::LocalizationResult here, there;
  ASSERT_TRUE(client_->QueryPlace(q, &here).ok());
  ASSERT_TRUE(client->QueryPlace(q, &there).ok());
  ASSERT_GE(here.candidates_size(), 1);
  ASSERT_EQ(there.candidates_size(), 1);
  EXPECT_EQ(here.candidates(0).submap_id(), kMatch);
  EXPECT_EQ(there.candidates(0).submap_id(), "copy/0");
  std::printf("retriever distance to the submap: %.5f here, %.5f on the copy\n",
              here.candidates(0).retriever_distance(), there.candidates(0).retriever_distance());
  EXPECT_NEAR(here.candidates(0).retriever_distance(), there.candidates(0).retriever_distance(), 1e-5);
  EXPECT_EQ(second.Stop(), 0);
}

TEST(LearnedServiceReferenceScan, IngestSubmapsDescribesTheSentReferenceScan) {
  // A client that builds submaps itself sends each one's reference scan
  // encoded (cairn ingest --model): the server stores its descriptor, and a
  // query of that scan finds the submap at (almost) no Retriever distance,
  // even where the submap's own geometry looks different.
  CAIRN_NEED_DATA(HaveData(), "no ../shared/data/kitti08_loop_pair");
  auto m = LoadLearnedModel(kModel);
  ASSERT_TRUE(m.ok()) << m.error();
  testing::ServerProcess server({"--log-level", "warn", "--learned-model", kModel});
  ASSERT_TRUE(server.started()) << server.error();
  auto client = Connect(server);
  ASSERT_TRUE(client);
  Client& c = *client;
  ASSERT_TRUE(c.CreateSession("ref", "drive", "HDL-64E").ok());
  const PointCloud reference = Scan("001500.bin");
  v1::Submap with = WireSubmap("ref/0", testing::TransformedCloud(Scan("000720.bin"), 0, {0, 0, 0}, true), 0);
  with.set_session_id("ref");
  auto features = api::EncodeLatentQuery(*m, reference);
  ASSERT_TRUE(features.ok()) << features.error();
  *with.mutable_reference_scan_features() = *features;
  v1::Submap without = WireSubmap("ref/1", testing::TransformedCloud(Scan("000720.bin"), 0, {0, 0, 0}, true), 500);
  without.set_session_id("ref");

  v1::Submap bad = with;
  bad.mutable_reference_scan_features()->set_kind("pointnetvlad");
  auto st = c.IngestSubmaps({bad});
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << st.error_message();
  EXPECT_NE(st.error_message().find("submaps[0].reference_scan_features.kind"), std::string::npos)
      << st.error_message();
  bad = with;
  bad.mutable_reference_scan_features()->mutable_data()->at(kLatentHeaderBytes + 2) ^= 0x5a;
  st = c.IngestSubmaps({bad});
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << st.error_message();
  EXPECT_NE(st.error_message().find("submaps[0].reference_scan_features.data"), std::string::npos)
      << st.error_message();

  st = c.IngestSubmaps({with, without});
  ASSERT_TRUE(st.ok()) << st.error_message();
  v1::CommitSessionResponse commit;
  ASSERT_TRUE(c.CommitSession("ref", &commit).ok());
  v1::Scan q;
  q.set_descriptor_kind(v1::DESCRIPTOR_KIND_RETRIEVER);
  *q.mutable_cloud() = api::RawCloud(reference);
  v1::LocalizationResult r;
  st = c.QueryPlace(q, &r);
  ASSERT_TRUE(st.ok()) << st.error_message();
  ASSERT_EQ(r.candidates_size(), 2);
  EXPECT_EQ(r.candidates(0).submap_id(), "ref/0");
  std::printf("retriever distance: %s %.4f, %s %.4f\n", r.candidates(0).submap_id().c_str(),
              r.candidates(0).retriever_distance(), r.candidates(1).submap_id().c_str(),
              r.candidates(1).retriever_distance());
  EXPECT_LT(r.candidates(0).retriever_distance(), 0.01f);
  EXPECT_GT(r.candidates(1).retriever_distance(), 0.1f);
  EXPECT_EQ(server.Stop(), 0);
}

TEST(LearnedServiceOlderRecords, ALatentStoredWithoutItsLevelingGetsItRecomputed) {
  // Records written before the leveling was kept beside the latent: the
  // server recomputes it from the geometry, as ingest computed it.
  CAIRN_NEED_DATA(HaveData(), "no ../shared/data/kitti08_loop_pair");
  const auto dir = std::filesystem::temp_directory_path() / ("cairn-old-records-" + std::to_string(getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string store_path = (dir / "map.db").string();
  std::vector<v1::Submap> fresh;
  {
    testing::ServerProcess server({"--log-level", "warn", "--learned-model", kModel}, store_path);
    ASSERT_TRUE(server.started()) << server.error();
    auto client = Connect(server);
    ASSERT_TRUE(client);
    Client& c = *client;
    ASSERT_TRUE(c.CreateSession("new", "now", "HDL-64E").ok());
    v1::Submap s = WireSubmap("new/0", Scan("000720.bin"), 0);
    s.set_session_id("new");
    ASSERT_TRUE(c.IngestSubmaps({s}).ok());
    v1::CommitSessionResponse commit;
    ASSERT_TRUE(c.CommitSession("new", &commit).ok());
    auto st = c.GetSubmaps({"new/0"}, &fresh, v1::SUBMAP_ENCODING_LEARNED);
    ASSERT_TRUE(st.ok()) << st.error_message();
    ASSERT_EQ(fresh.size(), 1u);
    ASSERT_EQ(fresh[0].learned_features(0).leveling_size(), 9);
    EXPECT_EQ(server.Stop(), 0);
  }
  {
    // The same record as an older server stored it, in a session of its own.
    auto store = OpenSqliteStore({store_path});
    ASSERT_TRUE(store.ok()) << store.error();
    auto r = (*store)->GetSubmap("new/0");
    ASSERT_TRUE(r.ok()) << r.error();
    ASSERT_EQ(r->local_features.erase(kLatentLevelingKind), 1u);
    r->meta.id = "old/0";
    r->meta.session_id = "old";
    Session old;
    old.id = "old";
    ASSERT_TRUE((*store)->CreateSession(old).ok());
    ASSERT_TRUE((*store)->PutSubmaps({*r}).ok());
    ASSERT_TRUE((*store)->CommitSession("old").ok());
  }
  {
    testing::ServerProcess server({"--log-level", "warn", "--learned-model", kModel}, store_path);
    ASSERT_TRUE(server.started()) << server.error();
    auto client = Connect(server);
    ASSERT_TRUE(client);
    Client& c = *client;
    std::vector<v1::Submap> old;
    auto st = c.GetSubmaps({"old/0"}, &old, v1::SUBMAP_ENCODING_LEARNED);
    ASSERT_TRUE(st.ok()) << st.error_message();
    ASSERT_EQ(old.size(), 1u);
    ASSERT_EQ(old[0].learned_features(0).leveling_size(), 9);
    EXPECT_EQ(old[0].learned_features(0).data(), fresh[0].learned_features(0).data());
    for (int i = 0; i < 9; ++i)
      EXPECT_NEAR(old[0].learned_features(0).leveling(i), fresh[0].learned_features(0).leveling(i), 1e-6) << i;
    EXPECT_EQ(server.Stop(), 0);
  }
  std::filesystem::remove_all(dir);
}

TEST(LearnedServiceWithoutModel, RetrieverQueriesAreAFailedPrecondition) {
  CAIRN_NEED_DATA(HaveData(), "no ../shared/data/kitti08_loop_pair");
  testing::ServerProcess server({"--log-level", "warn"});
  ASSERT_TRUE(server.started()) << server.error();
  auto client = Connect(server);
  ASSERT_TRUE(client);
  Client& c = *client;
  v1::Scan q;
  q.set_descriptor_kind(v1::DESCRIPTOR_KIND_RETRIEVER);
  *q.mutable_cloud() = api::RawCloud(Scan("000720.bin"));
  v1::LocalizationResult r;
  auto st = c.QueryPlace(q, &r);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << st.error_message();
  EXPECT_NE(st.error_message().find("--learned-model"), std::string::npos) << st.error_message();

  // Its submaps have no latent cloud to serve: the light encoding is refused, BOTH gives the geometry.
  ASSERT_TRUE(c.CreateSession("plain", "no model", "HDL-64E").ok());
  v1::Submap s = WireSubmap("plain/0", Scan("000720.bin"), 0);
  s.set_session_id("plain");
  ASSERT_TRUE(c.IngestSubmaps({s}).ok());
  v1::CommitSessionResponse commit;
  ASSERT_TRUE(c.CommitSession("plain", &commit).ok());
  std::vector<v1::Submap> got;
  st = c.GetSubmaps({"plain/0"}, &got, v1::SUBMAP_ENCODING_LEARNED);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << st.error_message();
  EXPECT_NE(st.error_message().find("SUBMAP_ENCODING_DRACO"), std::string::npos) << st.error_message();
  st = c.GetSubmaps({"plain/0"}, &got, v1::SUBMAP_ENCODING_BOTH);
  ASSERT_TRUE(st.ok()) << st.error_message();
  ASSERT_EQ(got.size(), 1u);
  EXPECT_TRUE(got[0].geometry().has_draco());
  EXPECT_EQ(got[0].learned_features_size(), 0);
}

}  // namespace
}  // namespace cairn
