// A plain double-precision NerveNet, written from the equations (schemas/policy.fbs,
// NerveNetConfig; the original GatedGraphNetwork's propagation and PyTorch's GRUCell) one limb
// and one edge at a time, independent of the runtime's batched forward.
#pragma once

#include <cmath>
#include <map>
#include <string>
#include <vector>

#include "amorph/body_graph.h"
#include "amorph/policy_writer.h"

namespace amorph::testing {

class NerveNetReference {
 public:
  using Vec = std::vector<double>;

  NerveNetReference(NetworkConfig config, const std::vector<TensorData>& tensors)
      : c_(std::move(config)), n_(*c_.as<NerveNetConfig>()) {
    for (const TensorData& t : tensors) w_[t.name] = t;
  }

  // tokens: n rows of F; tree: the robot's parents (the policy's graph kind is applied here).
  std::vector<Vec> forward(const std::vector<Vec>& tokens, const std::vector<int>& tree) const {
    const int n = static_cast<int>(tokens.size());
    // Undirected edges of the graph.
    std::vector<std::vector<int>> neighbours(n);
    if (n_.graph == GraphKind::kFull) {
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j)
          if (i != j) neighbours[i].push_back(j);
    } else {
      std::vector<int> parents(tree.size());
      tree_of_kind(n_.graph, tree.data(), n, parents.data());
      for (int i = 1; i < n; ++i) {
        neighbours[i].push_back(parents[i]);
        neighbours[parents[i]].push_back(i);
      }
    }
    const int layers = static_cast<int>(n_.mlp_hidden.size()) + 1;
    std::vector<Vec> h(n);
    for (int i = 0; i < n; ++i) h[i] = tanh(linear("input.", tokens[i]));
    for (int step = 0; step < n_.propagation_steps; ++step) {
      std::vector<Vec> m(n);
      for (int i = 0; i < n; ++i) {
        Vec x = h[i];
        for (int k = 0; k < layers; ++k) x = tanh(linear("message." + std::to_string(k) + ".", x));
        m[i] = x;
      }
      std::vector<Vec> next(n);
      for (int j = 0; j < n; ++j) {
        Vec a(h[j].size(), 0.0);
        for (int i : neighbours[j])
          for (size_t d = 0; d < a.size(); ++d) a[d] += m[i][d];
        for (double& v : a) v /= neighbours[j].size() + 1e-10;
        next[j] = gru(a, h[j]);
      }
      h = next;
    }
    std::vector<Vec> out(n);
    for (int i = 0; i < n; ++i) {
      Vec x = h[i];
      for (int k = 0; k < layers; ++k) {
        x = linear("output." + std::to_string(k) + ".", x);
        if (k + 1 < layers) x = tanh(x);
      }
      for (double& v : x)
        v = c_.output_scale * (c_.output_squash == OutputSquash::kTanh ? std::tanh(v) : v);
      out[i] = x;
    }
    return out;
  }

 private:
  Vec linear(const std::string& name, const Vec& x) const {
    return affine(w_.at(name + "weight"), w_.at(name + "bias"), x);
  }
  static Vec affine(const TensorData& W, const TensorData& b, const Vec& x) {
    const size_t outs = W.shape[0], in = W.shape[1];
    Vec y(outs);
    for (size_t o = 0; o < outs; ++o) {
      double sum = b.data[o];
      for (size_t i = 0; i < in; ++i) sum += W.data[o * in + i] * x.at(i);
      y[o] = sum;
    }
    return y;
  }
  static Vec tanh(Vec v) {
    for (double& x : v) x = std::tanh(x);
    return v;
  }
  // torch.nn.GRUCell: r = s(Wir x + bir + Whr h + bhr), z likewise, n = tanh(Win x + bin +
  // r (Whn h + bhn)), h' = (1 - z) n + z h.
  Vec gru(const Vec& x, const Vec& h) const {
    const Vec gi = affine(w_.at("gru.weight_ih"), w_.at("gru.bias_ih"), x);
    const Vec gh = affine(w_.at("gru.weight_hh"), w_.at("gru.bias_hh"), h);
    const size_t H = h.size();
    auto sigmoid = [](double v) { return 1.0 / (1.0 + std::exp(-v)); };
    Vec out(H);
    for (size_t j = 0; j < H; ++j) {
      const double r = sigmoid(gi[j] + gh[j]);
      const double z = sigmoid(gi[H + j] + gh[H + j]);
      const double cand = std::tanh(gi[2 * H + j] + r * gh[2 * H + j]);
      out[j] = (1 - z) * cand + z * h[j];
    }
    return out;
  }

  NetworkConfig c_;
  NerveNetConfig n_;
  std::map<std::string, TensorData> w_;
};

}  // namespace amorph::testing
