// SMP, shared modular policies (Huang et al. 2020; the reference's ModularActor.py and
// ModularCritic.py): its range checks, tensors, schema table, packing and forward pass
// (schemas/policy.fbs, SmpConfig, gives the computation).
//
// How a call runs: every robot's limbs are put in one order by depth in their tree (all robots
// of the call together: the torsos first, then every limb at depth 1, ...), so that each level
// of the message passing is one matrix product over contiguous rows, whatever the graphs. The
// bottom-up pass runs the levels deepest first, the top-down pass from the torsos down, and the
// output heads run once over all rows. Messages are copied into the rows that read them as soon
// as they are made.
//
// Shapes: T = limbs in the call, F features per token, A action features (critics), S = F - A,
// M msg_dim, C max_children, U up_hidden, H1/H2 the MLP bases' widths, O outputs per limb,
// X = M (both ways) or S (top-down only): the limb's own input to the top-down module.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>

#include "../network.h"
#include "rows.h"

namespace amorph::detail {

namespace fb = amorph::schema;

namespace {

using Dims = SmpDims;

Dims dims_of(const NetworkConfig& c, const SmpConfig& s) {
  return s.dims(c.features_per_token, c.outputs_per_token);
}

constexpr int kMaxCriticHeads = 8;

}  // namespace

std::string validate_architecture(const NetworkConfig& c, const SmpConfig& s) {
  auto bad = [](const char* field, long long value, const char* rule) {
    return std::string(field) + " = " + std::to_string(value) + ": " + rule;
  };
  if (s.graph == GraphKind::kFull)
    return "graph = full: SMP passes messages along a tree (morphology, star or line)";
  if (s.msg_dim < 1 || s.msg_dim > 1024) return bad("msg_dim", s.msg_dim, "must be in 1..1024");
  if (s.max_children < 1 || s.max_children > 256)
    return bad("max_children", s.max_children, "must be in 1..256");
  if (s.up_hidden < 1 || s.up_hidden > 4096)
    return bad("up_hidden", s.up_hidden, "must be in 1..4096");
  if (s.mlp_hidden1 < 1 || s.mlp_hidden1 > 4096)
    return bad("mlp_hidden1", s.mlp_hidden1, "must be in 1..4096");
  if (s.mlp_hidden2 < 1 || s.mlp_hidden2 > 4096)
    return bad("mlp_hidden2", s.mlp_hidden2, "must be in 1..4096");
  if (s.action_features < 0 || s.action_features > 1 ||
      s.action_features >= c.features_per_token)
    return bad("action_features", s.action_features,
               "must be 0 (an actor) or 1 (a critic) and below features_per_token");
  if (s.is_critic() && c.outputs_per_token > kMaxCriticHeads)
    return bad("outputs_per_token", c.outputs_per_token,
               "an SMP critic has one Q head per output: at most 8");
  return "";
}

void add_expected_tensors(const NetworkConfig& c, const SmpConfig& s,
                          std::vector<TensorData>& out) {
  const Dims d = dims_of(c, s);
  auto linear = [&](const std::string& name, int in, int outs) {
    out.push_back(TensorData{name + "weight", {static_cast<uint32_t>(outs), static_cast<uint32_t>(in)}, {}});
    out.push_back(TensorData{name + "bias", {static_cast<uint32_t>(outs)}, {}});
  };
  auto mlp = [&](const std::string& name, int in, int outs) {
    linear(name + "l1.", in, d.H1);
    linear(name + "l2.", d.H1, d.H2);
    linear(name + "l3.", d.H2, outs);
  };
  if (s.passes_up()) {
    linear("sNet.fc1.", d.F, d.U);
    linear("sNet.fc2.", d.up_in(), d.U);
    linear("sNet.fc3.", d.U, d.M);
  }
  if (s.passes_down()) mlp(s.head_module() + "msg_base.", d.down_in(), d.M * d.C);
  const int head_outputs = s.is_critic() ? 1 : d.O;
  for (const std::string& head : s.head_names(c.outputs_per_token)) mlp(head, d.head_in(), head_outputs);
}

double architecture_flops(const NetworkConfig& c, const SmpConfig& s, int n) {
  const Dims d = dims_of(c, s);
  auto mlp = [&](double in, double outs) { return in * d.H1 + double(d.H1) * d.H2 + d.H2 * outs; };
  double per_limb = 0;
  if (s.passes_up()) per_limb += double(d.F) * d.U + double(d.up_in()) * d.U + double(d.U) * d.M;
  if (s.passes_down()) per_limb += mlp(d.down_in(), double(d.M) * d.C);
  const int heads = s.is_critic() ? d.O : 1;
  per_limb += heads * mlp(d.head_in(), s.is_critic() ? 1 : d.O);
  return 2.0 * n * per_limb;
}

std::string read_arch_table(const fb::SmpConfig& table, SmpConfig& s) {
  auto as_int = [](uint32_t v) { return v > 1000000u ? -1 : static_cast<int>(v); };
  switch (table.messages()) {
    case fb::SmpMessages::BothWays: s.messages = SmpMessages::kBothWays; break;
    case fb::SmpMessages::BottomUp: s.messages = SmpMessages::kBottomUp; break;
    case fb::SmpMessages::TopDown: s.messages = SmpMessages::kTopDown; break;
    case fb::SmpMessages::NoMessages: s.messages = SmpMessages::kNone; break;
    default:
      return "messages = " + std::to_string(static_cast<int>(table.messages())) + " is unknown";
  }
  if (std::string why = read_graph_kind(table.graph(), &s.graph); !why.empty()) return why;
  s.msg_dim = as_int(table.msg_dim());
  s.max_children = as_int(table.max_children());
  s.up_hidden = as_int(table.up_hidden());
  s.mlp_hidden1 = as_int(table.mlp_hidden1());
  s.mlp_hidden2 = as_int(table.mlp_hidden2());
  s.action_features = as_int(table.action_features());
  return "";
}

flatbuffers::Offset<void> write_arch_table(flatbuffers::FlatBufferBuilder& fbb,
                                           const SmpConfig& s) {
  fb::SmpMessages messages = fb::SmpMessages::BothWays;
  switch (s.messages) {
    case SmpMessages::kBothWays: messages = fb::SmpMessages::BothWays; break;
    case SmpMessages::kBottomUp: messages = fb::SmpMessages::BottomUp; break;
    case SmpMessages::kTopDown: messages = fb::SmpMessages::TopDown; break;
    case SmpMessages::kNone: messages = fb::SmpMessages::NoMessages; break;
  }
  const fb::GraphKind graph = write_graph_kind(s.graph);
  return fb::CreateSmpConfig(fbb, messages, graph, static_cast<uint32_t>(s.msg_dim),
                             static_cast<uint32_t>(s.max_children),
                             static_cast<uint32_t>(s.up_hidden),
                             static_cast<uint32_t>(s.mlp_hidden1),
                             static_cast<uint32_t>(s.mlp_hidden2),
                             static_cast<uint32_t>(s.action_features))
      .Union();
}

namespace {

constexpr size_t round_up16(size_t n) { return (n + 15) / 16 * 16; }  // keep blocks 64-byte aligned

struct Mlp {
  LinearLayer l1, l2, l3;
};

// The float blocks of a call, in arena order, and the int blocks.
enum FloatBlock { kX, kUpIn, kUpHidden, kMsgUp, kDownIn, kMsgDown, kHeadIn, kH1, kH2, kOut, kFloatBlocks };
enum IntBlock { kOrder, kRowOf, kParentRow, kSlotUp, kSlotDown, kDepth, kChildren, kLevelBegin, kLevelFill, kIntBlocks };

class SmpNetwork final : public Network {
 public:
  SmpNetwork(const Policy& policy, const SmpConfig& s, const KernelSet& kernels)
      : s_(s), d_(dims_of(policy.config(), s)), kernels_(kernels) {
    std::vector<LinearLayer*> order;
    if (s.passes_up()) {
      fc1_ = view_linear(policy, "sNet.fc1.");
      fc2_ = view_linear(policy, "sNet.fc2.");
      fc3_ = view_linear(policy, "sNet.fc3.");
      order.insert(order.end(), {&fc1_, &fc2_, &fc3_});
    }
    auto mlp = [&](const std::string& name) {
      return Mlp{view_linear(policy, name + "l1."), view_linear(policy, name + "l2."),
                 view_linear(policy, name + "l3.")};
    };
    if (s.passes_down()) msg_base_ = mlp(s.head_module() + "msg_base.");
    for (const std::string& head : s.head_names(policy.config().outputs_per_token)) heads_.push_back(mlp(head));
    if (s.passes_down()) order.insert(order.end(), {&msg_base_.l1, &msg_base_.l2, &msg_base_.l3});
    for (Mlp& head : heads_) order.insert(order.end(), {&head.l1, &head.l2, &head.l3});
    pack_layers(kernels, order, packed_);
  }

  ScratchSize scratch(int max_limbs, int max_robots) const override {
    ScratchSize total;
    for (size_t f : float_sizes(static_cast<size_t>(max_limbs) * max_robots))
      total.floats += round_up16(f);
    for (size_t i : int_sizes(max_limbs, max_robots)) total.ints += i;
    return total;
  }

  size_t attention_floats(const int*, int) const noexcept override { return 0; }
  const KernelSet& kernels() const noexcept override { return kernels_; }

  ActStatus run(const Batch& b, const Workspace& ws, float* out,
                float* attention) const noexcept AMORPH_NONBLOCKING override;

 private:
  std::array<size_t, kFloatBlocks> float_sizes(size_t T) const {
    const bool up = s_.passes_up(), down = s_.passes_down();
    const bool own_head_in = s_.messages == SmpMessages::kBottomUp ||
                             (down && s_.is_critic());  // else it reads down_in or x
    return {T * d_.F,
            up ? T * d_.up_in() : 0,
            up ? T * d_.U : 0,
            up ? T * d_.M : 0,
            down ? T * d_.down_in() : 0,
            down ? T * d_.M * d_.C : 0,
            own_head_in ? T * d_.head_in() : 0,
            T * d_.H1,
            T * d_.H2,
            T * d_.O};
  }
  static std::array<size_t, kIntBlocks> int_sizes(int max_limbs, int max_robots) {
    const size_t T = static_cast<size_t>(max_limbs) * max_robots, L = max_limbs + 1;
    return {T, T, T, T, T, T, T, L, L};
  }
  // out = mlp(x) for m rows: ReLU after l1 and l2 (the reference's MLPBase).
  void mlp(const Mlp& net, const float* x, int ldx, int m, float* h1, float* h2, float* y,
           int ldy) const noexcept AMORPH_NONBLOCKING {
    kernels_.linear(net.l1, x, ldx, m, h1, d_.H1, Epilogue::kRelu);
    kernels_.linear(net.l2, h1, d_.H1, m, h2, d_.H2, Epilogue::kRelu);
    kernels_.linear(net.l3, h2, d_.H2, m, y, ldy, Epilogue::kStore);
  }

  SmpConfig s_;
  Dims d_;
  const KernelSet& kernels_;
  LinearLayer fc1_, fc2_, fc3_;  // the bottom-up module (sNet)
  Mlp msg_base_;                 // the top-down messages
  std::vector<Mlp> heads_;       // the output heads: one (actor) or one per Q (critic)
  PackedBlock packed_;
};

ActStatus SmpNetwork::run(const Batch& b, const Workspace& ws, float* out,
                          float*) const noexcept AMORPH_NONBLOCKING {
  const Dims& d = d_;
  const int T = b.total_limbs;
  // Carve the arena.
  float* f[kFloatBlocks];
  {
    float* cursor = ws.floats;
    const auto sizes = float_sizes(static_cast<size_t>(ws.max_limbs) * ws.max_robots);
    for (int i = 0; i < kFloatBlocks; ++i) {
      f[i] = cursor;
      cursor += round_up16(sizes[static_cast<size_t>(i)]);
    }
  }
  int* n[kIntBlocks];
  {
    int* cursor = ws.ints;
    const auto sizes = int_sizes(ws.max_limbs, ws.max_robots);
    for (int i = 0; i < kIntBlocks; ++i) {
      n[i] = cursor;
      cursor += sizes[static_cast<size_t>(i)];
    }
  }
  int *order = n[kOrder], *row_of = n[kRowOf], *parent_row = n[kParentRow];
  int *slot_up = n[kSlotUp], *slot_down = n[kSlotDown], *depth = n[kDepth];
  int *children = n[kChildren], *level_begin = n[kLevelBegin], *level_fill = n[kLevelFill];

  // The graph: each limb's parent (token index), depth and rank among its siblings.
  int max_depth = 0;
  for (int r = 0, base = 0; r < b.n_robots; base += b.limbs[r], ++r) {
    const int limbs = b.limbs[r];
    const bool flipped = b.parents && b.parents[base] == kFlippedRoot;
    for (int i = 0; i < limbs; ++i) {
      const int t = base + i;
      children[t] = 0;
      // Within the robot; Session gave parents where the kind needs them.
      const int parent = parent_on_graph(s_.graph, b.parents ? b.parents + base : nullptr, i);
      parent_row[t] = parent < 0 ? -1 : base + parent;  // a token index until the rows are known
      depth[t] = parent < 0 ? 0 : depth[base + parent] + 1;
      max_depth = std::max(max_depth, depth[t]);
      const int rank = parent < 0 ? 0 : children[base + parent]++;
      // Without messages the slots are unused: any number of children will do.
      if (rank >= d.C && s_.messages != SmpMessages::kNone) return ActStatus::kTooManyChildren;
      slot_up[t] = rank;
      // The reference's flipped walkers: the torso's first child reads the far end's slice.
      slot_down[t] = (flipped && i == 1) ? d.C - 1 - rank : rank;
    }
  }
  // Rows by depth (a counting sort, stable in robot and limb order).
  for (int l = 0; l <= max_depth + 1; ++l) level_begin[l] = 0;
  for (int t = 0; t < T; ++t) ++level_begin[depth[t] + 1];
  for (int l = 0; l <= max_depth; ++l) {
    level_begin[l + 1] += level_begin[l];
    level_fill[l] = level_begin[l];
  }
  for (int t = 0; t < T; ++t) {
    const int row = level_fill[depth[t]]++;
    order[row] = t;
    row_of[t] = row;
  }
  for (int t = 0; t < T; ++t)
    if (parent_row[t] >= 0) parent_row[t] = row_of[parent_row[t]];
  // parent_row is indexed by token; the passes below go by row.
  auto parent_of_row = [&](int row) { return parent_row[order[row]]; };

  float* x = f[kX];
  for (int row = 0; row < T; ++row)
    std::memcpy(x + static_cast<size_t>(row) * d.F, b.tokens + static_cast<size_t>(order[row]) * d.F,
                sizeof(float) * d.F);

  const KernelSet& k = kernels_;
  const bool critic = s_.is_critic();
  float* head_in = f[kHeadIn];
  const int HI = d.head_in();

  if (s_.passes_up()) {
    float *up_in = f[kUpIn], *hidden = f[kUpHidden], *msg_up = f[kMsgUp];
    const int UI = d.up_in();
    k.linear(fc1_, x, d.F, T, up_in, UI, Epilogue::kStore);
    normalize_rows(up_in, UI, T, d.U);
    zero_cols(up_in, UI, T, d.U, d.M * d.C);
    const bool up_heads = s_.messages == SmpMessages::kBottomUp;
    if (up_heads) {
      for (int row = 0; row < T; ++row)
        std::memcpy(head_in + static_cast<size_t>(row) * HI, x + static_cast<size_t>(row) * d.F,
                    sizeof(float) * d.F);
      zero_cols(head_in, HI, T, d.F, d.M * d.C);
    }
    for (int level = max_depth; level >= 0; --level) {
      const int begin = level_begin[level], rows = level_begin[level + 1] - begin;
      float* in = up_in + static_cast<size_t>(begin) * UI;
      float* h = hidden + static_cast<size_t>(begin) * d.U;
      float* m = msg_up + static_cast<size_t>(begin) * d.M;
      tanh_rows(k, in, UI, rows, UI);
      k.linear(fc2_, in, UI, rows, h, d.U, Epilogue::kStore);
      tanh_rows(k, h, d.U, rows, d.U);
      k.linear(fc3_, h, d.U, rows, m, d.M, Epilogue::kStore);
      normalize_rows(m, d.M, rows, d.M);
      for (int row = begin; row < begin + rows; ++row) {
        const int p = parent_of_row(row);
        if (p < 0) continue;
        const float* message = msg_up + static_cast<size_t>(row) * d.M;
        const int slot = slot_up[order[row]];
        std::memcpy(up_in + static_cast<size_t>(p) * UI + d.U + slot * d.M, message,
                    sizeof(float) * d.M);
        if (up_heads)
          std::memcpy(head_in + static_cast<size_t>(p) * HI + d.F + slot * d.M, message,
                      sizeof(float) * d.M);
      }
    }
  }

  if (s_.passes_down()) {
    float *down_in = f[kDownIn], *msg_down = f[kMsgDown];
    const int DI = d.down_in(), MC = d.M * d.C;
    // Own inputs: the limb's up message (both ways) or its state; the parent's slice zero so far.
    const bool both = s_.messages == SmpMessages::kBothWays;
    const float* own = both ? f[kMsgUp] : x;
    const int own_ld = both ? d.M : d.F;
    for (int row = 0; row < T; ++row) {
      const float* src = own + static_cast<size_t>(row) * own_ld;
      std::memcpy(down_in + static_cast<size_t>(row) * DI, src, sizeof(float) * d.X);
      if (critic) {
        float* q = head_in + static_cast<size_t>(row) * HI;
        std::memcpy(q, src, sizeof(float) * d.X);
        std::memcpy(q + d.X, x + static_cast<size_t>(row) * d.F + d.S, sizeof(float) * d.A);
      }
    }
    zero_cols(down_in, DI, T, d.X, d.M);
    if (critic) zero_cols(head_in, HI, T, d.X + d.A, d.M);
    for (int level = 0; level <= max_depth; ++level) {
      const int begin = level_begin[level], rows = level_begin[level + 1] - begin;
      float* in = down_in + static_cast<size_t>(begin) * DI;
      tanh_rows(k, in, DI, rows, DI);
      if (level == max_depth) break;  // the deepest limbs' messages would reach no one
      float* m = msg_down + static_cast<size_t>(begin) * MC;
      mlp(msg_base_, in, DI, rows, f[kH1], f[kH2], m, MC);
      normalize_rows(m, MC, rows, MC);
      const int next = level_begin[level + 1], next_rows = level_begin[level + 2] - next;
      for (int row = next; row < next + next_rows; ++row) {
        const int p = parent_of_row(row);
        const float* slice =
            msg_down + static_cast<size_t>(p) * MC + slot_down[order[row]] * d.M;
        std::memcpy(down_in + static_cast<size_t>(row) * DI + d.X, slice, sizeof(float) * d.M);
        if (critic)
          std::memcpy(head_in + static_cast<size_t>(row) * HI + d.X + d.A, slice,
                      sizeof(float) * d.M);
      }
    }
  }

  // The heads, over every row at once.
  const float* heads_in = x;
  int heads_ld = d.F;
  if (s_.messages == SmpMessages::kBottomUp || (s_.passes_down() && critic)) {
    heads_in = head_in;
    heads_ld = HI;
    if (s_.messages == SmpMessages::kBottomUp && !critic) tanh_rows(k, head_in, HI, T, HI);
  } else if (s_.passes_down()) {
    heads_in = f[kDownIn];  // the actor's heads read z = tanh([own | slice]), as msg_base does
    heads_ld = d.down_in();
  }
  float* y = f[kOut];
  for (size_t q = 0; q < heads_.size(); ++q)
    mlp(heads_[q], heads_in, heads_ld, T, f[kH1], f[kH2], y + q, d.O);
  for (int t = 0; t < T; ++t)
    std::memcpy(out + static_cast<size_t>(t) * d.O, y + static_cast<size_t>(row_of[t]) * d.O,
                sizeof(float) * d.O);
  return ActStatus::kOk;
}

}  // namespace

std::unique_ptr<const Network> make_network(const Policy& policy, const SmpConfig& s,
                                            const KernelSet& kernels) {
  return std::make_unique<SmpNetwork>(policy, s, kernels);
}

}  // namespace amorph::detail
