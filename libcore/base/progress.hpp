// A thread-safe terminal progress bar with rate and ETA, for long stages (ingest, track, train).
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>

namespace histpol {

class ProgressBar {
 public:
  // `total` may be 0 when unknown; `unit` names what is counted ("frames", "steps").
  // Draws to stderr when `enabled`; redraws are throttled to 10 Hz.
  ProgressBar(std::string label, int64_t total, std::string unit, bool enabled);
  ~ProgressBar();

  void add(int64_t n = 1);                 // safe from any thread
  void set_total(int64_t total);
  void set_status(const std::string& text);  // short text after the bar, e.g. "loss 0.12"
  void finish();                            // draws the final line once

  int64_t done() const { return done_.load(); }
  double elapsed_s() const;

  // Renders the line a draw would print; exposed for tests.
  std::string render() const;

 private:
  void draw(bool final_line);

  std::string label_;
  std::string unit_;
  std::atomic<int64_t> total_;
  std::atomic<int64_t> done_{0};
  bool enabled_;
  bool finished_ = false;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_draw_;
  mutable std::mutex mutex_;
  std::string status_;
};

// "1:02:03", "4:05" or "--:--" for unknown.
std::string format_duration(double seconds);

}  // namespace histpol
