#pragma once
// Approximate nearest-neighbour index over fixed-size descriptors (HNSW via
// hnswlib, L2), with a stable mapping to submap ids, incremental insert and
// delete, persistence, and exact search as the reference for ANN recall
// (or the only search, HnswConfig::graph false).
#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "common/result.h"

namespace cairn {

struct HnswConfig {
  int m = 16;  // graph degree
  int ef_construction = 200;
  int ef_search = 128;  // raised to k when k is larger
  uint64_t seed = 100;  // level generator: a fixed seed keeps builds reproducible
  // false: no graph, every search exact. For small sets searched often
  // within a spatial prior (keyframe descriptors), where building the graph
  // at every map load costs more than it saves.
  bool graph = true;
};

struct Neighbor {
  uint32_t label = 0;    // index slot; id via DescriptorIndex::id(label)
  float distance = 0.f;  // squared L2
};

class DescriptorIndex {
 public:
  DescriptorIndex(int dim, const HnswConfig& config = {});
  ~DescriptorIndex();
  DescriptorIndex(DescriptorIndex&&) noexcept;
  DescriptorIndex& operator=(DescriptorIndex&&) noexcept;

  // Inserts, or replaces the vector of an existing id.
  Status Add(const std::string& id, const Eigen::VectorXf& descriptor);
  Status Remove(const std::string& id);
  // Beam width of ANN search (raised to k for larger k).
  void SetEfSearch(size_t ef);

  std::vector<Neighbor> Search(const Eigen::VectorXf& query, size_t k) const;
  std::vector<Neighbor> SearchExact(const Eigen::VectorXf& query, size_t k) const;
  // Exact search restricted to `labels` (spatial prior: the candidates near
  // an approximate position).
  std::vector<Neighbor> SearchAmong(const Eigen::VectorXf& query, size_t k, const std::vector<uint32_t>& labels) const;

  const std::string& id(uint32_t label) const;
  // Label of an id, or -1.
  int64_t label(const std::string& id) const;
  size_t size() const;  // live entries
  int dim() const;
  size_t MemoryBytes() const;

  // Two files: `path` (ids + vectors) and `path`.hnsw (the graph).
  Status Save(const std::string& path) const;
  static Result<DescriptorIndex> Load(const std::string& path, const HnswConfig& config = {});

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cairn
