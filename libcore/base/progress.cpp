// Progress bar drawing: one carriage-return line, `label [####....] done/total unit rate ETA`.
#include "libcore/base/progress.hpp"

#include <cmath>
#include <cstdio>

namespace histpol {

std::string format_duration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "--:--";
  auto s = static_cast<int64_t>(seconds + 0.5);
  char buf[32];
  if (s >= 3600)
    std::snprintf(buf, sizeof buf, "%lld:%02lld:%02lld", static_cast<long long>(s / 3600),
                  static_cast<long long>(s / 60 % 60), static_cast<long long>(s % 60));
  else
    std::snprintf(buf, sizeof buf, "%lld:%02lld", static_cast<long long>(s / 60),
                  static_cast<long long>(s % 60));
  return buf;
}

ProgressBar::ProgressBar(std::string label, int64_t total, std::string unit, bool enabled)
    : label_(std::move(label)),
      unit_(std::move(unit)),
      total_(total),
      enabled_(enabled),
      start_(std::chrono::steady_clock::now()),
      last_draw_(start_) {}

ProgressBar::~ProgressBar() { finish(); }

double ProgressBar::elapsed_s() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

void ProgressBar::add(int64_t n) {
  done_ += n;
  if (!enabled_) return;
  auto now = std::chrono::steady_clock::now();
  std::unique_lock lock(mutex_, std::try_to_lock);
  if (!lock.owns_lock() || now - last_draw_ < std::chrono::milliseconds(100)) return;
  last_draw_ = now;
  draw(false);
}

void ProgressBar::set_total(int64_t total) { total_ = total; }

void ProgressBar::set_status(const std::string& text) {
  std::lock_guard lock(mutex_);
  status_ = text;
}

std::string ProgressBar::render() const {
  const int64_t done = done_.load(), total = total_.load();
  const double elapsed = elapsed_s();
  const double rate = elapsed > 0 ? static_cast<double>(done) / elapsed : 0.0;
  char buf[256];
  std::string line = label_ + " ";
  if (total > 0) {
    constexpr int kWidth = 24;
    const double fraction = std::min(1.0, static_cast<double>(done) / static_cast<double>(total));
    const int filled = static_cast<int>(fraction * kWidth);
    line += "[" + std::string(filled, '#') + std::string(kWidth - filled, '.') + "] ";
    const double eta = rate > 0 ? static_cast<double>(total - done) / rate : NAN;
    std::snprintf(buf, sizeof buf, "%lld/%lld %s  %.1f %s/s  ETA %s", static_cast<long long>(done),
                  static_cast<long long>(total), unit_.c_str(), rate, unit_.c_str(),
                  format_duration(eta).c_str());
  } else {
    std::snprintf(buf, sizeof buf, "%lld %s  %.1f %s/s  %s", static_cast<long long>(done),
                  unit_.c_str(), rate, unit_.c_str(), format_duration(elapsed).c_str());
  }
  line += buf;
  if (!status_.empty()) line += "  " + status_;
  return line;
}

void ProgressBar::draw(bool final_line) {
  std::fprintf(stderr, "\r\033[K%s%s", render().c_str(), final_line ? "\n" : "");
  std::fflush(stderr);
}

void ProgressBar::finish() {
  std::lock_guard lock(mutex_);
  if (finished_) return;
  finished_ = true;
  if (enabled_) draw(true);
}

}  // namespace histpol
