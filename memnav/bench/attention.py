"""Memory attention on an imitation batch: ``MemoryAttention`` over a ``SlotTable`` against
``nn.MultiheadAttention`` over the gathered slots (the floor, the paper's layers as PyTorch
computes them), forward + backward, alternating rounds in one run.

A batch of ``steps`` queries (T x B steps of whole episodes) over ``slots`` slots each, drawn
from ``distinct`` distinct memory frames: an imitation batch of 32 episodes of <= 100 steps
holds each written frame at every later step, ~1,300 distinct among 3,200 x 20 slots.
"""

from __future__ import annotations

import datetime as _dt
import platform

import torch

from memnav.bench.report import alternating, report
from memnav.models.policy import MemoryAttention, PolicyConfig, SlotTable


def multihead_reference(m: MemoryAttention, z: torch.Tensor, memory: torch.Tensor,
                        valid: torch.Tensor, kind: torch.Tensor
                        ) -> tuple[torch.Tensor, torch.Tensor]:
    """``m``'s layers computed by ``nn.MultiheadAttention`` over ``memory`` (B, S, M) as
    given: the reference ``MemoryAttention`` must equal."""
    b = z.shape[0]
    kv = torch.cat([m.null.expand(b, 1, -1), m.kv(memory) + m.type_embed(kind)], 1)
    pad = torch.cat([torch.zeros(b, 1, dtype=torch.bool, device=z.device), ~valid], 1)
    q = z.unsqueeze(1)
    for attn, ff, n1, n2 in zip(m.attn, m.ff, m.n1, m.n2):
        out, weights = attn(q, kv, kv, key_padding_mask=pad, need_weights=True)
        q = n1(q + out)
        q = n2(q + ff(q))
    return q.squeeze(1), weights.squeeze(1)[:, 1:]


def _forward_backward(fn) -> None:
    out, w = fn()
    (out.sum() + w.sum()).backward()


def run(args) -> dict:
    c = PolicyConfig()
    torch.manual_seed(0)
    m = MemoryAttention(c.d_model, c.heads, c.attention_layers, c.memory_dim)
    n, s, u = args.steps, args.slots, args.distinct
    table = SlotTable(torch.randn(u, c.memory_dim), torch.randint(0, 2, (u,)),
                      torch.randint(0, u, (n, s)), torch.rand(n, s) < 0.7)
    emb, kind = table.emb[table.index], table.kind[table.index]
    z = torch.randn(n, c.d_model, requires_grad=True)
    ours = lambda: m(z, table)  # noqa: E731
    floor = lambda: multihead_reference(m, z, emb, table.valid, kind)  # noqa: E731
    times, best = alternating({"slot_table": lambda: _forward_backward(ours),
                               "multihead": lambda: _forward_backward(floor)}, args.rounds)
    result = {"date": _dt.date.today().isoformat(), "machine": platform.node(),
              "torch_threads": torch.get_num_threads(), "steps": n, "slots": s, "distinct": u,
              "d_model": c.d_model, "layers": c.attention_layers, "seconds": times,
              "best_seconds": best, "speedup": best["multihead"] / best["slot_table"]}
    rows = [("batch", f"{n} steps x {s} slots, {u} distinct, d_model {c.d_model}, "
                      f"{c.attention_layers} layers"),
            ("nn.MultiheadAttention, gathered slots (floor)", f"{best['multihead']:.3f} s"),
            ("MemoryAttention over the SlotTable", f"{best['slot_table']:.3f} s"),
            ("speedup", f"{result['speedup']:.2f}x")]
    report(rows, result, args.json)
    return result
