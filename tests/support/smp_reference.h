// A plain double-precision SMP, written in the shape of the reference's recursive code
// (ModularActor.py / ModularCritic.py with disable_fold: bottom_up_transmission and
// top_down_transmission, one limb at a time, messages memoised), independent of the runtime's
// level-by-level forward. Tests compare the runtime against it.
#pragma once

#include <algorithm>
#include <cmath>
#include <map>
#include <string>
#include <vector>

#include "amorph/body_graph.h"
#include "amorph/policy_writer.h"

namespace amorph::testing {

class SmpReference {
 public:
  using Vec = std::vector<double>;

  SmpReference(NetworkConfig config, const std::vector<TensorData>& tensors)
      : c_(std::move(config)), s_(*c_.as<SmpConfig>()) {
    for (const TensorData& t : tensors) w_[t.name] = t;
  }

  // tokens: n rows of F; parents: the robot's tree (already the graph the policy uses: star
  // and line made by the caller). Returns n rows of O, after output_scale * squash.
  std::vector<Vec> forward(const std::vector<Vec>& tokens, const std::vector<int>& parents) {
    n_ = static_cast<int>(tokens.size());
    x_ = tokens;
    parents_ = parents;
    up_.assign(n_, {});
    down_.assign(n_, {});
    out_.assign(n_, {});
    const int S = c_.features_per_token - s_.action_features;
    if (s_.passes_up())
      for (int i = 0; i < n_; ++i) bottom_up(i);
    if (s_.passes_down())
      for (int i = 0; i < n_; ++i) top_down(i, S);
    if (s_.messages == SmpMessages::kNone)
      for (int i = 0; i < n_; ++i) out_[i] = heads(x_[i]);
    for (Vec& row : out_)
      for (double& v : row)
        v = c_.output_scale * (c_.output_squash == OutputSquash::kTanh ? std::tanh(v) : v);
    return out_;
  }

 private:
  Vec linear(const std::string& name, const Vec& x) const {
    const TensorData& W = w_.at(name + "weight");
    const TensorData& b = w_.at(name + "bias");
    const size_t outs = W.shape[0], in = W.shape[1];
    Vec y(outs);
    for (size_t o = 0; o < outs; ++o) {
      double sum = b.data[o];
      for (size_t i = 0; i < in; ++i) sum += W.data[o * in + i] * x.at(i);
      y[o] = sum;
    }
    return y;
  }
  static Vec relu(Vec v) {
    for (double& x : v) x = std::max(x, 0.0);
    return v;
  }
  static Vec tanh(Vec v) {
    for (double& x : v) x = std::tanh(x);
    return v;
  }
  static Vec normalize(Vec v) {
    double sum = 0;
    for (double x : v) sum += x * x;
    const double norm = std::max(std::sqrt(sum), 1e-12);
    for (double& x : v) x /= norm;
    return v;
  }
  static Vec cat(Vec a, const Vec& b) {
    a.insert(a.end(), b.begin(), b.end());
    return a;
  }
  Vec mlp(const std::string& name, const Vec& x) const {
    return linear(name + "l3.", relu(linear(name + "l2.", relu(linear(name + "l1.", x)))));
  }
  std::string module() const {
    if (s_.messages == SmpMessages::kBottomUp) return "sNet.";
    return s_.is_critic() ? "critic." : "actor.";
  }
  // The output heads on input `in` (actor: one MLP; critic: one per Q).
  Vec heads(const Vec& in) const {
    if (!s_.is_critic())
      return mlp(module() + (s_.messages == SmpMessages::kNone ? "base." : "action_base."), in);
    Vec q;
    for (int h = 1; h <= c_.outputs_per_token; ++h)
      q.push_back(mlp(module() + "baseQ" + std::to_string(h) + ".", in)[0]);
    return q;
  }
  Vec zeros(int n) const { return Vec(static_cast<size_t>(n), 0.0); }

  Vec bottom_up(int node) {
    if (node < 0) return zeros(s_.msg_dim);
    if (!up_[node].empty()) return up_[node];
    std::vector<int> children;
    for (int i = 0; i < n_; ++i)
      if (parents_[i] == node) children.push_back(i);
    Vec m;
    for (int k = 0; k < s_.max_children; ++k)
      m = cat(m, bottom_up(k < static_cast<int>(children.size()) ? children[k] : -1));
    Vec h = normalize(linear("sNet.fc1.", x_[node]));
    Vec msg = normalize(linear("sNet.fc3.", tanh(linear("sNet.fc2.", tanh(cat(h, m))))));
    if (s_.messages == SmpMessages::kBottomUp) {
      const Vec in = cat(x_[node], m);
      out_[node] = heads(s_.is_critic() ? in : tanh(in));
    }
    return up_[node] = msg;
  }

  Vec top_down(int node, int S) {
    if (node < 0) return zeros(s_.msg_dim * s_.max_children);
    if (!down_[node].empty()) return down_[node];
    const Vec own = s_.messages == SmpMessages::kBothWays
                        ? up_[node]
                        : Vec(x_[node].begin(), x_[node].begin() + S);
    const Vec parent_msg = top_down(parents_[node], S);
    int rank = 0;
    for (int i = 0; i < node; ++i) rank += parents_[i] == parents_[node];
    if (parents_[0] == kFlippedRoot && node == 1) rank = s_.max_children - 1 - rank;
    const Vec slice(parent_msg.begin() + rank * s_.msg_dim,
                    parent_msg.begin() + (rank + 1) * s_.msg_dim);
    const Vec z = tanh(cat(own, slice));
    if (s_.is_critic()) {
      const Vec action(x_[node].begin() + S, x_[node].end());
      out_[node] = heads(cat(cat(own, action), slice));
    } else {
      out_[node] = heads(z);
    }
    return down_[node] = normalize(mlp(module() + "msg_base.", z));
  }

  NetworkConfig c_;
  SmpConfig s_;
  std::map<std::string, TensorData> w_;
  int n_ = 0;
  std::vector<Vec> x_, up_, down_, out_;
  std::vector<int> parents_;
};

}  // namespace amorph::testing
