#include "camera/image_descriptor.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <set>
#include <tuple>

#include "camera/camera.h"
#include "common/crc32.h"
#include "learned/gemm.h"
#include "learned/safetensors.h"

namespace cairn {

namespace {

// An integer metadata value; absent: the fallback. Errors name the key.
Result<int> MetaInt(const std::map<std::string, std::string>& meta, const std::string& key, int fallback) {
  auto it = meta.find(key);
  if (it == meta.end()) return fallback;
  int v = 0;
  const char* end = it->second.data() + it->second.size();
  auto [p, ec] = std::from_chars(it->second.data(), end, v);
  if (ec != std::errc() || p != end) return Error{"metadata " + key + ": '" + it->second + "' is not an integer"};
  return v;
}

bool AllFinite(const std::vector<float>& v) {
  return std::all_of(v.begin(), v.end(), [](float x) { return std::isfinite(x); });
}

// [channels, rows, cols] row-major feature maps.
struct Maps {
  int c = 0, h = 0, w = 0;
  Eigen::MatrixXf x;  // [c, h * w]
};

// 3x3, stride 2, padding 1, then ReLU: im2col and one product.
Maps ConvStride2Relu(const Maps& in, const ImageDescriptorModel::Conv& conv) {
  const int ho = (in.h - 1) / 2 + 1, wo = (in.w - 1) / 2 + 1;
  Eigen::MatrixXf cols = Eigen::MatrixXf::Zero(static_cast<Eigen::Index>(in.c) * 9, static_cast<Eigen::Index>(ho) * wo);
  for (int c = 0; c < in.c; ++c)
    for (int ky = 0; ky < 3; ++ky)
      for (int kx = 0; kx < 3; ++kx) {
        const Eigen::Index row = (static_cast<Eigen::Index>(c) * 3 + ky) * 3 + kx;
        for (int y = 0; y < ho; ++y) {
          const int sy = 2 * y + ky - 1;
          if (sy < 0 || sy >= in.h) continue;
          for (int x = 0; x < wo; ++x) {
            const int sx = 2 * x + kx - 1;
            if (sx < 0 || sx >= in.w) continue;
            cols(row, static_cast<Eigen::Index>(y) * wo + x) = in.x(c, static_cast<Eigen::Index>(sy) * in.w + sx);
          }
        }
      }
  Maps out;
  out.c = static_cast<int>(conv.w.rows());
  out.h = ho;
  out.w = wo;
  out.x.resize(conv.w.rows(), cols.cols());
  if (nn::GemmAvx2Available()) {
    nn::GemmAvx2(static_cast<int>(conv.w.rows()), static_cast<int>(cols.cols()), static_cast<int>(conv.w.cols()),
                 conv.w.data(), static_cast<int>(conv.w.rows()), cols.data(), static_cast<int>(cols.rows()),
                 out.x.data(), static_cast<int>(out.x.rows()), nn::Epilogue{conv.b.data(), /*relu=*/true});
    return out;
  }
  out.x.noalias() = conv.w * cols;
  out.x.colwise() += conv.b;
  out.x = out.x.cwiseMax(0.f);
  return out;
}

// PyTorch's adaptive average pool: bin i covers [floor(i n / k), ceil((i + 1) n / k)).
Eigen::VectorXf AdaptivePool(const Maps& m, int rows, int cols) {
  Eigen::VectorXf out(static_cast<Eigen::Index>(m.c) * rows * cols);
  for (int c = 0; c < m.c; ++c)
    for (int i = 0; i < rows; ++i) {
      const int y0 = i * m.h / rows, y1 = ((i + 1) * m.h + rows - 1) / rows;
      for (int j = 0; j < cols; ++j) {
        const int x0 = j * m.w / cols, x1 = ((j + 1) * m.w + cols - 1) / cols;
        float s = 0;
        for (int y = y0; y < y1; ++y)
          for (int x = x0; x < x1; ++x) s += m.x(c, static_cast<Eigen::Index>(y) * m.w + x);
        out((static_cast<Eigen::Index>(c) * rows + i) * cols + j) = s / static_cast<float>((y1 - y0) * (x1 - x0));
      }
    }
  return out;
}

}  // namespace

Result<ImageDescriptorModel> LoadImageDescriptorModel(const std::string& path) {
  auto st = ReadSafeTensors(path);
  if (!st) return Error{"image descriptor " + path + ": " + st.error()};
  auto fail = [&](const std::string& what) { return Error{"image descriptor " + path + ": " + what}; };
  auto fmt = st->metadata.find("format");
  if (fmt == st->metadata.end() || fmt->second != "cairn-image-1")
    return fail("not a cairn-image-1 file (train one with scripts/train-image.sh)");
  ImageDescriptorModel m;
  int convs = 4, networks = 1;
  for (auto [key, out, fallback] : {std::tuple{"width", &m.width, 128}, std::tuple{"height", &m.height, 96},
                                    std::tuple{"pool_rows", &m.pool_rows, 2}, std::tuple{"pool_cols", &m.pool_cols, 3},
                                    std::tuple{"convs", &convs, 4}, std::tuple{"networks", &networks, 1}}) {
    auto v = MetaInt(st->metadata, key, fallback);
    if (!v) return fail(v.error());
    *out = *v;
  }
  if (m.width < 8 || m.width > 1024 || m.height < 8 || m.height > 1024)
    return fail("width and height must be 8..1024 pixels");
  if (m.pool_rows < 1 || m.pool_rows > 16 || m.pool_cols < 1 || m.pool_cols > 16) return fail("pool_rows and pool_cols must be 1..16");
  if (convs < 1 || convs > 8) return fail("convs must be 1..8");
  if (networks < 1 || networks > 8) return fail("networks must be 1..8");
  std::vector<float> all;
  std::set<std::string> used;  // every tensor the networks read
  auto find = [&](const std::string& name) {
    used.insert(name);
    return st->Find(name);
  };
  for (int k = 0; k < networks; ++k) {
    const std::string prefix = networks > 1 ? "n" + std::to_string(k) + "." : "";
    ImageDescriptorModel::Network net;
    int channels = 3, h = m.height, w = m.width;
    for (int i = 0; i < convs; ++i) {
      const std::string name = prefix + "conv" + std::to_string(i);
      const TensorInfo* wt = find(name + ".weight");
      const TensorInfo* bt = find(name + ".bias");
      if (!wt || !bt) return fail(name + ".weight and " + name + ".bias are needed");
      if (wt->shape.size() != 4 || wt->shape[1] != channels || wt->shape[2] != 3 || wt->shape[3] != 3 ||
          wt->shape[0] < 1 || wt->shape[0] > 1024 || bt->shape != std::vector<int64_t>{wt->shape[0]})
        return fail(name + ": weight " + ShapeString(wt->shape) + " and bias " + ShapeString(bt->shape) +
                    " do not make a 3x3 convolution of " + std::to_string(channels) + " channels");
      auto wv = st->Floats(name + ".weight");
      auto bv = st->Floats(name + ".bias");
      if (!wv) return fail(wv.error());
      if (!bv) return fail(bv.error());
      if (!AllFinite(*wv) || !AllFinite(*bv)) return fail(name + ": weights must be finite");
      ImageDescriptorModel::Conv c;
      c.w = Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
          wv->data(), wt->shape[0], channels * 9);
      c.b = Eigen::Map<const Eigen::VectorXf>(bv->data(), wt->shape[0]);
      all.insert(all.end(), wv->begin(), wv->end());
      all.insert(all.end(), bv->begin(), bv->end());
      channels = static_cast<int>(wt->shape[0]);
      h = (h - 1) / 2 + 1;
      w = (w - 1) / 2 + 1;
      net.convs.push_back(std::move(c));
    }
    if (h < m.pool_rows || w < m.pool_cols) return fail("the last feature map is smaller than the pooling grid");
    const TensorInfo* fw = find(prefix + "fc.weight");
    const TensorInfo* fb = find(prefix + "fc.bias");
    const int64_t in = static_cast<int64_t>(channels) * m.pool_rows * m.pool_cols;
    if (!fw || !fb || fw->shape.size() != 2 || fw->shape[1] != in || fw->shape[0] < 1 || fw->shape[0] > 4096 ||
        fb->shape != std::vector<int64_t>{fw->shape[0]})
      return fail(prefix + "fc.weight must be [out, " + std::to_string(in) + "] and " + prefix + "fc.bias [out]");
    auto fwv = st->Floats(prefix + "fc.weight");
    auto fbv = st->Floats(prefix + "fc.bias");
    if (!fwv) return fail(fwv.error());
    if (!fbv) return fail(fbv.error());
    if (!AllFinite(*fwv) || !AllFinite(*fbv)) return fail(prefix + "fc: weights must be finite");
    net.fc_w = Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
        fwv->data(), fw->shape[0], in);
    net.fc_b = Eigen::Map<const Eigen::VectorXf>(fbv->data(), fw->shape[0]);
    all.insert(all.end(), fwv->begin(), fwv->end());
    all.insert(all.end(), fbv->begin(), fbv->end());
    m.networks.push_back(std::move(net));
  }
  // Any other tensor means a file of another layout (or a network count
  // that does not match its tensors).
  for (const auto& [name, info] : st->tensors)
    if (!used.count(name))
      return fail("tensor '" + name + "' is not read by the file's " + std::to_string(networks) +
                  (networks > 1 ? " networks (an ensemble names them n0. to n" + std::to_string(networks - 1) + ".)"
                                : " network (metadata networks says how many it holds)"));
  if (auto t = st->metadata.find("trained_on"); t != st->metadata.end()) m.trained_on = t->second;
  // The thumbnail and pooling shape the descriptor as much as the weights do.
  for (int v : {m.width, m.height, m.pool_rows, m.pool_cols, convs}) all.push_back(static_cast<float>(v));
  if (networks > 1) all.push_back(static_cast<float>(networks));  // one network keeps its fingerprint
  m.fingerprint = Crc32(std::string_view(reinterpret_cast<const char*>(all.data()), all.size() * sizeof(float)));
  return m;
}

bool CanDescribe(const ImageDescriptorModel& model, int width, int height) {
  return width >= model.width && height >= model.height;
}

Result<Eigen::VectorXf> DescribeThumbnail(const ImageDescriptorModel& model, const std::vector<uint8_t>& rgb) {
  const Eigen::Index n = static_cast<Eigen::Index>(model.width) * model.height;
  if (rgb.size() != static_cast<size_t>(n) * 3)
    return Error{"thumbnail: " + std::to_string(rgb.size()) + " bytes, the model reads " + std::to_string(model.width) +
                 "x" + std::to_string(model.height) + " RGB (" + std::to_string(n * 3) + ")"};
  Maps x;
  x.c = 3;
  x.h = model.height;
  x.w = model.width;
  x.x.resize(3, n);
  for (Eigen::Index i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) x.x(c, i) = rgb[static_cast<size_t>(i) * 3 + c];
  // Per channel: minus the mean, over the sample standard deviation + 1.
  for (int c = 0; c < 3; ++c) {
    const double mean = x.x.row(c).cast<double>().mean();
    const double var = (x.x.row(c).cast<double>().array() - mean).square().sum() / std::max<Eigen::Index>(1, n - 1);
    x.x.row(c) = ((x.x.row(c).array() - static_cast<float>(mean)) / static_cast<float>(std::sqrt(var) + 1.0)).matrix();
  }
  Eigen::VectorXf d(model.dim());
  Eigen::Index at = 0;
  const float share = 1.f / std::sqrt(static_cast<float>(std::max<size_t>(1, model.networks.size())));
  for (const auto& net : model.networks) {
    Maps y = x;
    for (const auto& conv : net.convs) y = ConvStride2Relu(y, conv);
    Eigen::VectorXf part = net.fc_w * AdaptivePool(y, model.pool_rows, model.pool_cols) + net.fc_b;
    const float norm = part.norm();
    if (norm > 0) part /= norm;
    if (model.networks.size() > 1) part *= share;
    d.segment(at, part.size()) = part;
    at += part.size();
  }
  return Result<Eigen::VectorXf>(std::move(d));
}

Result<Eigen::VectorXf> DescribeImage(const ImageDescriptorModel& model, std::string_view encoded) {
  auto thumb = ImageThumbnail(encoded, model.width, model.height);
  if (!thumb) return Error{thumb.error()};
  return DescribeThumbnail(model, *thumb);
}

}  // namespace cairn
