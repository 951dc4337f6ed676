#pragma once
// fn(i) for every i in [0, n) on up to `threads` threads, this one among
// them; returns when every call has returned. threads <= 1 or n <= 1 runs
// inline. fn must not throw, and calls for different i must not share
// mutable state. For the few coarse jobs of one request (a batch of
// submaps), where starting threads costs nothing next to the work.
#include <algorithm>
#include <atomic>
#include <cstddef>
#include <thread>
#include <vector>

namespace cairn {

template <class Fn>
void ParallelFor(size_t n, int threads, Fn&& fn) {
  const size_t workers = std::min(n, static_cast<size_t>(std::max(threads, 1)));
  if (workers <= 1) {
    for (size_t i = 0; i < n; ++i) fn(i);
    return;
  }
  std::atomic<size_t> next{0};
  auto drain = [&] {
    for (size_t i = next.fetch_add(1); i < n; i = next.fetch_add(1)) fn(i);
  };
  std::vector<std::thread> helpers;
  helpers.reserve(workers - 1);
  for (size_t t = 1; t < workers; ++t) helpers.emplace_back(drain);
  drain();
  for (auto& h : helpers) h.join();
}

// `requested` threads, or one per hardware thread when it is 0.
inline int ThreadsOrCores(int requested) {
  return requested > 0 ? requested : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

}  // namespace cairn
