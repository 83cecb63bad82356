// The attention analysis of the AMORPHEUS paper (Kurin et al., ICLR 2021, section 5.2 and its
// appendix), as arithmetic on masks: a rollout's masks step by step in, the statistics its
// pictures show out (docs/attention.md gives the definitions and what each picture shows).
//
// Shape letters: L layers, H heads, n limbs, T steps. A step's masks are what Session::act
// writes to its attention output, (L x H x n x n): row i = the attending limb (query), column j =
// the attended one (key), every row a softmax (non-negative, sums to 1). Layers and heads are
// 0-based here; the pictures and CSV files name them from 1.
//
// Pure arithmetic: no MuJoCo, no files, no policy. Ownership: values. Thread safety: one writer;
// const methods may be read from many threads. Cost: add() is O(L H n^2); memory
// O(T L H n) for the per-step column sums, O(L H n^2) for the rest.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace amorph::trainer {

// One step's masks: (layers x heads x limbs x limbs), row-major.
struct AttentionShape {
  int layers = 0, heads = 0, limbs = 0;

  size_t floats() const;                                        // layers * heads * limbs * limbs
  size_t index(int layer, int head, int query, int key) const;  // into one step's masks
};

// A rollout's attention, added step by step, and the paper's statistics of it. Invariants: every
// size of the shape >= 1; steps are added in order, each with the episode it belongs to (episode
// numbers do not decrease). Masks are not checked (rows that do not sum to 1 give numbers that
// mean nothing).
class AttentionStats {
 public:
  explicit AttentionStats(AttentionShape shape);  // throws std::invalid_argument on a size < 1

  // Adds step steps(): masks (shape().floats()), angles (limbs: each limb's normalised joint
  // angle, the token's `angle` feature), episode (the episode the step is in; a new number means
  // the env was reset before this step).
  void add(const float* masks, const float* angles, int episode);

  const AttentionShape& shape() const { return shape_; }
  int64_t steps() const { return steps_; }  // T
  // Steps whose change from the step before is counted: all but the first of each episode.
  int64_t transitions() const { return transitions_; }

  // The mean mask over the steps, and each entry's population standard deviation (over T).
  double mean(int layer, int head, int query, int key) const;
  double stddev(int layer, int head, int query, int key) const;
  // The mean mask averaged over the heads: (limbs x limbs), row-major.
  std::vector<double> head_mean(int layer) const;

  // How much all limbs attend to limb `key` at a step: sum over the queries i of A[i][key].
  // The n column sums of a mask total n.
  double column_sum(int64_t step, int layer, int head, int key) const;
  // The same averaged over the heads.
  double head_mean_column_sum(int64_t step, int layer, int key) const;
  double angle(int64_t step, int limb) const;  // as add() got it
  int episode(int64_t step) const;

  // A layer's change at a step: sum over heads, queries and keys of |A_s - A_{s-1}|, divided by
  // the heads (so it is per head: at most 2 n); 0 at the first step and at the first step of an
  // episode (a reset is a jump of the state, not a change of the attention).
  double change(int64_t step, int layer) const;
  // C_l(t) = sum of change(s, l) over s <= t.
  double cumulative_change(int64_t step, int layer) const;
  // C_l(T-1) / transitions(): the mean change per counted step; NaN without transitions.
  double change_per_step(int layer) const;
  // The mean over steps, heads and queries of each row's entropy divided by log(n): 1 is a
  // uniform row (spread over the whole body), 0 a row on one limb. 1 when n == 1.
  double mean_entropy(int layer) const;

 private:
  AttentionShape shape_;
  int64_t steps_ = 0, transitions_ = 0;
  std::vector<double> mean_, m2_;            // (L x H x n x n) Welford's running mean and M2
  std::vector<float> previous_;              // (L x H x n x n) the last step's masks
  std::vector<float> column_sums_;           // (T x L x H x n)
  std::vector<float> angles_;                // (T x n)
  std::vector<int> episodes_;                // (T)
  std::vector<double> change_, cumulative_;  // (T x L)
  std::vector<double> entropy_sum_;          // (L) sum over steps, heads, rows of H(row) / log n
};

// -sum p log p / log n of one distribution of n >= 1 values (0 log 0 = 0); 1 when n == 1.
double normalised_entropy(const float* p, int n);
// The mean of |a[k] - b[k]| over the entries of two matrices of one size (0 when empty); throws
// std::invalid_argument when the sizes differ.
double mean_abs_difference(const std::vector<double>& a, const std::vector<double>& b);

}  // namespace amorph::trainer
