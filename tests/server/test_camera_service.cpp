// Camera queries through the real cairn-server: keyframes ingested with
// their submaps (real TUM RGB-D frames, anchored by their own depth
// clouds), camera-only queries answered with candidates and a 6-DoF prior
// against ground truth, a frame far from every keyframe answered
// unreliable, and bad images refused naming the field.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <opencv2/imgcodecs.hpp>

#include "api/convert.h"
#include "camera/image_codec.h"
#include "camera/vocabulary.h"
#include "client/cairn_client.h"
#include "io/pcd.h"
#include "support/data.h"
#include "support/server_process.h"
#include "support/tum_frames.h"

namespace cairn {
namespace {

namespace fs = std::filesystem;
using client::Client;
using client::ClientConfig;

using testing::FileBytes;
using Frame = testing::TumFrame;
const std::string kTum = testing::TumRoot();
const std::string kSession = "tum";

bool HaveData() { return fs::exists(kTum + "/groundtruth.txt"); }
std::vector<Frame> Frames() { return testing::TumFrames(); }

// TUM freiburg2's colour camera; the keyframe is the submap frame itself.
v1::CameraImage Image(const Frame& f) {
  v1::CameraImage im;
  im.set_camera_id("rgb");
  im.set_encoding("png");
  im.set_data(FileBytes(f.rgb));
  const PinholeCamera c = testing::TumCamera();
  auto* k = im.mutable_intrinsics();
  k->set_width_px(c.width);
  k->set_height_px(c.height);
  k->set_fx_px(c.fx);
  k->set_fy_px(c.fy);
  k->set_cx_px(c.cx);
  k->set_cy_px(c.cy);
  return im;
}

// A vocabulary trained on the frames (a map's own images, as cairn-vocab
// does), saved in dir; "" (with a failure recorded) when that fails.
std::string SaveTumVocabulary(const std::vector<Frame>& frames, const fs::path& dir) {
  std::vector<std::vector<OrbDescriptor>> train;
  for (const auto& f : frames) {
    auto feats = ExtractImageFeatures(FileBytes(f.rgb), testing::TumCamera());
    EXPECT_TRUE(feats.ok()) << feats.error();
    if (!feats.ok()) return "";
    train.push_back(feats->descriptors);
  }
  VocabularyTrainConfig vc;
  vc.words = 256;
  auto v = TrainVocabulary(train, vc);
  EXPECT_TRUE(v.ok()) << v.error();
  if (!v.ok()) return "";
  fs::create_directories(dir);
  const std::string path = (dir / "vocab.safetensors").string();
  const Status saved = SaveVocabulary(*v, path);
  EXPECT_TRUE(saved.ok()) << saved.error();
  return saved.ok() ? path : "";
}

// A camera server: that vocabulary and the committed image descriptor, by
// which keyframes are retrieved.
std::vector<std::string> CameraServerArgs(const std::string& vocab) {
  return {"--log-level", "warn", "--vocabulary", vocab, "--image-model",
          std::string(CAIRN_SOURCE_DIR) + "/models/cairn-image.safetensors"};
}

class CameraServiceTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!HaveData()) return;
    frames_ = new std::vector<Frame>(Frames());
    ASSERT_EQ(frames_->size(), 5u);
    vocab_dir_ = new fs::path(fs::temp_directory_path() / ("cairn-vocab-" + std::to_string(getpid())));
    const std::string vocab = SaveTumVocabulary(*frames_, *vocab_dir_);
    ASSERT_FALSE(vocab.empty());
    server_ = new testing::ServerProcess(CameraServerArgs(vocab));
    ASSERT_TRUE(server_->started()) << server_->error();
    ClientConfig cc;
    cc.target = server_->target();
    client_ = new Client(cc);
    ASSERT_TRUE(client_->WaitConnected(std::chrono::seconds(10)));
    // Keyframes 0, 2 and 4, each a submap of its own depth cloud.
    ASSERT_TRUE(client_->CreateSession(kSession, "TUM fr2", "Kinect").ok());
    std::vector<v1::Submap> submaps;
    for (int i : {0, 2, 4}) {
      const Frame& f = (*frames_)[i];
      auto cloud = ReadPcd(f.pcd);
      ASSERT_TRUE(cloud.ok()) << cloud.error();
      v1::Submap s;
      s.set_id(kSession + "/" + std::to_string(i));
      s.set_session_id(kSession);
      *s.mutable_origin() = api::FromPose(f.camera_in_world);
      s.set_time_ns(1'000'000'000LL * (i + 1));
      auto g = api::DracoCloud(*cloud);
      ASSERT_TRUE(g.ok()) << g.error();
      *s.mutable_geometry() = *g;
      *s.add_images() = Image(f);
      submaps.push_back(std::move(s));
    }
    auto st = client_->IngestSubmaps(submaps);
    ASSERT_TRUE(st.ok()) << st.error_message();
    ASSERT_TRUE(client_->CommitSession(kSession).ok());
  }
  static void TearDownTestSuite() {
    delete client_;
    if (server_) EXPECT_EQ(server_->Stop(), 0);
    delete server_;
    if (vocab_dir_) fs::remove_all(*vocab_dir_);
    delete vocab_dir_;
    delete frames_;
    client_ = nullptr;
    server_ = nullptr;
    vocab_dir_ = nullptr;
    frames_ = nullptr;
  }
  void SetUp() override {
    CAIRN_NEED_DATA(HaveData(), kTum);
    ASSERT_NE(client_, nullptr);
  }
  static v1::Scan CameraQuery(int frame) {
    v1::Scan q;
    *q.add_images() = Image((*frames_)[frame]);
    return q;
  }

  static testing::ServerProcess* server_;
  static Client* client_;
  static fs::path* vocab_dir_;
  static std::vector<Frame>* frames_;
};

testing::ServerProcess* CameraServiceTest::server_ = nullptr;
Client* CameraServiceTest::client_ = nullptr;
fs::path* CameraServiceTest::vocab_dir_ = nullptr;
std::vector<Frame>* CameraServiceTest::frames_ = nullptr;

TEST_F(CameraServiceTest, MapRecordsTheImageKind) {
  v1::GetMapInfoResponse info;
  ASSERT_TRUE(client_->GetMapInfo(&info).ok());
  std::set<std::string> kinds(info.descriptor_kinds().begin(), info.descriptor_kinds().end());
  EXPECT_TRUE(kinds.count("image_bow"));
  EXPECT_TRUE(kinds.count("image_global"));
}

// A keyframe's own image: its submap ranks first and the prior is the
// keyframe's ground-truth pose, reliable, with a full covariance.
TEST_F(CameraServiceTest, AKeyframeImageFindsItsSubmapAndPose) {
  for (int i : {0, 2, 4}) {
    v1::LocalizationResult r;
    auto st = client_->QueryPlace(CameraQuery(i), &r);
    ASSERT_TRUE(st.ok()) << st.error_message();
    EXPECT_EQ(r.descriptor_kind(), v1::DESCRIPTOR_KIND_IMAGE);
    std::printf("  frame %d: features %.1f ms, retrieval %.2f ms, PnP %.1f ms, prior %.2f ms, server %.1f ms\n", i,
                r.timing().descriptor_ms(), r.timing().retrieval_ms(), r.timing().verification_ms(),
                r.timing().pose_ms(), r.timing().server_total_ms());
    ASSERT_GE(r.candidates_size(), 1);
    EXPECT_EQ(r.candidates(0).submap_id(), kSession + "/" + std::to_string(i));
    EXPECT_GT(r.candidates(0).verification_score(), 100.f);
    const auto& p = r.pose_prior();
    ASSERT_TRUE(p.valid());
    EXPECT_TRUE(p.reliable()) << p.unreliable_reason();
    auto pose = api::ToPose(p.pose(), "pose");
    ASSERT_TRUE(pose.ok());
    EXPECT_LT((pose->translation() - (*frames_)[i].camera_in_world.translation()).norm(), 0.05);
    EXPECT_LT(RotationAngle(*pose, (*frames_)[i].camera_in_world) * 180 / M_PI, 1.0);
    ASSERT_EQ(p.covariance_size(), 36);
    EXPECT_GT(p.covariance(0), 0.0);
    EXPECT_LT(std::sqrt(p.covariance(0)), 0.1);
  }
}

// Frames 1 and 3 lie 47-72 degrees from every keyframe: PnP cannot hold,
// and the prior must say so instead of being confidently wrong.
TEST_F(CameraServiceTest, AFrameFarFromEveryKeyframeIsUnreliable) {
  for (int i : {1, 3}) {
    v1::LocalizationResult r;
    auto st = client_->QueryPlace(CameraQuery(i), &r);
    ASSERT_TRUE(st.ok()) << st.error_message();
    const auto& p = r.pose_prior();
    if (!p.reliable()) {
      EXPECT_FALSE(p.unreliable_reason().empty());
      continue;
    }
    auto pose = api::ToPose(p.pose(), "pose");
    ASSERT_TRUE(pose.ok());
    EXPECT_LT((pose->translation() - (*frames_)[i].camera_in_world.translation()).norm(), 0.25) << "reliable but wrong";
  }
}

TEST_F(CameraServiceTest, BadImagesAreRefusedNamingTheField) {
  auto expect_invalid = [&](const v1::Scan& q, const std::string& field) {
    v1::LocalizationResult r;
    auto st = client_->QueryPlace(q, &r);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << field << ": " << st.error_message();
    EXPECT_NE(st.error_message().find(field), std::string::npos) << st.error_message();
  };
  v1::Scan q = CameraQuery(0);
  q.mutable_images(0)->clear_intrinsics();
  expect_invalid(q, "scan.images[0].intrinsics");
  q = CameraQuery(0);
  q.mutable_images(0)->set_data("definitely not a PNG");
  expect_invalid(q, "scan.images[0].data");
  q = CameraQuery(0);
  q.mutable_images(0)->mutable_intrinsics()->set_width_px(1280);
  expect_invalid(q, "scan.images[0].intrinsics");
  q = CameraQuery(0);
  q.mutable_images(0)->mutable_intrinsics()->set_fx_px(-5);
  expect_invalid(q, "scan.images[0].intrinsics");
  q = CameraQuery(0);
  q.mutable_images(0)->set_encoding("bmp");
  expect_invalid(q, "scan.images[0].encoding");
  q = CameraQuery(0);
  q.mutable_images(0)->mutable_intrinsics()->set_distortion_model("fisheye");
  expect_invalid(q, "scan.images[0].intrinsics.distortion_model");
  q = CameraQuery(0);
  q.mutable_images(0)->mutable_sensor_from_camera()->mutable_rotation()->set_w(std::nan(""));
  expect_invalid(q, "scan.images[0].sensor_from_camera");
  q = CameraQuery(0);
  q.mutable_images(0)->mutable_intrinsics()->set_width_px(100000);
  q.mutable_images(0)->mutable_intrinsics()->set_height_px(100000);
  expect_invalid(q, "pixels per image");
  q = CameraQuery(0);
  q.set_descriptor_kind(v1::DESCRIPTOR_KIND_SCAN_CONTEXT);
  expect_invalid(q, "descriptor IMAGE");
}

// A keyframe that does not decode fails its whole batch: nothing is stored.
TEST_F(CameraServiceTest, ABadKeyframeFailsTheBatch) {
  ASSERT_TRUE(client_->CreateSession("bad", "bad keyframes", "Kinect").ok());
  auto cloud = ReadPcd((*frames_)[1].pcd);
  ASSERT_TRUE(cloud.ok());
  v1::Submap s;
  s.set_id("bad/1");
  s.set_session_id("bad");
  *s.mutable_origin() = api::FromPose((*frames_)[1].camera_in_world);
  auto g = api::DracoCloud(*cloud);
  ASSERT_TRUE(g.ok());
  *s.mutable_geometry() = *g;
  *s.add_images() = Image((*frames_)[1]);
  s.mutable_images(0)->set_data("junk");
  auto st = client_->IngestSubmaps({s});
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << st.error_message();
  EXPECT_NE(st.error_message().find("submaps[0].images[0].data"), std::string::npos) << st.error_message();
  std::vector<v1::Submap> got;
  EXPECT_FALSE(client_->GetSubmaps({"bad/1"}, &got).ok());
}

// The frame's depth cloud as a 16-bit PNG in millimetres, as an RGB-D camera sends it.
std::string DepthPng(const Frame& f, int width = 640, int height = 480) {
  auto cloud = ReadPcd(f.pcd);
  EXPECT_TRUE(cloud.ok());
  std::vector<uint16_t> mm(static_cast<size_t>(width) * height, 0);
  for (const auto& p : cloud->xyz) {
    const int u = static_cast<int>(std::lround(520.9 * p.x() / p.z() + 325.1));
    const int v = static_cast<int>(std::lround(521.0 * p.y() / p.z() + 249.7));
    if (u < 0 || v < 0 || u >= width || v >= height) continue;
    uint16_t& d = mm[static_cast<size_t>(v) * width + u];
    const auto z = static_cast<uint16_t>(std::lround(p.z() * 1000));
    if (d == 0 || z < d) d = z;
  }
  auto png = EncodePng16(mm, width, height);
  EXPECT_TRUE(png.ok());
  return png.ok() ? *png : std::string();
}

// With depth the matches are verified in 3D as well: the keyframe's submap
// still ranks first, reliable, its score bounded by the 3D-consistent matches.
TEST_F(CameraServiceTest, DepthVerifiesTheMatchesIn3d) {
  v1::Scan q = CameraQuery(2);
  q.mutable_images(0)->set_depth_png16_mm(DepthPng((*frames_)[2]));
  v1::LocalizationResult r;
  auto st = client_->QueryPlace(q, &r);
  ASSERT_TRUE(st.ok()) << st.error_message();
  ASSERT_GE(r.candidates_size(), 1);
  EXPECT_EQ(r.candidates(0).submap_id(), "tum/2");
  EXPECT_GT(r.candidates(0).verification_score(), 50.f);
  EXPECT_TRUE(r.pose_prior().reliable()) << r.pose_prior().unreliable_reason();
  // A depth image of another size is refused by name.
  q.mutable_images(0)->set_depth_png16_mm(DepthPng((*frames_)[2], 320, 240));
  st = client_->QueryPlace(q, &r);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << st.error_message();
  EXPECT_NE(st.error_message().find("depth_png16_mm"), std::string::npos) << st.error_message();
}

// The Python example sends a JPEG (features are extracted on the server, so
// the client needs no image library) and gets the keyframe's submap first.
TEST_F(CameraServiceTest, ThePythonExampleSendsAJpeg) {
  const std::string gen = CAIRN_PY_GEN;
  if (!fs::exists(gen + "/cairn/v1/cairn_pb2.py")) GTEST_SKIP() << "no Python stubs in " << gen;
  const cv::Mat img = cv::imread((*frames_)[2].rgb, cv::IMREAD_COLOR);
  std::vector<uint8_t> jpeg;
  ASSERT_TRUE(cv::imencode(".jpg", img, jpeg, {cv::IMWRITE_JPEG_QUALITY, 90}));
  const std::string path = (*vocab_dir_ / "frame2.jpg").string();
  std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(jpeg.data()), jpeg.size());
  const std::string cmd = "PYTHONPATH=" + gen + " /usr/bin/python3 " + std::string(CAIRN_SOURCE_DIR) +
                          "/client/python/cairn_example.py --server " + server_->target() + " --image " + path +
                          " --fx 520.9 --fy 521.0 --cx 325.1 --cy 249.7 --expect-top tum/2 > " +
                          (*vocab_dir_ / "py.log").string() + " 2>&1";
  const int rc = std::system(cmd.c_str());
  const std::string log = FileBytes((*vocab_dir_ / "py.log").string());
  EXPECT_EQ(rc, 0) << log;
  EXPECT_NE(log.find("DESCRIPTOR_KIND_IMAGE"), std::string::npos) << log;
  EXPECT_NE(log.find("reliable True"), std::string::npos) << log;
}

// The CLI localizes a TUM RGB-D folder against the map and scores it
// against the folder's ground truth: the keyframes are found, nothing is
// reliable and wrong.
TEST_F(CameraServiceTest, TheCliLocalizesATumFolder) {
  const std::string log_path = (*vocab_dir_ / "cli.log").string();
  const std::string cmd = std::string(CAIRN_CLI_BIN) + " --server " + server_->target() + " localize-images " + kTum +
                          " --fx 520.9 --fy 521.0 --cx 325.1 --cy 249.7 --recall-radius-m 0.5 > " + log_path + " 2>&1";
  const int rc = std::system(cmd.c_str());
  const std::string log = FileBytes(log_path);
  ASSERT_EQ(rc, 0) << log;
  EXPECT_NE(log.find("tum layout"), std::string::npos) << log;
  // Frames 0, 2 and 4 are keyframes; 1 and 3 lie between them.
  EXPECT_NE(log.find("0 wrong by more than 1 m or 5 deg"), std::string::npos) << log;
  int hits = 0, n = 0;
  ASSERT_NE(log.find("Recall@1"), std::string::npos) << log;
  std::sscanf(log.c_str() + log.find("Recall@1"), "Recall@1 (%*d m): %*f (%d/%d)", &hits, &n);
  EXPECT_EQ(n, 5) << log;
  EXPECT_GE(hits, 3) << log;
}

// Without a vocabulary a server says what it needs instead of guessing.
TEST(CameraServiceWithoutVocabulary, CameraQueriesNeedAVocabulary) {
  CAIRN_NEED_DATA(HaveData(), kTum);
  testing::ServerProcess server({"--log-level", "warn"});
  ASSERT_TRUE(server.started()) << server.error();
  ClientConfig cc;
  cc.target = server.target();
  Client c(cc);
  ASSERT_TRUE(c.WaitConnected(std::chrono::seconds(10)));
  v1::Scan q;
  *q.add_images() = Image(Frames()[0]);
  v1::LocalizationResult r;
  auto st = c.QueryPlace(q, &r);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << st.error_message();
  EXPECT_NE(st.error_message().find("--vocabulary"), std::string::npos) << st.error_message();
}

// Two keyframes of one place whose poses in the map disagree (here the same
// keyframe stored twice, once 2 m off: two sessions badly aligned there)
// both anchor a PnP pose with many inliers. Neither is another place, so
// only their disagreement can tell: the prior says it is unreliable.
TEST(CameraServiceShiftedKeyframe, KeyframesOfOnePlaceThatDisagreeMakeThePriorUnreliable) {
  CAIRN_NEED_DATA(HaveData(), kTum);
  const std::vector<Frame> frames = Frames();
  const fs::path dir = fs::temp_directory_path() / ("cairn-vocab-shift-" + std::to_string(getpid()));
  const std::string vocab = SaveTumVocabulary(frames, dir);
  ASSERT_FALSE(vocab.empty());
  testing::ServerProcess server(CameraServerArgs(vocab));
  ASSERT_TRUE(server.started()) << server.error();
  ClientConfig cc;
  cc.target = server.target();
  Client c(cc);
  ASSERT_TRUE(c.WaitConnected(std::chrono::seconds(10)));
  ASSERT_TRUE(c.CreateSession(kSession, "TUM fr2", "Kinect").ok());
  auto cloud = ReadPcd(frames[0].pcd);
  ASSERT_TRUE(cloud.ok()) << cloud.error();
  auto g = api::DracoCloud(*cloud);
  ASSERT_TRUE(g.ok()) << g.error();
  std::vector<v1::Submap> submaps;
  for (double shift : {0.0, 2.0}) {
    v1::Submap s;
    s.set_id(kSession + "/shift" + std::to_string(static_cast<int>(shift)));
    s.set_session_id(kSession);
    Pose origin = frames[0].camera_in_world;
    origin.translation().x() += shift;
    *s.mutable_origin() = api::FromPose(origin);
    s.set_time_ns(1'000'000'000LL * (1 + static_cast<int>(shift)));
    *s.mutable_geometry() = *g;
    *s.add_images() = Image(frames[0]);
    submaps.push_back(std::move(s));
  }
  auto st = c.IngestSubmaps(submaps);
  ASSERT_TRUE(st.ok()) << st.error_message();
  ASSERT_TRUE(c.CommitSession(kSession).ok());
  v1::Scan q;
  *q.add_images() = Image(frames[0]);
  v1::LocalizationResult r;
  st = c.QueryPlace(q, &r);
  ASSERT_TRUE(st.ok()) << st.error_message();
  ASSERT_GE(r.candidates_size(), 2);
  EXPECT_GT(r.candidates(0).verification_score(), 100.f);
  EXPECT_GT(r.candidates(1).verification_score(), 100.f);
  EXPECT_TRUE(r.pose_prior().valid());
  EXPECT_FALSE(r.pose_prior().reliable());
  EXPECT_EQ(r.pose_prior().unreliable_reason(), "inconsistent_keyframes");
  EXPECT_EQ(server.Stop(), 0);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace cairn
