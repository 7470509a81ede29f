#pragma once
// Lock-free hand-over of parameter sets from one non-real-time writer to one real-time reader.
// Three slots: the reader owns `front`, the writer owns `back`, and `middle` holds the latest
// published slot plus a "fresh" bit. Neither side ever waits, locks or allocates.
#include <atomic>

namespace pgnn {

template <class T>
class TripleBuffer {
public:
  TripleBuffer() = default;
  explicit TripleBuffer(const T& init) : slots_{init, init, init} {}

  // Reader (real-time thread): the newest published value.
  T& read() noexcept {
    if (middle_.load(std::memory_order_relaxed) & kFresh) front_ = middle_.exchange(front_, std::memory_order_acq_rel) & kIndex;
    return slots_[front_];
  }
  const T& current() const noexcept { return slots_[front_]; }
  T& front_mut() noexcept { return slots_[front_]; }

  // Writer (one non-real-time thread): fill back(), then publish().
  T& back() noexcept { return slots_[back_]; }
  void publish() noexcept { back_ = middle_.exchange(back_ | kFresh, std::memory_order_acq_rel) & kIndex; }

private:
  static constexpr int kIndex = 3, kFresh = 4;
  T slots_[3];
  int front_ = 0, back_ = 1;
  std::atomic<int> middle_{2};
};

}  // namespace pgnn
