#pragma once
// An inverted file over sparse unit vectors (TF-IDF bags of visual words):
// exact cosine search whose cost is the length of the query's posting
// lists, not the vocabulary size. A dense index would store every bag at
// the vocabulary's width (64 kB a bag at 16,384 words).
#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

#include "common/result.h"
#include "index/descriptor_index.h"
#include "index/sparse_vector.h"

namespace cairn {

class InvertedIndex {
 public:
  explicit InvertedIndex(int dim = 0) : dim_(dim) {}

  // Indices must be below dim() and sorted; an id is added once (a map's
  // bags never change: a submap is immutable).
  Status Add(const std::string& id, const SparseVector& v);
  // Nearest first by distance 2 - 2 cos (the squared L2 distance of unit
  // vectors, as DescriptorIndex reports); ties by insertion order.
  std::vector<Neighbor> Search(const SparseVector& query, size_t k) const;
  // Restricted to `labels` (a spatial prior).
  std::vector<Neighbor> SearchAmong(const SparseVector& query, size_t k, const std::vector<uint32_t>& labels) const;

  const std::string& id(uint32_t label) const { return ids_[label]; }
  int64_t label(const std::string& id) const;  // -1 when absent
  size_t size() const { return labels_.size(); }
  int dim() const { return dim_; }

 private:
  struct Posting {
    uint32_t label;
    float value;
  };
  std::vector<Neighbor> Rank(const SparseVector& query, size_t k, const std::vector<char>* allowed) const;

  int dim_;
  std::vector<std::vector<Posting>> postings_;  // per index
  std::vector<std::string> ids_;                // per label
  std::unordered_map<std::string, uint32_t> labels_;
};

// Blob of one or more sparse vectors with the fingerprint of what made them
// (the vocabulary): magic "SPV1", u32 fingerprint, u32 count, then per
// vector u32 n and n x (u16 index, u16 value x 65535). Indices from
// kMaxSparseDim on are refused. Values are quantized to 1.5e-5, far below what ranks bags.
Result<std::string> SerializeSparseVectors(const std::vector<SparseVector>& vectors, uint32_t fingerprint);
struct SparseVectors {
  uint32_t fingerprint = 0;
  std::vector<SparseVector> vectors;
};
Result<SparseVectors> DeserializeSparseVectors(std::string_view blob);

}  // namespace cairn
