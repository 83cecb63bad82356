// A plain double-precision implementation of the network, written from the PyTorch definitions
// (nn.Linear, nn.MultiheadAttention, nn.TransformerEncoderLayer, nn.LayerNorm), independent of
// the runtime's code. Tests compare the runtime against it.
#pragma once

#include <algorithm>
#include <cmath>
#include <map>
#include <string>
#include <vector>

#include "amorph/policy_writer.h"

namespace amorph::testing {

using Matrix = std::vector<std::vector<double>>;  // rows x cols

class ReferenceModel {
 public:
  ReferenceModel(NetworkConfig config, const std::vector<TensorData>& tensors)
      : c_(std::move(config)) {
    for (const TensorData& t : tensors) weights_[t.name] = t;
  }

  // tokens: n rows of F. Returns n rows of O. Optionally every layer's and head's attention
  // weights, attention[layer][head] = (n x n).
  Matrix forward(const Matrix& tokens,
                 std::vector<std::vector<Matrix>>* attention = nullptr) const {
    const int n = static_cast<int>(tokens.size());
    const int D = c_.transformer().d_model;
    Matrix h = linear(tokens, "encoder.weight", "encoder.bias");
    for (auto& row : h)
      for (double& v : row) v *= c_.transformer().encoder_scale;
    if (attention) attention->assign(c_.transformer().layers, {});
    for (int l = 0; l < c_.transformer().layers; ++l) {
      const std::string p = "layers." + std::to_string(l) + ".";
      const bool pre = c_.transformer().norm_placement == NormPlacement::kPreNorm;
      Matrix a_in = pre ? layer_norm(h, p + "norm1_weight", p + "norm1_bias") : h;
      Matrix qkv = linear(a_in, p + "in_proj_weight", p + "in_proj_bias");
      const int dh = D / c_.transformer().heads;
      Matrix ctx(n, std::vector<double>(D, 0.0));
      for (int hd = 0; hd < c_.transformer().heads; ++hd) {
        Matrix probs(n, std::vector<double>(n));
        for (int i = 0; i < n; ++i) {
          double mx = -1e300;
          for (int j = 0; j < n; ++j) {
            double s = 0;
            for (int k = 0; k < dh; ++k) s += qkv[i][hd * dh + k] * qkv[j][D + hd * dh + k];
            probs[i][j] = s / std::sqrt(static_cast<double>(dh));
            mx = std::max(mx, probs[i][j]);
          }
          double sum = 0;
          for (int j = 0; j < n; ++j) sum += probs[i][j] = std::exp(probs[i][j] - mx);
          for (int j = 0; j < n; ++j) probs[i][j] /= sum;
          for (int k = 0; k < dh; ++k) {
            double v = 0;
            for (int j = 0; j < n; ++j) v += probs[i][j] * qkv[j][2 * D + hd * dh + k];
            ctx[i][hd * dh + k] = v;
          }
        }
        if (attention) (*attention)[l].push_back(probs);
      }
      Matrix attn = linear(ctx, p + "out_proj_weight", p + "out_proj_bias");
      add(h, attn);
      if (!pre) h = layer_norm(h, p + "norm1_weight", p + "norm1_bias");
      Matrix f_in = pre ? layer_norm(h, p + "norm2_weight", p + "norm2_bias") : h;
      Matrix hidden = linear(f_in, p + "linear1_weight", p + "linear1_bias");
      for (auto& row : hidden)
        for (double& v : row) v = std::max(v, 0.0);
      add(h, linear(hidden, p + "linear2_weight", p + "linear2_bias"));
      if (!pre) h = layer_norm(h, p + "norm2_weight", p + "norm2_bias");
    }
    if (c_.transformer().final_norm) h = layer_norm(h, "final_norm.weight", "final_norm.bias");
    if (c_.transformer().condition_decoder)
      for (int i = 0; i < n; ++i) h[i].insert(h[i].end(), tokens[i].begin(), tokens[i].end());
    Matrix y = linear(h, "decoder.weight", "decoder.bias");
    for (auto& row : y)
      for (double& v : row)
        v = c_.output_scale * (c_.output_squash == OutputSquash::kTanh ? std::tanh(v) : v);
    return y;
  }

 private:
  Matrix linear(const Matrix& x, const std::string& w, const std::string& b) const {
    const TensorData& W = weights_.at(w);
    const TensorData& B = weights_.at(b);
    const size_t out = W.shape[0], in = W.shape[1];
    Matrix y(x.size(), std::vector<double>(out));
    for (size_t i = 0; i < x.size(); ++i)
      for (size_t j = 0; j < out; ++j) {
        double z = B.data[j];
        for (size_t k = 0; k < in; ++k) z += x[i][k] * static_cast<double>(W.data[j * in + k]);
        y[i][j] = z;
      }
    return y;
  }
  Matrix layer_norm(const Matrix& x, const std::string& w, const std::string& b) const {
    const TensorData& W = weights_.at(w);
    const TensorData& B = weights_.at(b);
    Matrix y = x;
    for (auto& row : y) {
      double mean = 0, var = 0;
      for (double v : row) mean += v;
      mean /= row.size();
      for (double v : row) var += (v - mean) * (v - mean);
      var /= row.size();
      const double eps = c_.transformer().layer_norm_eps;
      for (size_t k = 0; k < row.size(); ++k)
        row[k] = (row[k] - mean) / std::sqrt(var + eps) * W.data[k] + B.data[k];
    }
    return y;
  }
  static void add(Matrix& a, const Matrix& b) {
    for (size_t i = 0; i < a.size(); ++i)
      for (size_t k = 0; k < a[i].size(); ++k) a[i][k] += b[i][k];
  }

  NetworkConfig c_;
  std::map<std::string, TensorData> weights_;
};

}  // namespace amorph::testing
