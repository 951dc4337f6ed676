#include "geometry/kdtree.h"

#include <nanoflann.hpp>

#include <cmath>
#include <limits>

namespace cairn {

struct KdTree3::Impl {
  struct Adaptor {
    // The buffer, not the vector object: a moved-from vector hands its buffer
    // over unchanged, so owners (e.g. GicpCloud) may be moved.
    const Eigen::Vector3f* pts;
    size_t n;
    size_t kdtree_get_point_count() const { return n; }
    float kdtree_get_pt(size_t i, size_t d) const { return pts[i][static_cast<Eigen::Index>(d)]; }
    template <class B>
    bool kdtree_get_bbox(B&) const {
      return false;
    }
  };
  using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, Adaptor>, Adaptor, 3, uint32_t>;
  Adaptor adaptor;
  Tree tree;
  explicit Impl(const std::vector<Eigen::Vector3f>& p)
      : adaptor{p.data(), p.size()}, tree(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(12)) {}
};

KdTree3::KdTree3(const std::vector<Eigen::Vector3f>& points) : impl_(std::make_unique<Impl>(points)) {}
KdTree3::~KdTree3() = default;
KdTree3::KdTree3(KdTree3&&) noexcept = default;

size_t KdTree3::Knn(const Eigen::Vector3f& q, size_t k, uint32_t* idx, float* d2) const {
  if (impl_->adaptor.n == 0) return 0;
  return impl_->tree.knnSearch(q.data(), k, idx, d2);
}

namespace {

// nanoflann result set for one neighbour that starts at a distance bound.
struct NearestBelow {
  float worst;
  uint32_t index = 0;
  bool found = false;
  float worstDist() const { return worst; }
  bool full() const { return found; }
  bool addPoint(float d, uint32_t i) {
    if (d < worst) worst = d, index = i, found = true;
    return true;
  }
};

// nanoflann result set that ends the search at the first point below the bound.
struct AnyBelow {
  float worst;
  bool found = false;
  float worstDist() const { return worst; }
  bool full() const { return found; }
  bool addPoint(float d, uint32_t) {
    if (d < worst) found = true;
    return !found;
  }
};

}  // namespace

bool KdTree3::AnyWithin(const Eigen::Vector3f& q, float max_d2) const {
  if (impl_->adaptor.n == 0) return false;
  AnyBelow r{std::nextafter(max_d2, std::numeric_limits<float>::infinity())};
  impl_->tree.findNeighbors(r, q.data(), nanoflann::SearchParams());
  return r.found;
}

bool KdTree3::NearestWithin(const Eigen::Vector3f& q, float max_d2, uint32_t* index, float* d2) const {
  if (impl_->adaptor.n == 0) return false;
  // Knn(q, 1) then d2 <= max_d2: the bound just above max_d2 keeps ties at it.
  NearestBelow r{std::nextafter(max_d2, std::numeric_limits<float>::infinity())};
  impl_->tree.findNeighbors(r, q.data(), nanoflann::SearchParams());
  if (!r.found) return false;
  *index = r.index, *d2 = r.worst;
  return true;
}

size_t KdTree3::Radius(const Eigen::Vector3f& q, float radius_m, std::vector<std::pair<uint32_t, float>>* out) const {
  out->clear();
  if (impl_->adaptor.n == 0) return 0;
  nanoflann::SearchParams params;
  params.sorted = false;
  return impl_->tree.radiusSearch(q.data(), radius_m * radius_m, *out, params);
}

}  // namespace cairn
