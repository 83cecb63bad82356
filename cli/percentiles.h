// Order statistics of a latency sample: the one helper behind every p50/p99/max the CLI prints.
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

namespace amorph::cli {

struct Percentiles {
  double p50 = 0, p99 = 0, p999 = 0, max = 0, mean = 0;
  size_t count = 0;
};

// Nearest-rank percentiles; sorts a copy. An empty sample gives zeros.
inline Percentiles percentiles(std::vector<double> sample) {
  Percentiles p;
  p.count = sample.size();
  if (sample.empty()) return p;
  std::sort(sample.begin(), sample.end());
  auto rank = [&](double q) {
    size_t i = static_cast<size_t>(std::ceil(q * sample.size()));
    return sample[std::min(sample.size() - 1, i == 0 ? 0 : i - 1)];
  };
  p.p50 = rank(0.50);
  p.p99 = rank(0.99);
  p.p999 = rank(0.999);
  p.max = sample.back();
  double sum = 0;
  for (double v : sample) sum += v;
  p.mean = sum / sample.size();
  return p;
}

}  // namespace amorph::cli
