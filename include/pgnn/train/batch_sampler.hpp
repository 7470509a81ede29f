#pragma once
// Minibatches of distinct positions from repeated shuffled passes over 0..N-1 (without replacement
// within a pass). A batch that runs past the end of a pass takes the rest of the old pass and
// continues in a new shuffle; the positions it already holds are moved to the end of the new pass,
// so a batch never repeats a position and every pass is still a permutation of 0..N-1.
#include <algorithm>
#include <cstdint>
#include <vector>

#include "../error.hpp"
#include "../nn/random.hpp"
#include "../types.hpp"

namespace pgnn {

class BatchSampler {
public:
  BatchSampler(Index n, Index batch, std::uint64_t seed) : rng_(seed), taken_(std::size_t(n), 0) {
    if (n < 1 || batch < 1 || batch > n)
      PGNN_THROW("BatchSampler: need 1 <= batch (" + std::to_string(batch) + ") <= samples (" + std::to_string(n) + ")");
    perm_.resize(std::size_t(n));
    for (Index k = 0; k < n; ++k) perm_[std::size_t(k)] = k;
    cursor_ = perm_.size();
    batch_.resize(std::size_t(batch));
  }

  // Draws the next batch. Before the draw, remaining() samples of the current pass were not yet
  // drawn (N at the start of a pass); the batch is a uniform draw of B of them when B <= remaining(),
  // else all of them plus a uniform draw from the others in a new pass.
  const std::vector<Index>& next() {
    remaining_before_ = remaining();
    const std::size_t B = batch_.size();
    for (std::size_t b = 0; b < B; ++b) {
      if (cursor_ >= perm_.size()) new_pass(b);
      batch_[b] = perm_[cursor_++];
    }
    return batch_;
  }
  const std::vector<Index>& batch() const noexcept { return batch_; }
  // Samples of the current pass not yet drawn.
  Index remaining() const noexcept { return Index(perm_.size() - cursor_); }
  // remaining() just before the last batch was drawn.
  Index remaining_before() const noexcept { return remaining_before_; }
  long passes() const noexcept { return passes_; }

private:
  // Starts a new pass while the batch already holds its first `held` positions.
  void new_pass(std::size_t held) {
    rng_.shuffle(perm_);
    cursor_ = 0;
    ++passes_;
    if (held == 0) return;
    for (std::size_t b = 0; b < held; ++b) taken_[std::size_t(batch_[b])] = 1;
    // Stable partition: the held positions go last, the others keep their shuffled order.
    std::stable_partition(perm_.begin(), perm_.end(), [&](Index k) { return taken_[std::size_t(k)] == 0; });
    for (std::size_t b = 0; b < held; ++b) taken_[std::size_t(batch_[b])] = 0;
  }

  SplitMix64 rng_;
  std::vector<Index> perm_, batch_;
  std::vector<char> taken_;
  std::size_t cursor_ = 0;
  Index remaining_before_ = 0;
  long passes_ = 0;
};

}  // namespace pgnn
