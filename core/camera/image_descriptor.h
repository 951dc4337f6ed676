#pragma once
// A learned global image descriptor for retrieving camera keyframes: a small
// convolutional network (four 3x3 stride-2 convolutions with ReLU, an
// average pool onto a coarse grid, a linear layer, unit length) over a
// thumbnail of the image, trained here on simulated towns under changing
// light (training/train_image.py). It sees the layout and the shading of a
// whole view where the bag of words sees texture patches, and survives the
// change from day to dusk better. Eigen only; the weights are a safetensors
// file like the other learned weights.
#include <Eigen/Core>
#include <string>
#include <string_view>
#include <vector>

#include "common/result.h"

namespace cairn {

struct ImageDescriptorModel {
  struct Conv {
    Eigen::MatrixXf w;  // [out, in * 3 * 3], PyTorch's weight flattened in (in, ky, kx) order
    Eigen::VectorXf b;
  };
  int width = 128, height = 96;  // the thumbnail the network reads
  int pool_rows = 2, pool_cols = 3;
  std::vector<Conv> convs;
  Eigen::MatrixXf fc_w;  // [out, channels * pool_rows * pool_cols]
  Eigen::VectorXf fc_b;
  std::string trained_on;
  uint32_t fingerprint = 0;  // CRC of the shapes and weights: descriptors made by others are stale
  int dim() const { return static_cast<int>(fc_b.size()); }
};

// safetensors, metadata format "cairn-image-1", width, height, pool_rows,
// pool_cols, convs, trained_on; tensors conv<i>.weight [out, in, 3, 3],
// conv<i>.bias, fc.weight, fc.bias. Shapes are checked against each other.
Result<ImageDescriptorModel> LoadImageDescriptorModel(const std::string& path);

// Whether an image of this size can be described (it is at least the
// thumbnail's size; smaller images are retrieved by the bag of words only).
bool CanDescribe(const ImageDescriptorModel& model, int width, int height);

// The descriptor of a colour thumbnail (row-major RGB bytes, width x height
// of the model): per channel standardised first, so exposure and white
// balance drop out. Unit length.
Result<Eigen::VectorXf> DescribeThumbnail(const ImageDescriptorModel& model, const std::vector<uint8_t>& rgb);

// DescribeThumbnail of the image's thumbnail (ImageThumbnail, camera/camera.h).
Result<Eigen::VectorXf> DescribeImage(const ImageDescriptorModel& model, std::string_view encoded);

}  // namespace cairn
