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
  struct Network {
    std::vector<Conv> convs;
    Eigen::MatrixXf fc_w;  // [out, channels * pool_rows * pool_cols]
    Eigen::VectorXf fc_b;
  };
  int width = 128, height = 96;  // the thumbnail every network reads
  int pool_rows = 2, pool_cols = 3;
  // One network, or an ensemble of the same recipe trained from other seeds:
  // the descriptor is theirs side by side, each unit length, over sqrt(n),
  // so its distances average their cosine similarities (a seed alone moves
  // Recall@1 by several points; docs/RESULTS.md, Camera queries).
  std::vector<Network> networks;
  std::string trained_on;
  uint32_t fingerprint = 0;  // CRC of the shapes and weights: descriptors made by others are stale
  int dim() const {
    int d = 0;
    for (const Network& n : networks) d += static_cast<int>(n.fc_b.size());
    return d;
  }
};

// safetensors, metadata format "cairn-image-1", width, height, pool_rows,
// pool_cols, convs, trained_on, networks (1 when absent); tensors
// conv<i>.weight [out, in, 3, 3], conv<i>.bias, fc.weight, fc.bias, each
// prefixed "n<k>." for network k when there are several. Shapes are checked
// against each other.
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
