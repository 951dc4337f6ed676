// The learned image descriptor: the C++ network against PyTorch's on a real
// image (the committed weights and the descriptor training/train_image.py
// wrote for it), its thumbnail against OpenCV's area resize, and files that
// are not a cairn-image-1 model refused with the reason.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "camera/camera.h"
#include "camera/image_descriptor.h"
#include "support/tum_frames.h"
#include "test_util.h"

namespace {

using namespace cairn;
namespace fs = std::filesystem;
using cairn::testing::FileBytes;

// CAIRN_IMAGE_MODEL / CAIRN_IMAGE_GOLDEN: another run's export (tests/train_image_smoke.sh).
std::string EnvOr(const char* name, const std::string& fallback) {
  const char* v = std::getenv(name);
  return v && *v ? v : fallback;
}
const std::string kModel = EnvOr("CAIRN_IMAGE_MODEL", std::string(CAIRN_SOURCE_DIR) + "/models/cairn-image.safetensors");
const std::string kGolden = EnvOr("CAIRN_IMAGE_GOLDEN", std::string(CAIRN_SOURCE_DIR) + "/models/cairn-image-golden.json");
const std::string kOpencvData = "/usr/share/doc/opencv-doc/examples/data/";

TEST(ImageDescriptor, MatchesPyTorchOnARealImage) {
  CAIRN_REQUIRE_SHARED("tum_fr2_5frames/rgb");
  auto model = LoadImageDescriptorModel(kModel);
  ASSERT_TRUE(model.ok()) << model.error();
  ASSERT_FALSE(model->networks.empty());
  EXPECT_EQ(model->dim(), 256 * static_cast<int>(model->networks.size()));  // an ensemble: theirs side by side
  EXPECT_NE(model->fingerprint, 0u);
  std::ifstream in(kGolden);
  ASSERT_TRUE(in) << kGolden;
  const auto golden = nlohmann::json::parse(in);
  const std::string image = std::string(CAIRN_SHARED_DATA) + "/tum_fr2_5frames/rgb/" + golden["image"].get<std::string>();
  auto d = DescribeImage(*model, FileBytes(image));
  ASSERT_TRUE(d.ok()) << d.error();
  ASSERT_EQ(d->size(), static_cast<Eigen::Index>(golden["descriptor"].size()));
  Eigen::VectorXf want(d->size());
  for (Eigen::Index i = 0; i < want.size(); ++i) want[i] = golden["descriptor"][static_cast<size_t>(i)].get<float>();
  EXPECT_NEAR(d->norm(), 1.f, 1e-5);
  EXPECT_TRUE(CanDescribe(*model, 128, 96));
  EXPECT_FALSE(CanDescribe(*model, 64, 480));  // smaller images: the bag of words only
  EXPECT_FALSE(DescribeThumbnail(*model, std::vector<uint8_t>(10)).ok());
  EXPECT_LT((*d - want).cwiseAbs().maxCoeff(), 2e-4) << "C++ and PyTorch descriptors differ";
  // Exposure and white balance drop out: a darker, bluer copy of the image
  // stays far nearer to it than another TUM frame.
  cv::Mat im = cv::imread(image, cv::IMREAD_COLOR);
  cv::Mat dim;
  im.convertTo(dim, CV_8UC3, 0.6, 10);
  for (int y = 0; y < dim.rows; ++y)
    for (int x = 0; x < dim.cols; ++x) dim.at<cv::Vec3b>(y, x)[0] = cv::saturate_cast<uint8_t>(dim.at<cv::Vec3b>(y, x)[0] * 1.3);
  std::vector<uint8_t> png;
  cv::imencode(".png", dim, png);
  auto dd = DescribeImage(*model, std::string(png.begin(), png.end()));
  ASSERT_TRUE(dd.ok()) << dd.error();
  const auto frames = cairn::testing::TumFrames();
  auto other = DescribeImage(*model, FileBytes(frames.back().rgb));
  ASSERT_TRUE(other.ok()) << other.error();
  EXPECT_GT(dd->dot(*d), other->dot(*d));
  EXPECT_GT(dd->dot(*d), 0.9f);
}

TEST(ImageDescriptor, ThumbnailIsOpenCvsAreaResize) {
  CAIRN_NEED_DATA(fs::exists(kOpencvData + "graf1.png"), kOpencvData << "graf1.png (apt opencv-doc)");
  const std::string bytes = FileBytes(kOpencvData + "graf1.png");  // 800 x 640: fractional cells both ways
  auto thumb = ImageThumbnail(bytes, 128, 96);
  ASSERT_TRUE(thumb.ok()) << thumb.error();
  cv::Mat im = cv::imread(kOpencvData + "graf1.png", cv::IMREAD_COLOR), want;
  cv::resize(im, want, cv::Size(128, 96), 0, 0, cv::INTER_AREA);
  ASSERT_EQ(thumb->size(), 128u * 96u * 3u);
  int worst = 0;
  for (int y = 0; y < 96; ++y)
    for (int x = 0; x < 128; ++x)
      for (int c = 0; c < 3; ++c)  // ours is RGB, OpenCV's BGR
        worst = std::max(worst, std::abs(static_cast<int>((*thumb)[(y * 128 + x) * 3 + c]) -
                                         static_cast<int>(want.at<cv::Vec3b>(y, x)[2 - c])));
  EXPECT_EQ(worst, 0);
  // Smaller than the thumbnail: refused, not upscaled.
  auto small = ImageThumbnail(bytes, 1024, 96);
  ASSERT_FALSE(small.ok());
  EXPECT_NE(small.error().find("smaller than"), std::string::npos) << small.error();
}

TEST(ImageDescriptor, FilesThatAreNotAModelAreRefused) {
  test::TempDir dir;
  std::ofstream(dir.file("garbage.safetensors"), std::ios::binary) << "garbage";
  EXPECT_FALSE(LoadImageDescriptorModel(dir.file("garbage.safetensors")).ok());
  std::ifstream in(kModel, std::ios::binary);
  ASSERT_TRUE(in) << kModel;
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string committed = ss.str();
  // The committed file with one metadata value's last character replaced
  // (the header keeps its length): the load's error.
  auto tampered = [&](const std::string& value, char last) -> std::string {
    std::string bytes = committed;
    const size_t at = bytes.find(value);
    EXPECT_NE(at, std::string::npos) << value;
    if (at == std::string::npos) return "";
    bytes[at + value.size() - 2] = last;
    std::ofstream(dir.file("tampered.safetensors"), std::ios::binary | std::ios::trunc) << bytes;
    auto m = LoadImageDescriptorModel(dir.file("tampered.safetensors"));
    EXPECT_FALSE(m.ok()) << value << " -> " << last;
    return m.ok() ? "" : m.error();
  };
  // The pooling grid changed: fc.weight no longer fits.
  const std::string grid = tampered("\"pool_rows\":\"2\"", '3');
  EXPECT_NE(grid.find("fc.weight"), std::string::npos) << grid;
  // A metadata value that is not a number is named.
  const std::string width = tampered("\"width\":\"128\"", 'x');
  EXPECT_NE(width.find("width: '12x' is not an integer"), std::string::npos) << width;
  // An ensemble that claims a network more than its tensors hold.
  if (committed.find("\"networks\":\"2\"") != std::string::npos) {
    const std::string more = tampered("\"networks\":\"2\"", '3');
    EXPECT_NE(more.find("n2.conv0.weight and n2.conv0.bias are needed"), std::string::npos) << more;
    const std::string fewer = tampered("\"networks\":\"2\"", '1');  // n1.* then belongs to no network
    EXPECT_NE(fewer.find("conv0.weight and conv0.bias are needed"), std::string::npos) << fewer;
  }
  auto v = LoadImageDescriptorModel(std::string(CAIRN_SOURCE_DIR) + "/models/cairn-vocab.safetensors");
  ASSERT_FALSE(v.ok());
  EXPECT_NE(v.error().find("cairn-image-1"), std::string::npos) << v.error();
}

}  // namespace
