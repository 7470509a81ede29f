#pragma once
// Training progress on stderr and SIGINT handling for the `pgnn` tool.
//  - On a terminal the progress line is redrawn in place ('\r', erase to end of line); otherwise
//    (a log file, a pipe) a plain line is printed at the first evaluation and then at most every
//    `every_s` seconds, plus the last one. --quiet silences it.
//  - InterruptGuard installs a SIGINT handler that only sets a lock-free atomic flag
//    (async-signal-safe); training polls it every iteration (TrainOptions::stop_flag). The handler is
//    one-shot (SA_RESETHAND): a second Ctrl-C kills the process as usual.
#include <pgnn/train/trainer.hpp>

#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <string>

#if !defined(_WIN32)
#include <unistd.h>
#endif

namespace pgnn::cli {

namespace detail {
inline std::atomic<bool> g_interrupted{false};
static_assert(std::atomic<bool>::is_always_lock_free, "the SIGINT flag must be lock-free");
extern "C" inline void on_sigint(int) { g_interrupted.store(true, std::memory_order_relaxed); }
}  // namespace detail

inline bool interrupted() { return detail::g_interrupted.load(std::memory_order_relaxed); }
inline const std::atomic<bool>* interrupt_flag() { return &detail::g_interrupted; }

class InterruptGuard {
public:
  InterruptGuard() {
#if !defined(_WIN32)
    struct sigaction sa {};
    sa.sa_handler = detail::on_sigint;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = SA_RESETHAND;
    installed_ = ::sigaction(SIGINT, &sa, &old_) == 0;
#else
    std::signal(SIGINT, detail::on_sigint);
#endif
  }
  ~InterruptGuard() {
#if !defined(_WIN32)
    if (installed_) ::sigaction(SIGINT, &old_, nullptr);
#endif
  }
  InterruptGuard(const InterruptGuard&) = delete;
  InterruptGuard& operator=(const InterruptGuard&) = delete;

private:
#if !defined(_WIN32)
  struct sigaction old_ {};
  bool installed_ = false;
#endif
};

inline std::string format_duration(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  char buf[32];
  const long t = static_cast<long>(s + 0.5);
  if (s < 60) std::snprintf(buf, sizeof buf, "%.1fs", s);
  else if (t < 3600) std::snprintf(buf, sizeof buf, "%ldm%02lds", t / 60, t % 60);
  else std::snprintf(buf, sizeof buf, "%ldh%02ldm", t / 3600, (t / 60) % 60);
  return buf;
}

class Progress {
public:
  Progress(bool quiet, double every_s) : quiet_(quiet), every_s_(every_s) {
#if !defined(_WIN32)
    tty_ = ::isatty(STDERR_FILENO) == 1;
#endif
  }

  void update(const ProgressInfo& p) {
    if (quiet_) return;
    last_ = line(p);
    have_last_ = true;
    if (tty_) {
      std::fprintf(stderr, "\r%s\033[K", last_.c_str());
      std::fflush(stderr);
      drawn_ = true;
    } else if (!printed_any_ || p.elapsed_s - last_print_ >= every_s_) {
      std::fprintf(stderr, "%s\n", last_.c_str());
      std::fflush(stderr);
      printed_any_ = true;
      last_print_ = p.elapsed_s;
      last_printed_ = last_;
    }
  }

  // Ends the progress display: a newline after the in-place line, or the final plain line.
  void finish() {
    if (quiet_) return;
    if (tty_ && drawn_) std::fputc('\n', stderr);
    else if (!tty_ && have_last_ && last_ != last_printed_) std::fprintf(stderr, "%s\n", last_.c_str());
    std::fflush(stderr);
    drawn_ = false;
  }

  static std::string line(const ProgressInfo& p) {
    const double rate = p.iteration > 0 ? p.elapsed_s / double(p.iteration) : 0.0;
    const double eta = rate * double(p.max_iterations - p.iteration);
    char buf[256];
    std::snprintf(buf, sizeof buf, "iter %ld/%ld  train %.4e  val %.4e  best %.4e%s  elapsed %s  ETA <= %s", p.iteration,
                  p.max_iterations, p.train_loss, p.val_loss, p.best_val, p.improved ? "*" : " ",
                  format_duration(p.elapsed_s).c_str(), format_duration(eta).c_str());
    return buf;
  }

private:
  bool quiet_;
  double every_s_;
  bool tty_ = false, drawn_ = false, printed_any_ = false, have_last_ = false;
  double last_print_ = 0;
  std::string last_, last_printed_;
};

}  // namespace pgnn::cli
