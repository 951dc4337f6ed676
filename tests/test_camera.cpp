// The camera path's parts on real images: ORB on the TUM RGB-D frames and
// OpenCV's sample pairs with ground truth (graffiti homography, aloe stereo
// disparity), lifting to 3D, PnP with its covariance, the vocabulary.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include <opencv2/imgcodecs.hpp>

#include "camera/camera.h"
#include "camera/camera_pose.h"
#include "camera/image_codec.h"
#include "camera/vocabulary.h"
#include "io/pcd.h"
#include "support/tum_frames.h"
#include "test_util.h"

namespace {

using namespace cairn;
namespace fs = std::filesystem;
using test::SharedData;

const std::string kOpencvData = "/usr/share/doc/opencv-doc/examples/data/";

using cairn::testing::TumCamera;
using cairn::testing::TumFrame;
using cairn::testing::TumFrames;
using cairn::testing::FileBytes;

// A nominal camera for an image of unknown calibration (matching only).
PinholeCamera CameraOfSize(const std::string& bytes) {
  PinholeCamera c;
  auto size = EncodedImageSize(bytes);
  EXPECT_TRUE(size.ok()) << size.error();
  if (!size.ok()) return c;
  c.width = size->x();
  c.height = size->y();
  c.fx = c.fy = c.width;
  c.cx = c.width / 2.0;
  c.cy = c.height / 2.0;
  return c;
}

double PositionError(const Pose& a, const Pose& b) { return (a.translation() - b.translation()).norm(); }
double AngleErrorDeg(const Pose& a, const Pose& b) { return RotationAngle(a, b) * 180.0 / M_PI; }

TEST(ImageFeatures, DecodesTumFramesAndRejectsBadInput) {
  CAIRN_REQUIRE_SHARED("tum_fr2_5frames/rgb");
  const auto frames = TumFrames();
  ASSERT_EQ(frames.size(), 5u);
  auto f = ExtractImageFeatures(FileBytes(frames[0].rgb), TumCamera());
  ASSERT_TRUE(f.ok()) << f.error();
  EXPECT_GT(f->size(), 500u);
  for (const auto& kp : f->keypoints) {
    EXPECT_GE(kp.x(), 0.f);
    EXPECT_LT(kp.x(), 640.f);
  }
  PinholeCamera wrong = TumCamera();
  wrong.width = 1280;
  auto e = ExtractImageFeatures(FileBytes(frames[0].rgb), wrong);
  ASSERT_FALSE(e.ok());
  EXPECT_NE(e.error().find("intrinsics"), std::string::npos) << e.error();
  auto junk = ExtractImageFeatures("not an image at all", TumCamera());
  ASSERT_FALSE(junk.ok());
  EXPECT_NE(junk.error().find("data"), std::string::npos);
  PinholeCamera bad = TumCamera();
  bad.fx = -1;
  EXPECT_FALSE(CheckCamera(bad).ok());
  bad = TumCamera();
  bad.distortion = {0.1, 0.2, 0.3};
  EXPECT_NE(CheckCamera(bad).error().find("distortion"), std::string::npos);
}

// Graffiti 1 -> 3 (a 40 degree viewpoint change): the mutual nearest
// matches agree with the ground-truth homography well enough for RANSAC,
// and a ratio test, when configured, keeps a cleaner subset.
TEST(FeatureMatching, GraffitiMatchesFollowTheHomography) {
  CAIRN_NEED_DATA(fs::exists(kOpencvData + "graf1.png"), kOpencvData << "graf1.png (apt opencv-doc)");
  const Eigen::Matrix3d h = (Eigen::Matrix3d() << 7.6285898e-01, -2.9922929e-01, 2.2567123e+02, 3.3443473e-01,
                             1.0143901e+00, -7.6999973e+01, 3.4663091e-04, -1.4364524e-05, 1.0)
                                .finished();
  const PinholeCamera c = CameraOfSize(FileBytes(kOpencvData + "graf1.png"));
  ImageFeatureConfig fc;
  fc.max_features = 3000;
  auto a = ExtractImageFeatures(FileBytes(kOpencvData + "graf1.png"), c, fc);
  auto b = ExtractImageFeatures(FileBytes(kOpencvData + "graf3.png"), c, fc);
  ASSERT_TRUE(a.ok()) << a.error();
  ASSERT_TRUE(b.ok()) << b.error();
  auto on_homography = [&](const std::vector<std::pair<int, int>>& m) {
    int good = 0;
    for (auto [i, j] : m) {
      const Eigen::Vector3d p = h * a->keypoints[i].cast<double>().homogeneous();
      if ((p.hnormalized() - b->keypoints[j].cast<double>()).norm() < 4.0) ++good;
    }
    return good;
  };
  const auto m = MatchFeatures(a->descriptors, b->descriptors);
  const int good = on_homography(m);
  EXPECT_GE(good, 60) << m.size() << " matches";
  EXPECT_GE(good, 0.35 * m.size()) << good << " of " << m.size();
  FeatureMatchConfig strict;
  strict.ratio = 0.8f;
  const auto ms = MatchFeatures(a->descriptors, b->descriptors, strict);
  const int good_strict = on_homography(ms);
  EXPECT_GE(good_strict, 60) << ms.size() << " matches";
  EXPECT_GE(good_strict, 0.5 * ms.size()) << good_strict << " of " << ms.size();
  EXPECT_GT(static_cast<double>(good_strict) / ms.size(), static_cast<double>(good) / m.size());
}

// Ties are ambiguous: a query feature whose two nearest map features are
// equally near is not matched (a repeated facade's windows); one nearer
// than its runner-up is, without a ratio test.
TEST(FeatureMatching, TiesAreDroppedAndNearWinnersKept) {
  const OrbDescriptor window{0x0123456789abcdefull, 0x0f0f0f0f0f0f0f0full, 0x1111222233334444ull, 0x5555666677778888ull};
  OrbDescriptor other = window;
  other[0] ^= 0xffffull;  // 16 bits from `window`
  OrbDescriptor near = window;
  near[1] ^= 0x3full;  // 6 bits from `window`
  OrbDescriptor far = window;
  far[2] ^= 0x7full;  // 7 bits from `window`
  // Two identical map features: the query's nearest two tie.
  EXPECT_TRUE(MatchFeatures({window}, {window, window, other}).empty());
  // 6 against 7 bits: a 0.85 ratio test drops it, the default keeps it.
  const auto kept = MatchFeatures({window}, {near, far, other});
  ASSERT_EQ(kept.size(), 1u);
  EXPECT_EQ(kept[0], std::make_pair(0, 0));
  FeatureMatchConfig strict;
  strict.ratio = 0.85f;
  EXPECT_TRUE(MatchFeatures({window}, {near, far, other}, strict).empty());
}

// Synthetic scene with known pose: PnP finds it through 40% outliers, and
// the covariance is honest (NEES within the chi2(6) 95% bound in >= 90%).
TEST(CameraPose, RecoversKnownPosesWithHonestCovariance) {
  PinholeCamera cam;
  cam.width = 1280;
  cam.height = 960;
  cam.fx = cam.fy = 640;
  cam.cx = 640;
  cam.cy = 480;
  // A forward camera on a LiDAR sensor (x forward, z up).
  Eigen::Matrix3d r;
  r << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  cam.camera_in_sensor.linear() = r;
  cam.camera_in_sensor.translation() = Eigen::Vector3d(0.25, 0, -0.3);
  std::mt19937 rng(5);
  std::normal_distribution<double> px(0.0, 1.0);
  std::uniform_real_distribution<double> u01(0, 1);
  int within = 0, found = 0;
  const int trials = 60;
  for (int t = 0; t < trials; ++t) {
    AnchoredFeatures map;
    ImageFeatures query;
    query.width = cam.width;
    query.height = cam.height;
    const Pose truth = Eigen::Translation3d(u01(rng) * 4 - 2, u01(rng) * 2 - 1, u01(rng) * 0.2) *
                       Eigen::AngleAxisd(u01(rng) * 0.4 - 0.2, Eigen::Vector3d::UnitZ());
    const Pose cam_in_frame = truth * cam.camera_in_sensor;
    for (int i = 0; i < 400; ++i) {
      // Facades 8-30 m ahead, the ground below.
      const Eigen::Vector3d x(8 + 22 * u01(rng), 30 * u01(rng) - 15, u01(rng) * 8 - 1.8);
      const Eigen::Vector3d pc = cam_in_frame.inverse() * x;
      if (pc.z() < 1) continue;
      Eigen::Vector2d uv(cam.fx * pc.x() / pc.z() + cam.cx, cam.fy * pc.y() / pc.z() + cam.cy);
      if (uv.x() < 0 || uv.y() < 0 || uv.x() >= cam.width || uv.y() >= cam.height) continue;
      OrbDescriptor d;
      for (auto& w : d) w = (static_cast<uint64_t>(rng()) << 32) | rng();
      map.points.push_back(x.cast<float>());
      map.descriptors.push_back(d);
      if (u01(rng) < 0.4) uv = Eigen::Vector2d(u01(rng) * cam.width, u01(rng) * cam.height);  // outlier
      else uv += Eigen::Vector2d(px(rng), px(rng));
      query.keypoints.push_back(uv.cast<float>());
      query.descriptors.push_back(d);
    }
    const CameraPose p = EstimateCameraPose(query, map, cam);
    if (!p.found) continue;
    ++found;
    EXPECT_LT(PositionError(p.sensor_in_frame, truth), 0.3);
    Eigen::Matrix<double, 6, 1> e;
    e.head<3>() = truth.translation() - p.sensor_in_frame.translation();
    const Eigen::AngleAxisd aa(truth.linear() * p.sensor_in_frame.linear().transpose());
    e.tail<3>() = aa.angle() * aa.axis();
    within += e.dot(p.covariance.ldlt().solve(e)) <= 12.59;
    EXPECT_EQ(CameraPoseUnreliableReason(p), "");
  }
  EXPECT_EQ(found, trials);
  EXPECT_GE(within, 0.9 * trials) << within << " of " << trials << " within the chi2(6) 95% bound";
}

// Real frames: each TUM frame lifted from its own depth cloud; the next
// frame (47-72 degrees away) is registered against it. Whatever PnP
// finds must be either right or flagged: never reliable and wrong.
TEST(CameraPose, TumFramesAreRightOrUnreliable) {
  CAIRN_REQUIRE_SHARED("tum_fr2_5frames/pcd");
  const auto frames = TumFrames();
  ASSERT_EQ(frames.size(), 5u);
  const PinholeCamera cam = TumCamera();
  std::vector<ImageFeatures> feats;
  std::vector<AnchoredFeatures> lifted;
  for (const auto& f : frames) {
    auto im = ExtractImageFeatures(FileBytes(f.rgb), cam);
    ASSERT_TRUE(im.ok()) << im.error();
    auto cloud = ReadPcd(f.pcd);
    ASSERT_TRUE(cloud.ok()) << cloud.error();
    AnchoredFeatures a = LiftFeatures(*im, cam, *cloud);
    // Keypoints on depth edges (most corners of an office) are not lifted.
    EXPECT_GT(a.size(), im->size() / 8) << f.rgb;
    feats.push_back(std::move(*im));
    lifted.push_back(std::move(a));
  }
  // Against itself a frame recovers the identity with many inliers.
  const CameraPose self = EstimateCameraPose(feats[0], lifted[0], cam);
  ASSERT_TRUE(self.found) << self.failure;
  EXPECT_LT(self.sensor_in_frame.translation().norm(), 0.02);
  EXPECT_LT(AngleErrorDeg(self.sensor_in_frame, Pose::Identity()), 0.5);
  EXPECT_EQ(CameraPoseUnreliableReason(self), "");
  int reliable_wrong = 0;
  for (size_t i = 0, j = 1; j < frames.size(); ++i, ++j) {
    const Pose truth = frames[i].camera_in_world.inverse() * frames[j].camera_in_world;
    const CameraPose p = EstimateCameraPose(feats[j], lifted[i], cam);
    const std::string reason = CameraPoseUnreliableReason(p);
    const double de = PositionError(p.sensor_in_frame, truth), ae = AngleErrorDeg(p.sensor_in_frame, truth);
    std::printf("frame %zu -> %zu: matches %d inliers %d error %.2f m %.1f deg reliable %s\n", j, i, p.matches,
                p.inliers, de, ae, reason.empty() ? "yes" : reason.c_str());
    if (reason.empty() && (de > 0.25 || ae > 5)) ++reliable_wrong;
  }
  EXPECT_EQ(reliable_wrong, 0);
}

// The depth-image path gives the same anchors as the cloud path when the
// depth image is the cloud rendered into the camera.
TEST(Lift, DepthImageAgreesWithCloud) {
  CAIRN_REQUIRE_SHARED("tum_fr2_5frames/pcd");
  const auto frames = TumFrames();
  const PinholeCamera cam = TumCamera();
  auto im = ExtractImageFeatures(FileBytes(frames[1].rgb), cam);
  auto cloud = ReadPcd(frames[1].pcd);
  ASSERT_TRUE(im.ok() && cloud.ok());
  DepthImage depth;
  depth.width = cam.width;
  depth.height = cam.height;
  depth.depth_m.assign(static_cast<size_t>(cam.width) * cam.height, 0.f);
  for (const auto& p : cloud->xyz) {
    const int u = static_cast<int>(std::lround(cam.fx * p.x() / p.z() + cam.cx));
    const int v = static_cast<int>(std::lround(cam.fy * p.y() / p.z() + cam.cy));
    if (u < 0 || v < 0 || u >= cam.width || v >= cam.height) continue;
    float& d = depth.depth_m[static_cast<size_t>(v) * cam.width + u];
    if (d == 0 || p.z() < d) d = p.z();
  }
  const AnchoredFeatures a = LiftFeatures(*im, cam, *cloud);
  const AnchoredFeatures b = LiftFeaturesWithDepth(*im, cam, depth);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) EXPECT_LT((a.points[i] - b.points[i]).norm(), 1e-4);
  // A 16-bit PNG that is not one is refused by name.
  EXPECT_NE(DecodeDepthPng16("junk").error().find("depth_png16_mm"), std::string::npos);
}

// The codec the server decodes with agrees with OpenCV on real files, and
// broken or foreign bytes are errors, never crashes.
TEST(ImageCodec, RoundTripsAndAgreesWithOpenCv) {
  CAIRN_REQUIRE_SHARED("tum_fr2_5frames/rgb");
  const std::string png = FileBytes(TumFrames()[0].rgb);
  auto grey = DecodeImage(png, 1);
  ASSERT_TRUE(grey.ok()) << grey.error();
  const cv::Mat ref = cv::imread(TumFrames()[0].rgb, cv::IMREAD_GRAYSCALE);
  ASSERT_EQ(grey->width, ref.cols);
  ASSERT_EQ(grey->height, ref.rows);
  int maxdiff = 0;
  for (int v = 0; v < ref.rows; ++v)
    for (int u = 0; u < ref.cols; ++u)
      maxdiff = std::max(maxdiff, std::abs(int(grey->pixels[v * ref.cols + u]) - int(ref.at<uint8_t>(v, u))));
  EXPECT_LE(maxdiff, 1);  // grey conversions round differently
  auto rgb = DecodeImage(png, 3);
  ASSERT_TRUE(rgb.ok());
  auto again = EncodePng(*rgb);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(DecodeImage(*again, 3)->pixels, rgb->pixels);
  auto jpg = EncodeJpeg(*rgb, 90);
  ASSERT_TRUE(jpg.ok()) << jpg.error();
  auto dj = DecodeImage(*jpg, 3);
  ASSERT_TRUE(dj.ok()) << dj.error();
  double err = 0;
  for (size_t i = 0; i < dj->pixels.size(); ++i) err += std::abs(int(dj->pixels[i]) - int(rgb->pixels[i]));
  EXPECT_LT(err / dj->pixels.size(), 4.0);
  auto dims = ImageDimensions(*jpg);
  ASSERT_TRUE(dims.ok());
  EXPECT_EQ(dims->first, 640);
  EXPECT_EQ(dims->second, 480);
  // 16-bit depth: written, read back exactly, and as OpenCV reads it.
  std::vector<uint16_t> depth(64 * 48);
  for (size_t i = 0; i < depth.size(); ++i) depth[i] = static_cast<uint16_t>(i * 13 % 65536);
  auto d16 = EncodePng16(depth, 64, 48);
  ASSERT_TRUE(d16.ok());
  int w = 0, h = 0;
  auto back = DecodePng16(*d16, &w, &h);
  ASSERT_TRUE(back.ok()) << back.error();
  EXPECT_EQ(*back, depth);
  const cv::Mat cvd = cv::imdecode(cv::Mat(1, int(d16->size()), CV_8U, d16->data()), cv::IMREAD_ANYDEPTH);
  ASSERT_EQ(cvd.type(), CV_16U);
  EXPECT_EQ(cvd.at<uint16_t>(10, 20), depth[10 * 64 + 20]);
  EXPECT_FALSE(DecodePng16(png, &w, &h).ok());  // 8-bit colour is not depth
  // Broken input.
  EXPECT_FALSE(DecodeImage(png.substr(0, png.size() / 2), 1).ok());
  EXPECT_FALSE(DecodeImage(jpg->substr(0, 200), 1).ok());
  EXPECT_FALSE(DecodeImage("GIF89a....", 1).ok());
  EXPECT_FALSE(DecodeImage("", 3).ok());
}

// Calibrations at the edge of what is accepted never put a point at
// infinity into a stored blob (a map that could not be loaded again).
TEST(Lift, AbsurdCalibrationsAnchorOnlyFinitePoints) {
  CAIRN_REQUIRE_SHARED("tum_fr2_5frames/pcd");
  const auto frames = TumFrames();
  auto cloud = ReadPcd(frames[0].pcd);
  ASSERT_TRUE(cloud.ok());
  PinholeCamera c = TumCamera();
  c.distortion = {0.0, 0.0, 0.0, 10.0};
  ASSERT_TRUE(CheckCamera(c).ok());
  auto f = ExtractImageFeatures(FileBytes(frames[0].rgb), c);
  ASSERT_TRUE(f.ok()) << f.error();
  for (const auto& k : f->keypoints) EXPECT_TRUE(k.allFinite());
  const AnchoredFeatures a = LiftFeatures(*f, c, *cloud);
  for (const auto& p : a.points) ASSERT_TRUE(p.allFinite());
  EXPECT_TRUE(DeserializeAnchoredFeatures(SerializeAnchoredFeatures(a)).ok());
  c = TumCamera();
  c.fx = 1e-40;
  EXPECT_NE(CheckCamera(c).error().find("fx_px"), std::string::npos);
}

TEST(Lift, BlobRoundTripAndCorruption) {
  AnchoredFeatures a;
  for (int i = 0; i < 7; ++i) {
    a.points.emplace_back(i, 2 * i, -i);
    a.descriptors.push_back({uint64_t(i), ~uint64_t(i), 3, 4});
  }
  const std::string blob = SerializeAnchoredFeatures(a);
  auto b = DeserializeAnchoredFeatures(blob);
  ASSERT_TRUE(b.ok()) << b.error();
  EXPECT_EQ(b->points, a.points);
  EXPECT_EQ(b->descriptors, a.descriptors);
  EXPECT_FALSE(DeserializeAnchoredFeatures(blob.substr(0, blob.size() - 1)).ok());
  EXPECT_FALSE(DeserializeAnchoredFeatures("XXXX" + blob.substr(4)).ok());
}

// A vocabulary trained on real images: an image finds itself, the lighting
// change of leuven A -> B finds its pair, and the file round-trips.
TEST(Vocabulary, RetrievesTheSameSceneAcrossLighting) {
  CAIRN_REQUIRE_SHARED("tum_fr2_5frames/rgb");
  CAIRN_NEED_DATA(fs::exists(kOpencvData + "leuvenA.jpg"), kOpencvData << "leuvenA.jpg (apt opencv-doc)");
  std::vector<std::string> files;
  for (const auto& f : TumFrames()) files.push_back(f.rgb);
  for (const char* n : {"graf1.png", "graf3.png", "aloeL.jpg", "leuvenA.jpg"}) files.push_back(kOpencvData + n);
  std::vector<std::vector<OrbDescriptor>> train;
  std::vector<ImageFeatures> feats;
  for (const auto& f : files) {
    const std::string bytes = FileBytes(f);
    const PinholeCamera c = CameraOfSize(bytes);
    auto fe = ExtractImageFeatures(bytes, c);
    ASSERT_TRUE(fe.ok()) << fe.error();
    train.push_back(fe->descriptors);
    feats.push_back(std::move(*fe));
  }
  VocabularyTrainConfig vc;
  vc.words = 256;
  vc.iterations = 8;
  auto v = TrainVocabulary(train, vc);
  ASSERT_TRUE(v.ok()) << v.error();
  std::vector<SparseVector> bows;
  for (const auto& f : feats) bows.push_back(BagOfWords(*v, f.descriptors));
  for (size_t i = 0; i < bows.size(); ++i) {
    EXPECT_NEAR(Dot(bows[i], bows[i]), 1.0f, 1e-4);
    size_t best = 0;
    for (size_t j = 0; j < bows.size(); ++j)
      if (Dot(bows[j], bows[i]) > Dot(bows[best], bows[i])) best = j;
    EXPECT_EQ(best, i);
  }
  // leuvenB was not trained on: it is nearest to leuvenA.
  const std::string bbytes = FileBytes(kOpencvData + "leuvenB.jpg");
  const PinholeCamera c = CameraOfSize(bbytes);
  auto fb = ExtractImageFeatures(bbytes, c);
  ASSERT_TRUE(fb.ok()) << fb.error();
  const SparseVector qb = BagOfWords(*v, fb->descriptors);
  size_t best = 0;
  for (size_t j = 0; j < bows.size(); ++j)
    if (Dot(bows[j], qb) > Dot(bows[best], qb)) best = j;
  EXPECT_EQ(files[best], kOpencvData + "leuvenA.jpg");

  test::TempDir dir;
  v->trained_on = "test images";
  ASSERT_TRUE(SaveVocabulary(*v, dir.file("v.safetensors")).ok());
  auto l = LoadVocabulary(dir.file("v.safetensors"));
  ASSERT_TRUE(l.ok()) << l.error();
  EXPECT_EQ(l->fingerprint, v->fingerprint);
  EXPECT_EQ(l->trained_on, "test images");
  EXPECT_EQ(BagOfWords(*l, fb->descriptors), qb);
  std::ofstream(dir.file("bad.safetensors"), std::ios::binary) << "garbage";
  EXPECT_FALSE(LoadVocabulary(dir.file("bad.safetensors")).ok());
}

}  // namespace
namespace {

// Middlebury aloe (full size): the right view is the left camera moved one
// baseline along x. Left keypoints lifted with the ground-truth disparity
// (depth = f B / d) give PnP the right view's pose.
TEST(CameraPose, AloeStereoPairGivesTheBaseline) {
  CAIRN_NEED_DATA(fs::exists(kOpencvData + "aloeGT.png"), kOpencvData << "aloeGT.png (apt opencv-doc)");
  const std::string l = FileBytes(kOpencvData + "aloeL.jpg"), r = FileBytes(kOpencvData + "aloeR.jpg");
  const PinholeCamera c = CameraOfSize(l);  // f = width; the baseline is then 1 unit
  const cv::Mat gt = cv::imread(kOpencvData + "aloeGT.png", cv::IMREAD_GRAYSCALE);  // disparity in pixels, 0 unknown
  ASSERT_EQ(gt.cols, c.width);
  DepthImage depth;
  depth.width = c.width;
  depth.height = c.height;
  depth.depth_m.assign(static_cast<size_t>(c.width) * c.height, 0.f);
  for (int v = 0; v < c.height; ++v)
    for (int u = 0; u < c.width; ++u)
      if (const int d = gt.at<uint8_t>(v, u); d > 0) depth.depth_m[static_cast<size_t>(v) * c.width + u] = c.fx / d;
  auto a = ExtractImageFeatures(l, c);
  auto b = ExtractImageFeatures(r, c);
  ASSERT_TRUE(a.ok() && b.ok());
  LiftConfig lc;
  lc.min_depth_m = 0.f;
  const AnchoredFeatures left = LiftFeaturesWithDepth(*a, c, depth, lc);
  EXPECT_GT(left.size(), 300u);
  const CameraPose p = EstimateCameraPose(*b, left, c);
  ASSERT_TRUE(p.found) << p.failure;
  EXPECT_EQ(CameraPoseUnreliableReason(p), "");
  const Pose truth(Eigen::Translation3d(1, 0, 0));
  EXPECT_LT(PositionError(p.sensor_in_frame, truth), 0.05) << p.sensor_in_frame.translation().transpose();
  EXPECT_LT(AngleErrorDeg(p.sensor_in_frame, truth), 1.0);
  EXPECT_GT(p.inliers, 150);
}

}  // namespace
