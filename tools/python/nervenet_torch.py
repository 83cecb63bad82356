"""NerveNet (Wang et al. 2018) in PyTorch, as amorph runs it: one shared model for every limb.

A reference to test against and to compare speed with; never part of the product. Written from
the equations in schemas/policy.fbs (the comment above table NerveNetConfig), which the runtime
(runtime/src/arch/nervenet.cpp) and the double reference (tests/support/nervenet_reference.h)
follow too. With H = hidden_dim, each limb's graph neighbours taken both ways:

    h_0(i) = tanh(input(x_i))
    propagation_steps times:
        m(i) = message(h(i))                       the message depends on the sender only
        a(j) = sum of m(i) over j's neighbours / (their count + 1e-10)    (0 without any)
        h(j) = GRUCell(a(j), h(j))                 torch.nn.GRUCell: gates r, z, n
    y_i    = output(h(i))                          before the output squash

message is an MLP with tanh after every layer (widths mlp_hidden..., then H), output one with
tanh after each hidden layer and none after the last (mlp_hidden..., then O): the original's
MLP_prop and MLP_Out. An actor's action is output_scale * tanh(y) (actor_output), a critic's
per-limb Q is y itself (its tokens end in the limb's action).

The submodules' names are the policy file's tensor names, so state_dict() maps 1:1 onto them:
    input.weight (H x F), input.bias (H)
    message.{k}.weight / .bias, output.{k}.weight / .bias     k = 0..len(mlp_hidden)
    gru.weight_ih (3H x H), gru.weight_hh (3H x H), gru.bias_ih (3H), gru.bias_hh (3H)

The graphs (the runtime's GraphKind, amorph/body_graph.h), from the robot's own tree (parents in
pre-order, parents[0] -1 or -2, the SMP reference's flipped mark, which NerveNet ignores):
morphology (the tree's edges both ways), star (every limb linked to the torso), line (the chain
0-1-2-..., from the limb count), full (every limb linked to every other limb of the robot).

What differs from the original NerveNet (WilsonWangTHU/NerveNet, GatedGraphNetwork), as in
docs/architectures.md: one model shared by every limb (no per-node-type input, GRU and output
weights, no per-edge-type message MLPs: across incompatible bodies there are no shared types,
and the tokens carry each limb's type); the input layer maps the whole token (tanh, one layer)
instead of concatenating a node-type embedding; and it is trained by TD3 with a per-limb critic
of the same kind, not by PPO with a state-independent action variance, so the actor's output is
the deterministic output_scale * tanh(y).

Shapes: tokens (B x L x F) or (L x F); forward returns (B x L x O) or (L x O).
"""
import torch
from torch import nn

GRAPHS = ("morphology", "star", "line", "full")
MEAN_EPS = 1e-10  # the original's denominator guard


def check_parents(parents):
    """parents must be a tree in pre-order: parents[0] is -1 (or -2, flipped), 0 <= p[i] < i."""
    parents = [int(p) for p in parents]
    if not parents or parents[0] not in (-1, -2) or any(
            not 0 <= p < i for i, p in enumerate(parents) if i > 0):
        raise ValueError("parents %s is not a tree in pre-order (parents[0] -1 or -2, "
                         "0 <= parents[i] < i)" % (parents,))
    return parents


def neighbours(parents, graph="morphology"):
    """Each limb's neighbours on the graph of this kind made from the robot's tree: a list of
    L lists of limb indices (undirected: each tree edge both ways)."""
    parents = check_parents(parents)
    L = len(parents)
    if graph == "full":
        return [[i for i in range(L) if i != j] for j in range(L)]
    if graph == "star":
        tree = parents[:1] + [0] * (L - 1)
    elif graph == "line":
        tree = parents[:1] + list(range(L - 1))
    elif graph == "morphology":
        tree = parents
    else:
        raise ValueError("graph must be one of %s, not %r" % (", ".join(GRAPHS), graph))
    out = [[] for _ in range(L)]
    for i in range(1, L):
        out[i].append(tree[i])
        out[tree[i]].append(i)
    return out


def adjacency(parents, graph="morphology"):
    """(A, d): the L x L 0/1 matrix with A[j, i] = 1 for each neighbour i of j, and the L x 1
    denominators of the mean, each limb's neighbour count + 1e-10."""
    near = neighbours(parents, graph)
    L = len(near)
    a = torch.zeros(L, L)
    for j, ns in enumerate(near):
        for i in ns:
            a[j, i] = 1.0
    return a, a.sum(dim=1, keepdim=True) + MEAN_EPS


def actor_output(y, output_scale=1.0):
    """An actor's actions from the network's outputs: output_scale * tanh(y)."""
    return output_scale * torch.tanh(y)


class NerveNet(nn.Module):
    """One NerveNet for every limb: feature_size F, output_size O per limb, hidden_dim H,
    propagation_steps T, mlp_hidden the hidden widths of the message and output MLPs (the
    original's network_shape, 64, 64), graph the default graph kind forward uses."""

    def __init__(self, feature_size, output_size=1, hidden_dim=64, propagation_steps=4,
                 mlp_hidden=(64, 64), graph="morphology"):
        super().__init__()
        if graph not in GRAPHS:
            raise ValueError("graph must be one of %s, not %r" % (", ".join(GRAPHS), graph))
        self.feature_size, self.output_size = feature_size, output_size
        self.hidden_dim, self.propagation_steps = hidden_dim, propagation_steps
        self.mlp_hidden, self.graph = tuple(mlp_hidden), graph
        self.input = nn.Linear(feature_size, hidden_dim)

        def mlp(widths):
            layers, width = [], hidden_dim
            for w in widths:
                layers.append(nn.Linear(width, w))
                width = w
            return nn.ModuleList(layers)

        self.message = mlp(self.mlp_hidden + (hidden_dim,))
        self.gru = nn.GRUCell(hidden_dim, hidden_dim)
        self.output = mlp(self.mlp_hidden + (output_size,))
        self._graphs = {}  # (parents, graph) -> adjacency(...), made once per body

    def adjacency_of(self, parents, graph):
        key = (tuple(int(p) for p in parents), graph)
        if key not in self._graphs:
            self._graphs[key] = adjacency(parents, graph)
        return self._graphs[key]

    def forward(self, tokens, parents, graph=None):
        """tokens (B x L x F) or (L x F), parents (L), graph (default: the module's) ->
        (B x L x O) or (L x O), before the output squash."""
        graph = graph or self.graph
        single = tokens.dim() == 2
        x = tokens.unsqueeze(0) if single else tokens
        B, L, F = x.shape
        if len(parents) != L:
            raise ValueError("%d tokens per robot but %d parents" % (L, len(parents)))
        adj, count = (t.to(x.dtype) for t in self.adjacency_of(parents, graph))
        H = self.hidden_dim
        h = torch.tanh(self.input(x)).reshape(B * L, H)
        for _ in range(self.propagation_steps):
            m = h
            for layer in self.message:
                m = torch.tanh(layer(m))
            # Each limb's mean of its neighbours' messages: their sum / (count + 1e-10).
            a = (torch.matmul(adj, m.reshape(B, L, H)) / count).reshape(B * L, H)
            h = self.gru(a, h)
        y = h
        for k, layer in enumerate(self.output):
            y = layer(y)
            if k + 1 < len(self.output):
                y = torch.tanh(y)
        y = y.reshape(B, L, -1)
        return y[0] if single else y

    def actions(self, tokens, parents, output_scale=1.0, graph=None):
        """An actor's actions: output_scale * tanh(forward(...))."""
        return actor_output(self.forward(tokens, parents, graph), output_scale)


def original_default(feature_size=19, output_size=1, graph="morphology"):
    """The original's default size: hidden 64, 4 propagation steps, MLPs 64-64."""
    return NerveNet(feature_size, output_size, hidden_dim=64, propagation_steps=4,
                    mlp_hidden=(64, 64), graph=graph)
