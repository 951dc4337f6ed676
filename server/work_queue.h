#pragma once
// A fixed pool of worker threads with a bounded queue. Heavy work (Draco
// decoding, descriptors, queries, index rebuilds) runs here rather than on
// gRPC's callback threads, which must not block; TrySubmit refuses work past
// the bound so a burst of calls gets RESOURCE_EXHAUSTED instead of growing
// memory without limit.
#include <condition_variable>
#include <cstddef>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace cairn::server {

class WorkQueue {
 public:
  WorkQueue(int threads, size_t max_queued);
  ~WorkQueue();  // runs the queued jobs, then joins
  WorkQueue(const WorkQueue&) = delete;
  WorkQueue& operator=(const WorkQueue&) = delete;

  // False when the queue is full or shut down; the job is then not run.
  bool TrySubmit(std::function<void()> job);
  // Stops accepting, finishes what is queued, joins the threads.
  void Shutdown();
  size_t queued();  // jobs waiting for a worker (the metrics' queue depth)

 private:
  void Run();

  const size_t max_queued_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<std::function<void()>> jobs_;
  bool stopping_ = false;
  std::vector<std::thread> threads_;
};

}  // namespace cairn::server
