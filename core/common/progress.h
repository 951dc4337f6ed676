#pragma once
// A terminal progress line for long-running tools: count, rate and ETA on
// stderr, redrawn at most a few times a second.
#include <chrono>
#include <cstdio>
#include <string>

namespace cairn {

class Progress {
 public:
  Progress(std::string label, size_t total) : label_(std::move(label)), total_(total), start_(Clock::now()) {}
  void Update(size_t done) {
    const auto now = Clock::now();
    if (done < total_ && now - last_ < std::chrono::milliseconds(250)) return;
    last_ = now;
    const double s = std::chrono::duration<double>(now - start_).count();
    const double rate = s > 0 ? done / s : 0;
    const double eta = rate > 0 && total_ > done ? (total_ - done) / rate : 0;
    std::fprintf(stderr, "\r%s %zu/%zu (%3.0f%%) %.1f/s ETA %d:%02d   ", label_.c_str(), done, total_,
                 total_ ? 100.0 * done / total_ : 100.0, rate, static_cast<int>(eta) / 60, static_cast<int>(eta) % 60);
    if (done >= total_) std::fprintf(stderr, "\n");
  }

 private:
  using Clock = std::chrono::steady_clock;
  std::string label_;
  size_t total_;
  Clock::time_point start_, last_{};
};

}  // namespace cairn
