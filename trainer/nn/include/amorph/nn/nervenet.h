// NerveNet with forward and backward: the network the runtime runs (schemas/policy.fbs,
// NerveNetConfig), built from the ops in ops.h, for training.
//
// Shapes: B samples of one body (L limbs, one graph), N = B * L rows in the caller's order
// (sample, limb), F features per token, H hidden_dim, T propagation_steps, O outputs per limb.
// The pieces as in smp.h: NerveNetParams<T> (views of a flat array laid out as a ModelLayout),
// NerveNetWorkspace<T> (every activation of every propagation step, for the backward).
// Cost: bind_nervenet and the workspace allocate; forward and backward do not. Errors: a graph
// that is not a tree, or sizes over the workspace, throw std::invalid_argument. Thread safety:
// one workspace per thread.
#pragma once

#include <random>
#include <vector>

#include "amorph/nn/buffer.h"
#include "amorph/nn/model.h"
#include "amorph/nn/linear_params.h"

namespace amorph::nn {

template <typename T>
struct NerveNetParams {
  LinearParams<T> input;                 // F -> H
  std::vector<LinearParams<T>> message;  // H -> mlp_hidden... -> H, tanh after each
  T* weight_ih = nullptr;                // (3H x H) the GRU, PyTorch's layout (r, z, n)
  T* weight_hh = nullptr;
  T* bias_ih = nullptr;                  // (3H)
  T* bias_hh = nullptr;
  std::vector<LinearParams<T>> output;   // H -> mlp_hidden... -> O, tanh after all but the last
};

template <typename T>
NerveNetParams<T> bind_nervenet(const ModelLayout& layout, T* base);

template <typename T>
class NerveNetWorkspace {
 public:
  NerveNetWorkspace(const ModelLayout& layout, int max_batch, int max_limbs);

  int max_batch() const { return max_batch_; }
  int max_limbs() const { return max_limbs_; }
  size_t bytes() const { return memory_.size() * sizeof(T); }

  int batch = 0, limbs = 0;
  std::vector<int> parent;      // (max_limbs) the tree on the policy's graph kind; -1 at the root
  std::vector<int> neighbours;  // (max_limbs) messages each limb receives

  // Activations. state[s] (N x H) for s = 0..T (state[0] = tanh(input)); per step s:
  // message_layers[s][k] (N x width k), mean[s] (N x H), r[s], z[s], n[s], hn[s] (N x H; hn the
  // hidden product's candidate part W_hn h + b_hn).
  std::vector<T*> state;
  std::vector<std::vector<T*>> message_layers;
  std::vector<T*> mean, r, z, n, hn;
  std::vector<T*> output_layers;  // (N x width k) the output MLP's, the last before the squash
  T* output = nullptr;            // (N x O) output_scale * squash(.)
  T* input = nullptr;             // (N x F) room for a caller-built input
  T* x = nullptr;                 // (N x F) the last forward's input
  T* dinput = nullptr;            // (N x F) room for an input gradient

  // Working memory of the backward.
  T *gates_in = nullptr, *gates_hidden = nullptr;  // (N x 3H)
  T *dh = nullptr, *dh_prev = nullptr, *dmean = nullptr, *dmsg = nullptr;  // (N x H)
  T *da = nullptr, *db = nullptr;                  // (N x W) the MLPs' widest layer
  T *dgi = nullptr, *dgh = nullptr;                // (N x 3H)
  T* dy = nullptr;                                 // (N x O)

 private:
  int max_batch_ = 0, max_limbs_ = 0;
  AlignedBuffer<T> memory_;
};

// ws.output = NerveNet(input) for B samples of one body of graph `parents` (L entries; null
// only for star, line and full graphs).
template <typename T>
void nervenet_forward(NerveNetWorkspace<T>& ws, const ModelLayout& layout,
                      const NerveNetParams<T>& params, const T* input, const int* parents, int B,
                      int L);

// Back-propagates doutput (N x O) through ws's last forward: grads (nullable) += parameter
// gradients, dinput (nullable; may be ws.dinput) += the input gradient.
template <typename T>
void nervenet_backward(T* dinput, const NerveNetParams<T>* grads, NerveNetWorkspace<T>& ws,
                       const T* doutput, const ModelLayout& layout,
                       const NerveNetParams<T>& params);

// PyTorch's defaults: nn.Linear and nn.GRUCell both draw U(-1/sqrt(fan_in), +) (the GRU's fan
// is its hidden size) for every weight and bias.
template <typename T>
void nervenet_init_reference(T* params, const ModelLayout& layout, std::mt19937_64& rng);

}  // namespace amorph::nn
