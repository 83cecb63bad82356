// The attention statistics (attention.h): running sums over the steps, nothing else kept but the
// per-step column sums, angles and changes that the time-series pictures draw.
#include "amorph/trainer/attention.h"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace amorph::trainer {

size_t AttentionShape::floats() const {
  return static_cast<size_t>(layers) * heads * limbs * limbs;
}

size_t AttentionShape::index(int layer, int head, int query, int key) const {
  return ((static_cast<size_t>(layer) * heads + head) * limbs + query) * limbs + key;
}

AttentionStats::AttentionStats(AttentionShape shape) : shape_(shape) {
  if (shape.layers < 1 || shape.heads < 1 || shape.limbs < 1)
    throw std::invalid_argument("attention shape " + std::to_string(shape.layers) + " x " +
                                std::to_string(shape.heads) + " x " + std::to_string(shape.limbs) +
                                ": every size must be >= 1");
  mean_.assign(shape.floats(), 0.0);
  m2_.assign(shape.floats(), 0.0);
  previous_.assign(shape.floats(), 0.0f);
  entropy_sum_.assign(shape.layers, 0.0);
}

void AttentionStats::add(const float* masks, const float* angles, int episode) {
  const AttentionShape& s = shape_;
  const int n = s.limbs;
  const bool counted = steps_ > 0 && episode == episodes_.back();
  ++steps_;
  transitions_ += counted;
  // Welford's update: the mean and the sum of squared deviations, stable over long rollouts.
  for (size_t k = 0; k < s.floats(); ++k) {
    const double x = masks[k], delta = x - mean_[k];
    mean_[k] += delta / static_cast<double>(steps_);
    m2_[k] += delta * (x - mean_[k]);
  }
  for (int l = 0; l < s.layers; ++l) {
    double change = 0;
    for (int h = 0; h < s.heads; ++h) {
      for (int j = 0; j < n; ++j) {
        double column = 0;
        for (int i = 0; i < n; ++i) column += masks[s.index(l, h, i, j)];
        column_sums_.push_back(static_cast<float>(column));
      }
      for (int i = 0; i < n; ++i) {
        const size_t row = s.index(l, h, i, 0);
        entropy_sum_[l] += normalised_entropy(masks + row, n);
        if (counted)
          for (int j = 0; j < n; ++j)
            change += std::abs(static_cast<double>(masks[row + j]) - previous_[row + j]);
      }
    }
    change /= s.heads;
    change_.push_back(change);
    cumulative_.push_back((cumulative_.size() >= static_cast<size_t>(s.layers)
                               ? cumulative_[cumulative_.size() - s.layers]
                               : 0.0) +
                          change);
  }
  angles_.insert(angles_.end(), angles, angles + n);
  episodes_.push_back(episode);
  previous_.assign(masks, masks + s.floats());
}

double AttentionStats::mean(int layer, int head, int query, int key) const {
  return mean_[shape_.index(layer, head, query, key)];
}

double AttentionStats::stddev(int layer, int head, int query, int key) const {
  return steps_ ? std::sqrt(m2_[shape_.index(layer, head, query, key)] / steps_) : 0.0;
}

std::vector<double> AttentionStats::head_mean(int layer) const {
  const int n = shape_.limbs;
  std::vector<double> m(static_cast<size_t>(n) * n, 0.0);
  for (int h = 0; h < shape_.heads; ++h)
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) m[static_cast<size_t>(i) * n + j] += mean(layer, h, i, j);
  for (double& v : m) v /= shape_.heads;
  return m;
}

double AttentionStats::column_sum(int64_t step, int layer, int head, int key) const {
  const AttentionShape& s = shape_;
  return column_sums_[((static_cast<size_t>(step) * s.layers + layer) * s.heads + head) * s.limbs +
                      key];
}

double AttentionStats::head_mean_column_sum(int64_t step, int layer, int key) const {
  double sum = 0;
  for (int h = 0; h < shape_.heads; ++h) sum += column_sum(step, layer, h, key);
  return sum / shape_.heads;
}

double AttentionStats::angle(int64_t step, int limb) const {
  return angles_[static_cast<size_t>(step) * shape_.limbs + limb];
}

int AttentionStats::episode(int64_t step) const { return episodes_[static_cast<size_t>(step)]; }

double AttentionStats::change(int64_t step, int layer) const {
  return change_[static_cast<size_t>(step) * shape_.layers + layer];
}

double AttentionStats::cumulative_change(int64_t step, int layer) const {
  return cumulative_[static_cast<size_t>(step) * shape_.layers + layer];
}

double AttentionStats::change_per_step(int layer) const {
  if (transitions_ == 0) return std::numeric_limits<double>::quiet_NaN();
  return cumulative_change(steps_ - 1, layer) / static_cast<double>(transitions_);
}

double AttentionStats::mean_entropy(int layer) const {
  if (steps_ == 0) return std::numeric_limits<double>::quiet_NaN();
  return entropy_sum_[layer] / (static_cast<double>(steps_) * shape_.heads * shape_.limbs);
}

double normalised_entropy(const float* p, int n) {
  if (n <= 1) return 1.0;  // one limb: the only distribution there is, uniform
  double h = 0;
  for (int k = 0; k < n; ++k)
    if (p[k] > 0) h -= p[k] * std::log(static_cast<double>(p[k]));
  return h / std::log(static_cast<double>(n));
}

double mean_abs_difference(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() != b.size())
    throw std::invalid_argument("mean_abs_difference: matrices of " + std::to_string(a.size()) +
                                " and " + std::to_string(b.size()) + " entries");
  if (a.empty()) return 0.0;
  double sum = 0;
  for (size_t k = 0; k < a.size(); ++k) sum += std::abs(a[k] - b[k]);
  return sum / static_cast<double>(a.size());
}

}  // namespace amorph::trainer
