#include "index/descriptor_index.h"

#include <hnswlib/hnswlib.h>

#include <algorithm>
#include <cstring>
#include <fstream>
#include <mutex>
#include <shared_mutex>
#include <unordered_map>

#include "learned/gemm.h"

namespace cairn {

namespace {

// hnswlib's L2 space with its distance chosen at run time: AVX2 + FMA where
// the CPU has them (and the dimension is a multiple of 8), else hnswlib's own.
class L2SpaceRuntime : public hnswlib::SpaceInterface<float> {
 public:
  explicit L2SpaceRuntime(int dim) : l2_(static_cast<size_t>(dim)), dim_(static_cast<size_t>(dim)) {}
  size_t get_data_size() override { return l2_.get_data_size(); }
  hnswlib::DISTFUNC<float> get_dist_func() override {
    if (nn::GemmAvx2Available() && dim_ % 8 == 0 && dim_ > 0) return &nn::L2SqrAvx2;
    return l2_.get_dist_func();
  }
  void* get_dist_func_param() override { return &dim_; }

 private:
  hnswlib::L2Space l2_;
  size_t dim_;
};

}  // namespace

struct DescriptorIndex::Impl {
  int dim;
  HnswConfig config;
  L2SpaceRuntime space;
  std::unique_ptr<hnswlib::HierarchicalNSW<float>> hnsw;  // null: exact search only
  std::vector<std::string> ids;  // by label; empty string = deleted
  std::vector<float> vectors;    // by label, dim floats each
  std::unordered_map<std::string, uint32_t> labels;
  mutable std::shared_mutex mu;  // hnswlib search is safe concurrently; writes are not

  Impl(int d, const HnswConfig& c) : dim(d), config(c), space(d) {
    if (!c.graph) return;
    hnsw = std::make_unique<hnswlib::HierarchicalNSW<float>>(&space, 1024, c.m, c.ef_construction, c.seed);
    hnsw->setEf(c.ef_search);
  }
};

DescriptorIndex::DescriptorIndex(int dim, const HnswConfig& config) : impl_(std::make_unique<Impl>(dim, config)) {}
DescriptorIndex::~DescriptorIndex() = default;
DescriptorIndex::DescriptorIndex(DescriptorIndex&&) noexcept = default;
DescriptorIndex& DescriptorIndex::operator=(DescriptorIndex&&) noexcept = default;

Status DescriptorIndex::Add(const std::string& id, const Eigen::VectorXf& d) {
  if (id.empty()) return MakeError("DescriptorIndex::Add: id is empty");
  if (d.size() != impl_->dim)
    return MakeError("DescriptorIndex::Add: descriptor has " + std::to_string(d.size()) + " values, index expects " +
                     std::to_string(impl_->dim));
  if (!d.allFinite()) return MakeError("DescriptorIndex::Add: descriptor of '" + id + "' has NaN/Inf");
  std::unique_lock lock(impl_->mu);
  auto it = impl_->labels.find(id);
  uint32_t label;
  if (it != impl_->labels.end()) {
    label = it->second;
  } else {
    label = static_cast<uint32_t>(impl_->ids.size());
    impl_->ids.push_back(id);
    impl_->vectors.resize(impl_->vectors.size() + impl_->dim);
    impl_->labels.emplace(id, label);
    if (impl_->hnsw && impl_->ids.size() > impl_->hnsw->max_elements_)
      impl_->hnsw->resizeIndex(impl_->hnsw->max_elements_ * 2);
  }
  std::memcpy(impl_->vectors.data() + static_cast<size_t>(label) * impl_->dim, d.data(), sizeof(float) * impl_->dim);
  if (impl_->hnsw) impl_->hnsw->addPoint(d.data(), label);  // updates in place when the label exists
  return Status::Ok();
}

Status DescriptorIndex::Remove(const std::string& id) {
  std::unique_lock lock(impl_->mu);
  auto it = impl_->labels.find(id);
  if (it == impl_->labels.end()) return MakeError("DescriptorIndex::Remove: no id '" + id + "'");
  if (impl_->hnsw) impl_->hnsw->markDelete(it->second);
  impl_->ids[it->second].clear();
  impl_->labels.erase(it);
  return Status::Ok();
}

void DescriptorIndex::SetEfSearch(size_t ef) {
  std::unique_lock lock(impl_->mu);
  impl_->config.ef_search = static_cast<int>(ef);
  if (impl_->hnsw) impl_->hnsw->setEf(ef);
}

std::vector<Neighbor> DescriptorIndex::Search(const Eigen::VectorXf& q, size_t k) const {
  std::vector<Neighbor> out;
  if (q.size() != impl_->dim || k == 0) return out;
  if (!impl_->hnsw) return SearchExact(q, k);
  {
    // The beam must be at least k wide. hnswlib reads ef from the index, so
    // widen it (rarely) under the writer lock, never while searches run.
    std::shared_lock check(impl_->mu);
    if (impl_->hnsw->ef_ < k) {
      check.unlock();
      std::unique_lock w(impl_->mu);
      impl_->hnsw->setEf(std::max(impl_->hnsw->ef_, k));
    }
  }
  std::shared_lock lock(impl_->mu);
  if (impl_->labels.empty()) return out;
  auto pq = impl_->hnsw->searchKnn(q.data(), std::min(k, impl_->labels.size()));
  out.resize(pq.size());
  for (size_t i = pq.size(); i-- > 0;) {
    out[i] = {static_cast<uint32_t>(pq.top().second), pq.top().first};
    pq.pop();
  }
  return out;
}

std::vector<Neighbor> DescriptorIndex::SearchAmong(const Eigen::VectorXf& q, size_t k,
                                                   const std::vector<uint32_t>& labels) const {
  std::shared_lock lock(impl_->mu);
  std::vector<Neighbor> all;
  if (q.size() != impl_->dim) return all;
  all.reserve(labels.size());
  for (uint32_t l : labels) {
    if (l >= impl_->ids.size() || impl_->ids[l].empty()) continue;
    const Eigen::Map<const Eigen::VectorXf> v(impl_->vectors.data() + static_cast<size_t>(l) * impl_->dim, impl_->dim);
    all.push_back({l, (v - q).squaredNorm()});
  }
  const size_t n = std::min(k, all.size());
  std::partial_sort(all.begin(), all.begin() + n, all.end(), [](const Neighbor& a, const Neighbor& b) {
    return a.distance < b.distance || (a.distance == b.distance && a.label < b.label);
  });
  all.resize(n);
  return all;
}

std::vector<Neighbor> DescriptorIndex::SearchExact(const Eigen::VectorXf& q, size_t k) const {
  std::vector<uint32_t> labels;
  {
    std::shared_lock lock(impl_->mu);
    labels.reserve(impl_->labels.size());
    for (uint32_t l = 0; l < impl_->ids.size(); ++l)
      if (!impl_->ids[l].empty()) labels.push_back(l);
  }
  return SearchAmong(q, k, labels);
}

const std::string& DescriptorIndex::id(uint32_t label) const { return impl_->ids.at(label); }

int64_t DescriptorIndex::label(const std::string& id) const {
  std::shared_lock lock(impl_->mu);
  auto it = impl_->labels.find(id);
  return it == impl_->labels.end() ? int64_t{-1} : static_cast<int64_t>(it->second);
}

size_t DescriptorIndex::size() const {
  std::shared_lock lock(impl_->mu);
  return impl_->labels.size();
}

int DescriptorIndex::dim() const { return impl_->dim; }

size_t DescriptorIndex::MemoryBytes() const {
  std::shared_lock lock(impl_->mu);
  size_t names = 0;
  for (const auto& s : impl_->ids) names += s.size() + sizeof(std::string);
  const size_t own = impl_->vectors.size() * sizeof(float) + names * 2;
  if (!impl_->hnsw) return own;
  const auto& h = *impl_->hnsw;
  size_t links = 0;
  for (size_t i = 0; i < h.cur_element_count; ++i)
    if (h.element_levels_[i] > 0) links += h.size_links_per_element_ * h.element_levels_[i];
  return h.max_elements_ * h.size_data_per_element_ + links + own;
}

Status DescriptorIndex::Save(const std::string& path) const {
  std::shared_lock lock(impl_->mu);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) return MakeError(path + ": cannot create index file");
  const uint32_t magic = 0x31584449, dim = impl_->dim, n = static_cast<uint32_t>(impl_->ids.size());  // "IDX1"
  out.write(reinterpret_cast<const char*>(&magic), 4).write(reinterpret_cast<const char*>(&dim), 4);
  out.write(reinterpret_cast<const char*>(&n), 4);
  for (const auto& s : impl_->ids) {
    const uint32_t len = static_cast<uint32_t>(s.size());
    out.write(reinterpret_cast<const char*>(&len), 4).write(s.data(), len);
  }
  out.write(reinterpret_cast<const char*>(impl_->vectors.data()),
            static_cast<std::streamsize>(impl_->vectors.size() * sizeof(float)));
  out.close();
  if (!out) return MakeError(path + ": write failed");
  if (!impl_->hnsw) return Status::Ok();
  try {
    impl_->hnsw->saveIndex(path + ".hnsw");
  } catch (const std::exception& e) {
    return MakeError(path + ".hnsw: " + e.what());
  }
  return Status::Ok();
}

Result<DescriptorIndex> DescriptorIndex::Load(const std::string& path, const HnswConfig& config) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return MakeError(path + ": cannot open index file");
  uint32_t magic = 0, dim = 0, n = 0;
  in.read(reinterpret_cast<char*>(&magic), 4)
      .read(reinterpret_cast<char*>(&dim), 4)
      .read(reinterpret_cast<char*>(&n), 4);
  if (!in || magic != 0x31584449 || dim == 0 || dim > 65536) return MakeError(path + ": not a Cairn index file");
  DescriptorIndex index(static_cast<int>(dim), config);
  auto& impl = *index.impl_;
  impl.ids.resize(n);
  for (uint32_t i = 0; i < n; ++i) {
    uint32_t len = 0;
    in.read(reinterpret_cast<char*>(&len), 4);
    if (!in || len > 4096) return MakeError(path + ": corrupt id table at entry " + std::to_string(i));
    impl.ids[i].resize(len);
    in.read(impl.ids[i].data(), len);
    if (!impl.ids[i].empty()) impl.labels.emplace(impl.ids[i], i);
  }
  impl.vectors.resize(static_cast<size_t>(n) * dim);
  in.read(reinterpret_cast<char*>(impl.vectors.data()),
          static_cast<std::streamsize>(impl.vectors.size() * sizeof(float)));
  if (!in) return MakeError(path + ": truncated vectors");
  if (!config.graph) return index;
  try {
    impl.hnsw = std::make_unique<hnswlib::HierarchicalNSW<float>>(&impl.space, path + ".hnsw", false,
                                                                  std::max<size_t>(n, 1024));
  } catch (const std::exception& e) {
    return MakeError(path + ".hnsw: " + e.what() + "; rebuild the index from the store");
  }
  impl.hnsw->setEf(config.ef_search);
  if (impl.hnsw->cur_element_count != n) return MakeError(path + ".hnsw: element count does not match the id table");
  return index;
}

}  // namespace cairn
