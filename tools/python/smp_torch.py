"""SMP, the shared modular policy of Huang et al. 2020, in PyTorch, as the reference code builds it.

A reference to test against; never part of the product. Mirrors ModularActor.py and
ModularCritic.py of the reference (yobibyte/amorpheus, modular-rl/src) run with disable_fold=True,
the plain recursive path: one module shared by every limb, messages passed bottom-up (children
first) along the body's tree and then top-down (root first), each limb acting on what it
receives. schemas/policy.fbs (table SmpConfig) gives the computation as the runtime runs it.

The submodules carry the reference's names, so a state_dict of the reference's ActorGraphPolicy
or CriticGraphPolicy loads here and one saved here has the reference's layout:
    sNet.0.fc1/fc2/fc3                         the bottom-up module (bothway, bottom-up only)
    sNet.0.action_base / sNet.0.baseQ{q}       its heads (bottom-up only)
    actor.0.action_base, actor.0.msg_base      the top-down module (bothway, top-down only)
    actor.0.base                               the message-free actor
    critic.0.baseQ{q}, critic.0.msg_base       the critic's top-down or message-free module
Each "ModuleList" holds one module: the reference repeats that one module once per limb (and,
with torchfold, as sNet000, actor001, ...), aliases that carry nothing of their own.

The reference's facts kept here: children are taken in limb (pre-order index) order, a missing
child's message and the root's parent message are zeros, a limb reads slice k of its parent's
top-down message with k its rank among its parent's children, and when parents[0] is -2 (the
reference's flipped walkers) limb 1 reads slice max_children-1-k instead. Limbs are in pre-order
(0 <= parents[i] < i), so children-first is descending index order and root-first ascending, the
order the reference's memoised recursion computes them in.

Shapes: state (B x L*S), action (B x L) for the critic, S the per-limb state size; the actor
returns max_action * tanh(.) per limb (B x L, or B x L x O for O > 1 outputs), the critic one
B x L tensor per Q head, per limb (as the reference returns them on its torchfold path, which
its scripts run; only its --disable_fold path sums them over the limbs).
"""
import torch
from torch import nn
from torch.nn import functional as F

# The reference's two switches per message variant: (bu, td).
MESSAGES = {
    "both_ways": (True, True),
    "bottom_up": (True, False),
    "top_down": (False, True),
    "none": (False, False),
}


class MLPBase(nn.Module):
    """The reference's MLPBase: l3(ReLU(l2(ReLU(l1(x))))), 400-300 wide there."""

    def __init__(self, num_inputs, num_outputs, hidden1=400, hidden2=300):
        super().__init__()
        self.l1 = nn.Linear(num_inputs, hidden1)
        self.l2 = nn.Linear(hidden1, hidden2)
        self.l3 = nn.Linear(hidden2, num_outputs)

    def forward(self, x):
        return self.l3(F.relu(self.l2(F.relu(self.l1(x)))))


class UpModule(nn.Module):
    """ActorUp / CriticUp: a limb's message to its parent from its token and its children's
    messages, norm(fc3(tanh(fc2(tanh([norm(fc1(x)) | m]))))). x is the limb's state (actor) or
    state and action (critic); m the children's messages side by side (C slots of msg_dim)."""

    def __init__(self, input_dim, msg_dim, max_children, up_hidden=64):
        super().__init__()
        self.fc1 = nn.Linear(input_dim, up_hidden)
        self.fc2 = nn.Linear(up_hidden + msg_dim * max_children, up_hidden)
        self.fc3 = nn.Linear(up_hidden, msg_dim)

    def message(self, x, m):
        h = F.normalize(self.fc1(x), dim=-1)
        h = torch.tanh(self.fc2(torch.tanh(torch.cat([h, m], dim=-1))))
        return F.normalize(self.fc3(h), dim=-1)

    def forward(self, x, m):
        return self.message(x, m)


class ActorUpAction(UpModule):
    """ActorUpAction (bottom-up only): the up message and the limb's action,
    max_action * tanh(action_base(tanh([x | m])))."""

    def __init__(self, state_dim, msg_dim, max_children, action_dim, max_action,
                 up_hidden=64, hidden1=400, hidden2=300):
        super().__init__(state_dim, msg_dim, max_children, up_hidden)
        self.action_base = MLPBase(state_dim + msg_dim * max_children, action_dim, hidden1,
                                   hidden2)
        self.max_action = max_action

    def forward(self, x, m):
        xm = torch.tanh(torch.cat([x, m], dim=-1))
        action = self.max_action * torch.tanh(self.action_base(xm))
        return self.message(x, m), action


class CriticUpAction(UpModule):
    """CriticUpAction (bottom-up only): the up message and the limb's Qs, baseQ{q}([x, u | m])
    (no tanh on the heads' input, as in the reference)."""

    def __init__(self, state_dim, action_dim, msg_dim, max_children, up_hidden=64,
                 hidden1=400, hidden2=300, num_q=2):
        super().__init__(state_dim + action_dim, msg_dim, max_children, up_hidden)
        self.num_q = num_q
        for q in range(1, num_q + 1):
            setattr(self, "baseQ%d" % q,
                    MLPBase(state_dim + action_dim + msg_dim * max_children, 1, hidden1,
                            hidden2))

    def forward(self, xu, m):
        xum = torch.cat([xu, m], dim=-1)
        qs = [getattr(self, "baseQ%d" % q)(xum) for q in range(1, self.num_q + 1)]
        return self.message(xu, m), qs


class ActorDownAction(nn.Module):
    """ActorDownAction: from the limb's own input s (its up message both ways, its state
    top-down only) and its slice d of the parent's message, z = tanh([s | d]); the action
    max_action * tanh(action_base(z)) and the message to the children norm(msg_base(z))."""

    def __init__(self, self_input_dim, action_dim, msg_dim, max_action, max_children,
                 hidden1=400, hidden2=300):
        super().__init__()
        self.max_action = max_action
        self.action_base = MLPBase(self_input_dim + msg_dim, action_dim, hidden1, hidden2)
        self.msg_base = MLPBase(self_input_dim + msg_dim, msg_dim * max_children, hidden1,
                                hidden2)

    def forward(self, s, d):
        z = torch.tanh(torch.cat([s, d], dim=-1))
        action = self.max_action * torch.tanh(self.action_base(z))
        return action, F.normalize(self.msg_base(z), dim=-1)


class CriticDownAction(nn.Module):
    """CriticDownAction: Q_q = baseQ{q}([s, u | d]) (no tanh), the message to the children
    norm(msg_base(tanh([s | d])))."""

    def __init__(self, self_input_dim, action_dim, msg_dim, max_children, hidden1=400,
                 hidden2=300, num_q=2):
        super().__init__()
        self.num_q = num_q
        for q in range(1, num_q + 1):
            setattr(self, "baseQ%d" % q,
                    MLPBase(self_input_dim + action_dim + msg_dim, 1, hidden1, hidden2))
        self.msg_base = MLPBase(self_input_dim + msg_dim, msg_dim * max_children, hidden1,
                                hidden2)

    def forward(self, s, u, d):
        sud = torch.cat([s, u, d], dim=-1)
        qs = [getattr(self, "baseQ%d" % q)(sud) for q in range(1, self.num_q + 1)]
        down = F.normalize(self.msg_base(torch.tanh(torch.cat([s, d], dim=-1))), dim=-1)
        return qs, down


class ActorVanilla(nn.Module):
    """ActorVanilla (no messages): max_action * tanh(base(x))."""

    def __init__(self, state_dim, action_dim, max_action, hidden1=400, hidden2=300):
        super().__init__()
        self.max_action = max_action
        self.base = MLPBase(state_dim, action_dim, hidden1, hidden2)

    def forward(self, x):
        return self.max_action * torch.tanh(self.base(x))


class CriticVanilla(nn.Module):
    """CriticVanilla (no messages): Q_q = baseQ{q}([x, u])."""

    def __init__(self, state_dim, action_dim, hidden1=400, hidden2=300, num_q=2):
        super().__init__()
        self.num_q = num_q
        for q in range(1, num_q + 1):
            setattr(self, "baseQ%d" % q, MLPBase(state_dim + action_dim, 1, hidden1, hidden2))

    def forward(self, xu):
        return [getattr(self, "baseQ%d" % q)(xu) for q in range(1, self.num_q + 1)]


def check_parents(parents):
    """parents must be a tree in pre-order: parents[0] is -1 (or -2, flipped), 0 <= p[i] < i."""
    parents = [int(p) for p in parents]
    if not parents or parents[0] not in (-1, -2) or any(
            not 0 <= p < i for i, p in enumerate(parents) if i > 0):
        raise ValueError("parents %s is not a tree in pre-order (parents[0] -1 or -2, "
                         "0 <= parents[i] < i)" % (parents,))
    return parents


def graph_parents(parents, graph="morphology"):
    """The tree SMP passes messages along, from the robot's own (the reference's
    getGraphStructure): the tree itself, every limb a child of the torso (star; the reference's
    "tree"), or the chain 0-1-2-... (line). parents[0] is kept, so a flipped root stays flipped."""
    parents = check_parents(parents)
    if graph in ("star", "tree"):
        return parents[:1] + [0] * (len(parents) - 1)
    if graph == "line":
        return parents[:1] + list(range(len(parents) - 1))
    if graph == "morphology":
        return parents
    raise ValueError("graph must be morphology, star or line, not %r" % (graph,))


class _GraphPolicy(nn.Module):
    """What the actor and the critic share: the graph bookkeeping and the message slots."""

    def __init__(self, msg_dim, max_children, messages):
        super().__init__()
        if messages not in MESSAGES:
            raise ValueError("messages must be one of %s" % sorted(MESSAGES))
        self.messages = messages
        self.bu, self.td = MESSAGES[messages]
        self.msg_dim = msg_dim
        self.max_children = max_children

    def _graph(self, parents):
        parents = check_parents(parents)
        children = [[] for _ in parents]
        for i, p in enumerate(parents[1:], start=1):
            children[p].append(i)  # limb (index) order, as the reference's enumerate(parents)
        if (self.bu or self.td) and max(len(c) for c in children) > self.max_children:
            raise ValueError("a limb has %d children, over max_children %d"
                             % (max(len(c) for c in children), self.max_children))
        return parents, children

    def _down_slot(self, parents, node):
        """Which slice of its parent's top-down message limb `node` reads."""
        k = parents[:node].count(parents[node])  # its rank among its parent's children
        if parents[0] == -2 and node == 1:  # the reference's flipped walkers
            k = self.max_children - 1 - k
        return k

    def _child_messages(self, kids, up, like):
        """A limb's C child slots side by side: its children's up messages in limb order, then
        zeros for the slots no child fills."""
        zero = like.new_zeros(like.shape[0], self.msg_dim)
        return torch.cat([up[c] for c in kids] + [zero] * (self.max_children - len(kids)), dim=-1)

    def _parent_slice(self, parents, down, node, like):
        """The slice of its parent's top-down message that limb `node` reads; zeros at the root."""
        if parents[node] < 0:
            return like.new_zeros(like.shape[0], self.msg_dim)
        k = self._down_slot(parents, node)
        return down[parents[node]][:, k * self.msg_dim:(k + 1) * self.msg_dim]


class SmpActor(_GraphPolicy):
    """The reference's ActorGraphPolicy (disable_fold): state (B x L*S), parents (L) ->
    actions (B x L; B x L x O for O > 1), already max_action * tanh(.)."""

    def __init__(self, state_dim, action_dim=1, msg_dim=32, max_children=2, max_action=1.0,
                 messages="both_ways", up_hidden=64, hidden1=400, hidden2=300):
        super().__init__(msg_dim, max_children, messages)
        self.state_dim, self.action_dim, self.max_action = state_dim, action_dim, max_action
        if self.bu:
            up = (UpModule(state_dim, msg_dim, max_children, up_hidden) if self.td else
                  ActorUpAction(state_dim, msg_dim, max_children, action_dim, max_action,
                                up_hidden, hidden1, hidden2))
            self.sNet = nn.ModuleList([up])
        if self.td:
            # Both ways, a limb's own input to the top-down module is its up message.
            own = msg_dim if self.bu else state_dim
            self.actor = nn.ModuleList([ActorDownAction(own, action_dim, msg_dim, max_action,
                                                        max_children, hidden1, hidden2)])
        elif not self.bu:
            self.actor = nn.ModuleList([ActorVanilla(state_dim, action_dim, max_action,
                                                     hidden1, hidden2)])

    def forward(self, state, parents):
        parents, children = self._graph(parents)
        L, S = len(parents), self.state_dim
        if state.shape[-1] != L * S:
            raise ValueError("state has %d features per row, expected %d limbs * %d"
                             % (state.shape[-1], L, S))
        x = [state[:, i * S:(i + 1) * S] for i in range(L)]
        action = [None] * L
        up = [None] * L
        if self.bu:
            for node in reversed(range(L)):  # children first
                m = self._child_messages(children[node], up, x[node])
                if self.td:
                    up[node] = self.sNet[0](x[node], m)
                else:
                    up[node], action[node] = self.sNet[0](x[node], m)
        if self.td:
            down = [None] * L
            for node in range(L):  # root first
                own = up[node] if self.bu else x[node]
                d = self._parent_slice(parents, down, node, x[node])
                action[node], down[node] = self.actor[0](own, d)
        if not self.bu and not self.td:
            action = [self.actor[0](x[node]) for node in range(L)]
        out = torch.stack(action, dim=1)  # B x L x O
        return out[..., 0] if self.action_dim == 1 else out


class SmpCritic(_GraphPolicy):
    """The reference's CriticGraphPolicy (disable_fold): state (B x L*S), action (B x L),
    parents (L) -> a list of num_q tensors (B x L), each limb's Q_q, not summed over limbs.

    Bottom-up only, the reference has a bug: bottom_up_transmission assigns self.x1, self.x2
    (the per-limb lists) where it means self.x1[node], self.x2[node], so only the torso's Qs
    survive (the torso is computed last) and the torch.stack that follows runs over the batch
    rows instead of the limbs. This module does what the code evidently means, as the runtime
    does: every limb's Qs from its own sNet output, baseQ{q}([x, u | m])."""

    def __init__(self, state_dim, action_dim=1, msg_dim=32, max_children=2,
                 messages="both_ways", up_hidden=64, hidden1=400, hidden2=300, num_q=2):
        super().__init__(msg_dim, max_children, messages)
        if action_dim != 1:
            raise ValueError("the reference's critic takes one action per limb")
        self.state_dim, self.action_dim, self.num_q = state_dim, action_dim, num_q
        if self.bu:
            up = (UpModule(state_dim + action_dim, msg_dim, max_children, up_hidden) if self.td
                  else CriticUpAction(state_dim, action_dim, msg_dim, max_children, up_hidden,
                                      hidden1, hidden2, num_q))
            self.sNet = nn.ModuleList([up])
        if self.td:
            own = msg_dim if self.bu else state_dim
            self.critic = nn.ModuleList([CriticDownAction(own, action_dim, msg_dim, max_children,
                                                          hidden1, hidden2, num_q)])
        elif not self.bu:
            self.critic = nn.ModuleList([CriticVanilla(state_dim, action_dim, hidden1, hidden2,
                                                       num_q)])

    def forward(self, state, action, parents):
        parents, children = self._graph(parents)
        L, S = len(parents), self.state_dim
        if state.shape[-1] != L * S or action.shape[-1] != L:
            raise ValueError("state has %d features and action %d per row, expected %d limbs "
                             "* %d and %d" % (state.shape[-1], action.shape[-1], L, S, L))
        x = [state[:, i * S:(i + 1) * S] for i in range(L)]
        u = [action[:, i:i + 1] for i in range(L)]
        xu = [torch.cat([x[i], u[i]], dim=-1) for i in range(L)]
        qs = [None] * L
        up = [None] * L
        if self.bu:
            for node in reversed(range(L)):
                m = self._child_messages(children[node], up, x[node])
                if self.td:
                    up[node] = self.sNet[0](xu[node], m)
                else:
                    up[node], qs[node] = self.sNet[0](xu[node], m)
        if self.td:
            down = [None] * L
            for node in range(L):
                own = up[node] if self.bu else x[node]
                d = self._parent_slice(parents, down, node, x[node])
                qs[node], down[node] = self.critic[0](own, u[node], d)
        if not self.bu and not self.td:
            qs = [self.critic[0](xu[node]) for node in range(L)]
        return [torch.cat([qs[node][q] for node in range(L)], dim=-1) for q in range(self.num_q)]
