"""Recurrent actor-critic with attention over memory (paper §IV-B, Fig. 2).

Current observation: every view through the shared encoder, concatenated, a fully connected
layer, then a 2-layer LSTM also fed an embedding of the previous action -> w_obs. Goal: the
same encoder with its views summed -> w_goal. w_joint = [w_obs, w_goal]. Without memory the
actor and critic read w_joint. With memory, z^0 = Linear(w_joint) attends over the memory
vectors through N layers of multi-head attention + feed-forward (masks hide empty slots; a
learned null slot keeps attention defined when memory is empty), and the heads read
[w_joint, z^N]. A learned type embedding tells episodic from long-term slots.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import torch
from torch import nn

from memnav.models.encoder import PanoramaEncoder


@dataclass(frozen=True)
class PolicyConfig:
    """Policy sizes (paper defaults where the paper gives them)."""

    backbone: str = "resnet18"
    """Per-view encoder: 'resnet18' (paper) or 'small' (CPU)."""
    norm: str = "group"
    """GroupNorm: BatchNorm statistics drift between acting and updating in RL."""
    views: int = 4
    hidden: int = 512
    """Size of the fully connected layer and of the LSTM."""
    lstm_layers: int = 2
    num_actions: int = 4
    action_embed: int = 32
    freeze_encoder: bool = False
    """Keep the per-view encoder fixed (e.g. stage 1's g): no gradients, eval-mode norms."""
    head_hidden: int = 512
    """Hidden width of the actor and critic heads (0: linear heads). A linear head over
    cat(w_obs, w_goal) adds a goal term to the logits but cannot compare the observation
    with the goal ("am I there?"); one hidden layer can."""
    stop_bias: float = 0.0
    """Initial bias of the STOP logit (action 0); negative values make an untrained policy
    stop less often, so early episodes explore instead of ending after a few steps."""
    goal_score: bool = False
    """Also read R(x_t, goal), the frozen stage-1 reachability of the goal from the current
    observation, in the LSTM input and the heads (not in the paper: an "am I there?" cue for
    short CPU budgets, where the policy cannot learn that comparison from reward in time)."""
    goal_bearing: bool = False
    """Also read a frozen goal-bearing network's prediction of where the goal lies (cos and
    sin of its bearing, distance / 3 m; ``memnav.models.bearing``), after R(x_t, goal) in the
    same input (not in the paper: stage 1's features hold little of the goal's direction).
    """
    goal_near: bool = False
    """Also read a frozen near-goal detector's probability that the goal is within the
    success radius (``memnav.models.near_goal``), after the bearing in the same input (not in
    the paper: a sharper "am I there?" than the bearing network's distance)."""
    view_similarity: bool = False
    """Also read the cosine similarities of every current view's features with every goal
    view's (``views**2`` numbers), in the LSTM input and the heads (not in the paper: which
    view looks like the goal is where to go, and summing the goal's views loses that)."""
    goal_fusion: bool = False
    """Also feed the LSTM the goal (an FC layer over its views' features) and a learned
    match of every current view with every goal view (a shared FC layer over the product of
    their normalised features), not in the paper: the paper joins the goal only after the
    LSTM, so the recurrent state cannot carry where the goal was seen."""
    aux_outputs: int = 0
    """Outputs of an auxiliary head over the heads' input (``aux``; 0: none), trained by a
    supervised loss (``PPOConfig.aux_coef``) and never read by the actor."""
    memory: bool = False
    """Attend over memory (episodic and, if given, long-term slots)."""
    memory_dim: int = 512
    """Size of stored memory embeddings (the stage-1 g output)."""
    attention_layers: int = 4
    heads: int = 4
    d_model: int = 256

    @property
    def goal_signals(self) -> int:
        """Numbers in the ``goal_score`` input: R(x_t, goal), the bearing network's 3, then
        the near-goal detector's probability."""
        return int(self.goal_score) + 3 * int(self.goal_bearing) + int(self.goal_near)


PACK_AFTER = 8
"""Stretches between episode starts above which a sequence's LSTM runs packed (one call for
every episode's stretch) rather than one call per stretch: on a CPU the packed call costs
more than oneDNN's unpacked ones for a few long stretches, less for many short ones."""

PAIR_FEATURES = 16
"""Features per (current view, goal view) pair of ``PolicyConfig.goal_fusion``."""


class SlotTable(NamedTuple):
    """Memory as distinct slots and, per step, which of them it holds: a training batch holds
    a slot at every step after it was written, so its keys and values are computed once per
    slot rather than once per step (``MemoryAttention``)."""

    emb: torch.Tensor
    """``(U, M)`` the distinct slots' embeddings."""
    kind: torch.Tensor
    """``(U,)`` long: 0 episodic, 1 long-term."""
    index: torch.Tensor
    """``([T,] B, S)`` long: the row of ``emb`` in each slot."""
    valid: torch.Tensor
    """``([T,] B, S)`` bool: the slot is filled."""


class MemoryAttention(nn.Module):
    """N layers of (multi-head attention over memory -> feed-forward), post-norm residuals.

    The memory is the keys' and values' input at every layer, so each layer projects each
    distinct slot once and gathers; the parameters are ``nn.MultiheadAttention``'s."""

    def __init__(self, d_model: int, heads: int, layers: int, memory_dim: int, types: int = 2):
        super().__init__()
        self.kv = nn.Linear(memory_dim, d_model)
        self.type_embed = nn.Embedding(types, d_model)
        self.null = nn.Parameter(torch.zeros(1, 1, d_model))  # always-valid slot
        self.attn = nn.ModuleList(nn.MultiheadAttention(d_model, heads, batch_first=True)
                                  for _ in range(layers))
        self.ff = nn.ModuleList(nn.Sequential(nn.Linear(d_model, 2 * d_model), nn.ReLU(),
                                              nn.Linear(2 * d_model, d_model))
                                for _ in range(layers))
        self.n1 = nn.ModuleList(nn.LayerNorm(d_model) for _ in range(layers))
        self.n2 = nn.ModuleList(nn.LayerNorm(d_model) for _ in range(layers))

    def forward(self, z: torch.Tensor, memory: torch.Tensor | SlotTable,
                valid: torch.Tensor | None = None, kind: torch.Tensor | None = None
                ) -> tuple[torch.Tensor, torch.Tensor]:
        """``z`` (B, d) and either memory (B, S, M) with valid (B, S) bool and kind (B, S)
        long, or a ``SlotTable`` with ``(B, S)`` index and valid ->
        (z^N (B, d), attention weights of the last layer over the S slots (B, S))."""
        shared = isinstance(memory, SlotTable)
        if not shared:
            b, s = valid.shape
            index = torch.arange(b * s, device=z.device).view(b, s)
            memory = SlotTable(memory.reshape(b * s, -1), kind.reshape(-1), index, valid)
        b, u, d = z.shape[0], memory.emb.shape[0], z.shape[1]
        rows = self.kv(memory.emb) + self.type_embed(memory.kind)
        rows = torch.cat([rows, self.null[0]])  # the null slot is row u, first in every step
        index = torch.cat([torch.full((b, 1), u, dtype=torch.long, device=z.device),
                           memory.index], 1)
        pad = torch.cat([torch.zeros(b, 1, dtype=torch.bool, device=z.device),
                         ~memory.valid], 1)
        q, weights = z, None
        for attn, ff, n1, n2 in zip(self.attn, self.ff, self.n1, self.n2):
            out, weights = _attend(attn, q, rows, index, pad, shared)
            q = n1(q + out)
            q = n2(q + ff(q))
        return q, weights[:, 1:]


def _attend(attn: nn.MultiheadAttention, q: torch.Tensor, rows: torch.Tensor,
            index: torch.Tensor, pad: torch.Tensor, shared: bool
            ) -> tuple[torch.Tensor, torch.Tensor]:
    """``attn(q, kv, kv, key_padding_mask=pad)`` for one query per step, ``kv = rows[index]``,
    projecting each row once. ``shared``: the steps share rows (a ``SlotTable``), so every
    query is scored against every row by one matrix product and the weights are scattered
    back onto the rows (dense products beat gathering (B, S, d) keys and values on a CPU).
    Returns the output (B, d) and head-averaged weights (B, S)."""
    b, d, h = q.shape[0], q.shape[1], attn.num_heads
    wq, wk, wv = attn.in_proj_weight.chunk(3)
    bq, bk, bv = attn.in_proj_bias.chunk(3)
    qh = nn.functional.linear(q, wq, bq).view(b, h, d // h) * (d // h) ** -0.5
    k = nn.functional.linear(rows, wk, bk).view(-1, h, d // h)
    v = nn.functional.linear(rows, wv, bv).view(-1, h, d // h)
    if shared:
        at = index[:, None, :].expand(b, h, index.shape[1])
        every = torch.einsum("bhe,uhe->bhu", qh, k)
        p = torch.softmax(every.gather(2, at).masked_fill(pad[:, None, :], float("-inf")), -1)
        mixed = torch.einsum("bhu,uhe->bhe", torch.zeros_like(every).scatter_add(2, at, p), v)
    else:
        k, v = k[index], v[index]  # (B, S, h, e)
        p = torch.softmax(torch.einsum("bhe,bshe->bhs", qh, k)
                          .masked_fill(pad[:, None, :], float("-inf")), -1)
        mixed = torch.einsum("bhs,bshe->bhe", p, v)
    return attn.out_proj(mixed.reshape(b, d)), p.mean(1)


class ActorCritic(nn.Module):
    """Args: ``config`` (PolicyConfig)."""

    def __init__(self, config: PolicyConfig | None = None):
        super().__init__()
        c = self.config = config or PolicyConfig()
        self.encoder = PanoramaEncoder(c.backbone, c.norm, aggregation="none", views=c.views)
        if c.freeze_encoder:  # no gradients, and a BatchNorm keeps its statistics from the start
            self.encoder.requires_grad_(False).eval()
        d = self.encoder.out_dim
        self.obs_fc = nn.Sequential(nn.Linear(c.views * d, c.hidden), nn.ReLU())
        self.prev_action = nn.Embedding(c.num_actions + 1, c.action_embed)  # +1: "no action"
        score = c.goal_signals + (c.views ** 2 if c.view_similarity else 0)
        fusion = 0
        if c.goal_fusion:
            self.goal_fc = nn.Sequential(nn.Linear(c.views * d, c.hidden), nn.ReLU())
            self.pair_fc = nn.Sequential(nn.Linear(d, PAIR_FEATURES), nn.ReLU())
            fusion = c.hidden + c.views ** 2 * PAIR_FEATURES
        self.lstm = nn.LSTM(c.hidden + c.action_embed + score + fusion, c.hidden,
                            c.lstm_layers)
        joint = c.hidden + d + score
        self.attention = None
        if c.memory:
            self.z0 = nn.Linear(joint, c.d_model)
            self.attention = MemoryAttention(c.d_model, c.heads, c.attention_layers, c.memory_dim)
            joint += c.d_model
        def head(out: int) -> nn.Module:
            if not c.head_hidden:
                return nn.Linear(joint, out)
            return nn.Sequential(nn.Linear(joint, c.head_hidden), nn.ReLU(),
                                 nn.Linear(c.head_hidden, out))

        self.actor, self.critic = head(c.num_actions), head(1)
        self.aux = head(c.aux_outputs) if c.aux_outputs else None
        # small last-layer actor weights: the untrained policy is near uniform (besides
        # stop_bias), its first actions independent of random features (CleanRL's 0.01 gain)
        last = self.actor[-1] if c.head_hidden else self.actor
        nn.init.orthogonal_(last.weight, gain=0.01)
        nn.init.zeros_(last.bias)
        with torch.no_grad():
            last.bias[0] = c.stop_bias

    def train(self, mode: bool = True) -> "ActorCritic":
        super().train(mode)
        if self.config.freeze_encoder:
            self.encoder.eval()  # a frozen BatchNorm keeps its stage-1 statistics
        return self

    def initial_state(self, batch: int, device=None) -> tuple[torch.Tensor, torch.Tensor]:
        c = self.config
        z = torch.zeros(c.lstm_layers, batch, c.hidden, device=device)
        return z, z.clone()

    def _fuse(self, goal_feats: torch.Tensor, a: torch.Tensor, g: torch.Tensor
              ) -> list[torch.Tensor]:
        """The goal's embedding and the view-by-view match ``(N, V*V*PAIR_FEATURES)`` of the
        unit view features ``a`` and goal features ``g``."""
        # unit vectors' products are ~1/D per entry: scaled by D, the FC sees O(1) inputs
        pairs = a.unsqueeze(2) * g.unsqueeze(1) * a.shape[-1]
        return [self.goal_fc(goal_feats.flatten(1)), self.pair_fc(pairs).flatten(1)]

    def encode_views(self, pano: torch.Tensor) -> torch.Tensor:
        """Per-view features ``(B, V, D)`` of panoramas ``(B, V, ...)`` (no gradient into a
        frozen encoder)."""
        with torch.set_grad_enabled(torch.is_grad_enabled() and not self.config.freeze_encoder):
            return self.encoder(pano)

    def batch_statistics(self) -> bool:
        """Whether the encoder normalises by its batch's statistics (a BatchNorm in training
        mode): then what else is in a batch changes each panorama's features."""
        return any(isinstance(m, nn.modules.batchnorm._BatchNorm) and m.training
                   for m in self.encoder.modules())

    def _encode_pair(self, rgb: torch.Tensor, goal: torch.Tensor
                     ) -> tuple[torch.Tensor, torch.Tensor]:
        """Per-view features ``(T * B, V, D)`` of sequences of panoramas and goals ``(T, B,
        V, ...)``. A goal is fixed for an episode, so each distinct run of a goal in an env's
        column is encoded once (and its gradient is the sum over the steps that read it),
        in the same encoder call as the observations. With batch statistics every panorama
        goes through, each kind on its own, as the features depend on the batch."""
        t, b = rgb.shape[:2]
        if self.batch_statistics() or rgb.dtype != goal.dtype:
            return self.encode_views(rgb.flatten(0, 1)), self.encode_views(goal.flatten(0, 1))
        changed = torch.ones(t, b, dtype=torch.bool, device=goal.device)
        if t > 1:
            changed[1:] = (goal[1:] != goal[:-1]).flatten(2).any(2)
        flat = changed.flatten()
        unique = goal.flatten(0, 1)[flat]  # t-major: row k is the k-th change
        both = self.encode_views(torch.cat([rgb.flatten(0, 1), unique]))
        feats, distinct = both[:t * b], both[t * b:]
        if bool(flat.all()):
            return feats, distinct
        # each step reads its column's latest change: ranks grow with t, so a running max
        rank = torch.where(changed, flat.long().cumsum(0).view(t, b) - 1, -1)
        return feats, distinct[torch.cummax(rank, 0).values.flatten()]

    def _recur(self, x: torch.Tensor, state: tuple[torch.Tensor, torch.Tensor],
               not_done: torch.Tensor) -> tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor]]:
        """The LSTM over ``x`` ``(T, B, F)`` from ``state``, its state zeroed where
        ``not_done`` is 0 (an episode starts): the outputs ``(T, B, hidden)`` and the state
        after the last step. Between two steps where an episode starts (in any env) the masks
        are all 1, so one LSTM call runs the whole stretch; with more than ``PACK_AFTER``
        such stretches, every episode's stretch becomes one sequence of a single packed call
        (habitat-lab's packing from the dones), its first in a column starting from
        ``state``, the others from zeros. Both are the step-by-step recurrence."""
        t, b = not_done.shape
        h, c = state
        cuts = (torch.nonzero((not_done[1:] == 0).any(1)).flatten() + 1).tolist()
        if len(cuts) < PACK_AFTER:
            outs = []
            for a, e in zip([0] + cuts, cuts + [t]):
                mask = not_done[a].view(1, b, 1)  # zero the state where an episode starts
                out, (h, c) = self.lstm(x[a:e], (h * mask, c * mask))
                outs.append(out)
            return torch.cat(outs), (h, c)
        start = not_done == 0
        start[0] = True
        col, first = torch.nonzero(start.T, as_tuple=True)  # the stretches, column by column
        n = col.numel()
        ends = torch.full_like(first, t)
        ends[:-1] = torch.where(col[1:] == col[:-1], first[1:], t)
        lengths = ends - first
        seg = (start.T.flatten().long().cumsum(0) - 1).view(b, t).T  # (T, B): its stretch
        pos = torch.arange(t, device=x.device).view(t, 1) - first[seg]  # step in the stretch
        longest = int(lengths.max())
        padded = x.new_zeros(longest, n, x.shape[-1])
        padded[pos, seg] = x
        keep = ((first == 0) * not_done[0, col]).view(1, n, 1)  # the carried state, or zeros
        packed = nn.utils.rnn.pack_padded_sequence(padded, lengths.cpu(), enforce_sorted=False)
        out, (h, c) = self.lstm(packed, (h[:, col] * keep, c[:, col] * keep))
        out = nn.utils.rnn.pad_packed_sequence(out, total_length=longest)[0]
        last = seg[-1]  # each column's last stretch ends at the last step
        return out[pos, seg], (h[:, last], c[:, last])

    def forward(self, rgb, goal, prev_action, state, not_done, memory=None, goal_score=None,
                return_joint: bool = False, features=None):
        """One step per env, or a sequence (leading T dimension) for the PPO update.

        Args:
            rgb, goal: uint8 panoramas ``([T,] B, V, H, W, 3)``.
            prev_action: ``([T,] B)`` long, ``num_actions`` meaning none (episode start).
            state: LSTM (h, c) at the first step, each ``(layers, B, hidden)``.
            not_done: ``([T,] B)`` float, 0 where an episode starts (resets the LSTM).
            memory: optional (embeddings ``([T,] B, S, M)``, valid ``([T,] B, S)``,
                kind ``([T,] B, S)``) as stored at act time, or the same as a ``SlotTable``.
            goal_score: ``([T,] B)`` R(x_t, goal) in [0, 1] (policies with ``goal_score``),
                or ``([T,] B, K)`` with ``K = config.goal_signals`` (R first, if read, then
                the goal-bearing network's outputs).
            return_joint: also return the heads' input ``([T,] B, J)`` (for ``aux``).
            features: optional per-view features of ``rgb`` and ``goal`` (``encode_views``),
                each ``([T,] B, V, D)``, used instead of encoding them again (a frozen
                encoder without augmentation gives the same features at act and update time).
        Returns: logits ``([T,] B, A)``, values ``([T,] B)``, new state, attention weights
        ``([T,] B, S)`` or None (and the heads' input if ``return_joint``).
        """
        seq = rgb.dim() == 6
        k = self.config.goal_signals
        if k and goal_score is None:
            raise ValueError("this policy reads R(x_t, goal) or the goal's bearing: pass "
                             "goal_score")
        if not seq:
            rgb, goal, prev_action, not_done = (x.unsqueeze(0) for x in (rgb, goal, prev_action,
                                                                          not_done))
            if goal_score is not None:
                goal_score = goal_score.unsqueeze(0)
            if isinstance(memory, SlotTable):
                memory = memory._replace(index=memory.index.unsqueeze(0),
                                         valid=memory.valid.unsqueeze(0))
            elif memory is not None:
                memory = tuple(m.unsqueeze(0) for m in memory)
            if features is not None:
                features = tuple(f.unsqueeze(0) for f in features)
        t, b = rgb.shape[:2]
        if features is None:
            feats, goal_feats = self._encode_pair(rgb, goal)
        else:
            feats, goal_feats = (f.flatten(0, 1) for f in features)
        w_in, w_goal = self.obs_fc(feats.flatten(1)), goal_feats.sum(1)
        parts = [w_in, self.prev_action(prev_action.flatten())]
        score = [] if not k else [goal_score.reshape(t * b, k).float()]
        if self.config.view_similarity or self.config.goal_fusion:
            a, g = (nn.functional.normalize(f, dim=-1) for f in (feats, goal_feats))
        if self.config.view_similarity:
            score.append(torch.einsum("nvd,nwd->nvw", a, g).flatten(1))
        if self.config.goal_fusion:
            parts += self._fuse(goal_feats, a, g)
        x = torch.cat(parts + score, -1).view(t, b, -1)
        out, (h, c) = self._recur(x, state, not_done)
        w_obs = out.flatten(0, 1)
        joint = torch.cat([w_obs, w_goal] + score, -1)
        weights = None
        if self.attention is not None:
            if memory is None:
                raise ValueError("this policy attends over memory: pass memory=(emb, valid, kind)")
            if isinstance(memory, SlotTable):
                slots = memory._replace(index=memory.index.flatten(0, 1),
                                        valid=memory.valid.flatten(0, 1))
                z, weights = self.attention(self.z0(joint), slots)
            else:
                emb, valid, kind = (m.flatten(0, 1) for m in memory)
                z, weights = self.attention(self.z0(joint), emb, valid, kind)
            joint = torch.cat([joint, z], -1)
            weights = weights.view(t, b, -1)
        logits = self.actor(joint).view(t, b, -1)
        values = self.critic(joint).view(t, b)
        joint = joint.view(t, b, -1)
        if not seq:
            logits, values, joint = logits[0], values[0], joint[0]
            weights = None if weights is None else weights[0]
        if return_joint:
            return logits, values, (h, c), weights, joint
        return logits, values, (h, c), weights
