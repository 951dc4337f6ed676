#include "index/inverted_index.h"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace cairn {

Status InvertedIndex::Add(const std::string& id, const SparseVector& v) {
  if (v.index.size() != v.value.size()) return Error{"sparse vector of '" + id + "': index and value sizes differ"};
  for (size_t i = 0; i < v.size(); ++i) {
    if (v.index[i] >= static_cast<uint32_t>(dim_))
      return Error{"sparse vector of '" + id + "': index " + std::to_string(v.index[i]) + " is past the index's " +
                   std::to_string(dim_) + " dimensions (another vocabulary?)"};
    if (i > 0 && v.index[i] <= v.index[i - 1])
      return Error{"sparse vector of '" + id + "': indices are not sorted and unique"};
    if (!std::isfinite(v.value[i])) return Error{"sparse vector of '" + id + "': a value is not finite"};
  }
  if (labels_.count(id)) return Error{"sparse vector of '" + id + "': the id is already in the index"};
  if (postings_.empty()) postings_.resize(static_cast<size_t>(dim_));
  const uint32_t label = static_cast<uint32_t>(ids_.size());
  ids_.push_back(id);
  labels_.emplace(id, label);
  for (size_t i = 0; i < v.size(); ++i) postings_[v.index[i]].push_back({label, v.value[i]});
  return Status::Ok();
}

int64_t InvertedIndex::label(const std::string& id) const {
  auto it = labels_.find(id);
  return it == labels_.end() ? -1 : static_cast<int64_t>(it->second);
}

std::vector<Neighbor> InvertedIndex::Rank(const SparseVector& q, size_t k, const std::vector<char>* allowed) const {
  std::vector<Neighbor> out;
  if (k == 0 || labels_.empty()) return out;
  std::vector<float> score(ids_.size(), 0.f);
  std::vector<char> seen(ids_.size(), 0);
  std::vector<uint32_t> touched;
  for (size_t i = 0; i < q.size(); ++i) {
    if (q.index[i] >= postings_.size()) continue;
    for (const Posting& p : postings_[q.index[i]]) {
      if (allowed && !(*allowed)[p.label]) continue;
      if (!seen[p.label]) seen[p.label] = 1, touched.push_back(p.label);
      score[p.label] += q.value[i] * p.value;
    }
  }
  // Vectors sharing no index with the query are at distance 2; they come
  // after the others, as a dense exact search would rank them.
  for (uint32_t l = 0; l < ids_.size() && touched.size() < k; ++l)
    if (!seen[l] && (!allowed || (*allowed)[l])) seen[l] = 1, touched.push_back(l);
  auto nearer = [&](uint32_t a, uint32_t b) { return score[a] != score[b] ? score[a] > score[b] : a < b; };
  const size_t n = std::min(k, touched.size());
  std::partial_sort(touched.begin(), touched.begin() + static_cast<std::ptrdiff_t>(n), touched.end(), nearer);
  out.reserve(n);
  for (size_t i = 0; i < n; ++i) out.push_back({touched[i], std::max(0.f, 2.f - 2.f * score[touched[i]])});
  return out;
}

std::vector<Neighbor> InvertedIndex::Search(const SparseVector& q, size_t k) const { return Rank(q, k, nullptr); }

std::vector<Neighbor> InvertedIndex::SearchAmong(const SparseVector& q, size_t k,
                                                 const std::vector<uint32_t>& labels) const {
  std::vector<char> allowed(ids_.size(), 0);
  for (uint32_t l : labels)
    if (l < allowed.size()) allowed[l] = 1;
  return Rank(q, k, &allowed);
}

namespace {

template <class T>
void Put(std::string* out, T v) {
  out->append(reinterpret_cast<const char*>(&v), sizeof(T));
}
template <class T>
bool Get(std::string_view* in, T* v) {
  if (in->size() < sizeof(T)) return false;
  std::memcpy(v, in->data(), sizeof(T));
  in->remove_prefix(sizeof(T));
  return true;
}

}  // namespace

Result<std::string> SerializeSparseVectors(const std::vector<SparseVector>& vectors, uint32_t fingerprint) {
  std::string out("SPV1", 4);
  Put<uint32_t>(&out, fingerprint);
  Put<uint32_t>(&out, static_cast<uint32_t>(vectors.size()));
  for (const SparseVector& v : vectors) {
    Put<uint32_t>(&out, static_cast<uint32_t>(v.size()));
    for (size_t i = 0; i < v.size(); ++i) {
      if (v.index[i] >= kMaxSparseDim)
        return MakeError("sparse vector blob: index " + std::to_string(v.index[i]) + " does not fit 16 bits");
      Put<uint16_t>(&out, static_cast<uint16_t>(v.index[i]));
      Put<uint16_t>(&out, static_cast<uint16_t>(std::lround(std::clamp(v.value[i], 0.f, 1.f) * 65535.f)));
    }
  }
  return out;
}

Result<SparseVectors> DeserializeSparseVectors(std::string_view in) {
  if (in.size() < 12 || in.substr(0, 4) != "SPV1") return MakeError("sparse vector blob: bad magic or too short");
  in.remove_prefix(4);
  SparseVectors out;
  uint32_t count = 0;
  Get(&in, &out.fingerprint);
  Get(&in, &count);
  if (count > in.size() / 4) return MakeError("sparse vector blob: more vectors than bytes");
  out.vectors.resize(count);
  for (SparseVector& v : out.vectors) {
    uint32_t n = 0;
    if (!Get(&in, &n) || n > in.size() / 4) return MakeError("sparse vector blob: truncated");
    v.index.resize(n);
    v.value.resize(n);
    float norm2 = 0.f;
    for (uint32_t i = 0; i < n; ++i) {
      uint16_t w = 0, q = 0;
      if (!Get(&in, &w) || !Get(&in, &q)) return MakeError("sparse vector blob: truncated");
      if (i > 0 && w <= v.index[i - 1]) return MakeError("sparse vector blob: indices not sorted");
      v.index[i] = w;
      v.value[i] = q / 65535.f;
      norm2 += v.value[i] * v.value[i];
    }
    if (norm2 > 0.f) {  // unit again after quantization
      const float s = 1.f / std::sqrt(norm2);
      for (float& x : v.value) x *= s;
    }
  }
  if (!in.empty()) return MakeError("sparse vector blob: trailing bytes");
  return out;
}

}  // namespace cairn
