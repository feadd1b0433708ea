import pytest
import torch

from memnav.bench.attention import multihead_reference
from memnav.models import policy
from memnav.models.policy import ActorCritic, MemoryAttention, PolicyConfig, SlotTable

SMALL = dict(backbone="small", hidden=64, action_embed=8, memory_dim=16, d_model=32,
             attention_layers=2, heads=4)


def _batch(t=None, b=3, s=5, seed=0):
    g = torch.Generator().manual_seed(seed)
    lead = (b,) if t is None else (t, b)
    pano = lambda: torch.randint(0, 256, lead + (4, 32, 32, 3), dtype=torch.uint8, generator=g)  # noqa
    memory = (torch.randn(lead + (s, 16), generator=g), torch.rand(lead + (s,), generator=g) < 0.6,
              torch.randint(0, 2, lead + (s,), generator=g))
    return pano(), pano(), torch.randint(0, 5, lead, generator=g), torch.ones(lead), memory


def test_shapes_with_and_without_memory():
    for memory in (False, True):
        net = ActorCritic(PolicyConfig(**SMALL, memory=memory)).eval()
        rgb, goal, prev, nd, mem = _batch()
        logits, values, (h, c), w = net(rgb, goal, prev, net.initial_state(3), nd,
                                        mem if memory else None)
        assert logits.shape == (3, 4) and values.shape == (3,) and h.shape == (2, 3, 64)
        assert (w is not None) == memory and (not memory or w.shape == (3, 5))


def test_masked_slots_have_no_effect():
    net = ActorCritic(PolicyConfig(**SMALL, memory=True)).eval()
    rgb, goal, prev, nd, (emb, valid, kind) = _batch()
    state = net.initial_state(3)
    with torch.no_grad():
        a = net(rgb, goal, prev, state, nd, (emb, valid, kind))
        garbage = torch.where(valid.unsqueeze(-1), emb, torch.randn_like(emb) * 100)
        b = net(rgb, goal, prev, state, nd, (garbage, valid, kind))
        empty = net(rgb, goal, prev, state, nd, (emb, torch.zeros_like(valid), kind))
    assert torch.allclose(a[0], b[0], atol=1e-5) and torch.allclose(a[1], b[1], atol=1e-5)
    assert torch.isfinite(empty[0]).all()  # an empty memory is fine (null slot)
    assert torch.all(a[3][~valid] == 0)


def test_attention_over_a_slot_table_equals_multihead_attention_over_the_slots():
    """Projecting each distinct slot once and gathering is ``nn.MultiheadAttention`` over
    the gathered slots, in value and gradient (the same parameters: checkpoints carry over)."""
    torch.manual_seed(0)
    m = MemoryAttention(d_model=32, heads=4, layers=3, memory_dim=16)
    b, s, u = 7, 5, 6
    table = SlotTable(torch.randn(u, 16), torch.randint(0, 2, (u,)), torch.randint(0, u, (b, s)),
                      torch.rand(b, s) < 0.6)
    table.valid[0] = False  # an empty memory: only the null slot
    z = torch.randn(b, 32, requires_grad=True)
    emb, kind = table.emb[table.index], table.kind[table.index]
    ref, ref_w = multihead_reference(m, z, emb, table.valid, kind)
    (ref.sum() + ref_w.sum()).backward()
    ref_grads = [z.grad.clone()] + [q.grad.clone() for q in m.parameters()]
    for args in ((table,), (emb, table.valid, kind)):  # a table, and dense slots
        z.grad = None
        m.zero_grad()
        out, w = m(z, *args)
        assert torch.allclose(out, ref, atol=1e-5) and torch.allclose(w, ref_w, atol=1e-6)
        (out.sum() + w.sum()).backward()
        for g, r in zip([z.grad] + [q.grad for q in m.parameters()], ref_grads):
            assert torch.allclose(g, r, atol=1e-5)
    assert torch.all(w[~table.valid] == 0) and torch.allclose(w[0], torch.zeros(s))


@pytest.mark.parametrize("pack_after", [1, 100])  # packed, and one call per stretch
def test_sequence_recompute_equals_step_by_step(pack_after, monkeypatch):
    monkeypatch.setattr(policy, "PACK_AFTER", pack_after)
    torch.manual_seed(0)
    net = ActorCritic(PolicyConfig(**SMALL, memory=True)).eval()
    t, b = 9, 3
    rgb, goal, prev, nd, mem = _batch(t=t, b=b)
    # episode starts: env 0 at 0 and 3, env 1 at 2 and 3, env 2 at 8 (the sequence is run in
    # stretches between them: 0-1, 2, 3-7, 8)
    for k, i in ((0, 0), (3, 0), (2, 1), (3, 1), (8, 2)):
        nd[k, i] = 0.0
    state0 = (torch.randn(2, b, 64), torch.randn(2, b, 64))
    with torch.no_grad():
        seq_logits, seq_values, seq_state, _ = net(rgb, goal, prev, state0, nd, mem)
        state, logits, values = state0, [], []
        for k in range(t):
            lg, v, state, _ = net(rgb[k], goal[k], prev[k], state, nd[k], tuple(m[k] for m in mem))
            logits.append(lg)
            values.append(v)
    assert torch.allclose(seq_logits, torch.stack(logits), atol=1e-5)
    assert torch.allclose(seq_values, torch.stack(values), atol=1e-5)
    for x, y in zip(seq_state, state):
        assert torch.allclose(x, y, atol=1e-5)
    # and the same gradients (the sequence runs as packed stretches, one LSTM call)
    grads = []
    for whole in (True, False):
        net.zero_grad()
        if whole:
            out = net(rgb, goal, prev, state0, nd, mem)[:2]
        else:
            state, out = state0, ([], [])
            for k in range(t):
                lg, v, state, _ = net(rgb[k], goal[k], prev[k], state, nd[k],
                                      tuple(m[k] for m in mem))
                out[0].append(lg)
                out[1].append(v)
            out = tuple(torch.stack(o) for o in out)
        (out[0].square().sum() + out[1].sum()).backward()
        grads.append([q.grad.clone() for q in net.lstm.parameters()])
    for x, y in zip(*grads):
        assert torch.allclose(x, y, rtol=1e-4, atol=1e-6)


def test_episode_start_resets_the_lstm():
    net = ActorCritic(PolicyConfig(**SMALL)).eval()
    rgb, goal, prev, _, _ = _batch(b=2)
    random_state = (torch.randn(2, 2, 64), torch.randn(2, 2, 64))
    with torch.no_grad():
        a = net(rgb, goal, prev, random_state, torch.zeros(2))
        b = net(rgb, goal, prev, net.initial_state(2), torch.ones(2))
    assert torch.allclose(a[0], b[0], atol=1e-6)


def test_stop_bias_sets_the_initial_stop_probability():
    import math

    for bias in (0.0, -2.5):
        net = ActorCritic(PolicyConfig(**SMALL, stop_bias=bias)).eval()
        rgb, goal, prev, nd, _ = _batch(b=8)
        logits, *_ = net(rgb, goal, prev, net.initial_state(8), nd, None)
        p_stop = torch.softmax(logits, -1)[:, 0]
        # near-zero actor weights: the logits are the biases, so p = e^b / (e^b + 3)
        expected = math.exp(bias) / (math.exp(bias) + 3)
        assert torch.allclose(p_stop, torch.full_like(p_stop, expected), atol=0.02), p_stop


def test_goal_score_is_read_and_required():
    import pytest

    torch.manual_seed(0)
    net = ActorCritic(PolicyConfig(**SMALL, goal_score=True)).eval()
    rgb, goal, prev, nd, _ = _batch(t=3, b=2)
    state = net.initial_state(2)
    with torch.no_grad():
        near = net(rgb, goal, prev, state, nd, None, torch.full((3, 2), 0.95))
        far = net(rgb, goal, prev, state, nd, None, torch.full((3, 2), 0.05))
        step = net(rgb[0], goal[0], prev[0], state, nd[0], None, torch.full((2,), 0.95))
    assert not torch.allclose(near[1], far[1])  # the critic reads the score
    assert torch.allclose(step[1], near[1][0], atol=1e-6)  # one step = first step of a sequence
    with pytest.raises(ValueError, match="goal_score"):
        net(rgb, goal, prev, state, nd)


def test_each_run_of_a_goal_is_encoded_once_with_the_same_features_and_gradients():
    """A sequence's goals go through the encoder once per run (an episode's fixed goal in one
    env's column), in the observations' call; features and gradients are those of encoding
    every step's goal."""
    torch.manual_seed(0)
    net = ActorCritic(PolicyConfig(**SMALL))
    t, b = 7, 3
    rgb, _, prev, nd, _ = _batch(t=t, b=b)
    g = _batch(t=3, b=b, seed=1)[0]
    runs = [0, 0, 1, 1, 1, 2, 0]  # a column may come back to an earlier goal: a new run
    goal = torch.stack([g[k] for k in runs])
    goal[2, 1] = g[0, 1]  # env 1 keeps its first goal one step longer
    calls = []
    net.encoder.register_forward_hook(lambda m, i, o: calls.append(len(i[0])))
    state = net.initial_state(b)
    grads = {}
    for dedup in (True, False):
        net.zero_grad()
        calls.clear()
        if dedup:
            out = net(rgb, goal, prev, state, nd)
        else:  # every step's goal, as given features
            feats = tuple(net.encode_views(x.flatten(0, 1)).view(t, b, 4, -1) for x in (rgb, goal))
            out = net(rgb, goal, prev, state, nd, features=feats)
        (out[0].square().sum() + out[1].sum()).backward()
        grads[dedup] = out[0].detach(), [q.grad.clone() for q in net.parameters()], list(calls)
    (la, ga, ca), (lb, gb, cb) = grads[True], grads[False]
    assert ca == [t * b + 4 * b]  # one call: 21 observations and 4 runs per column
    assert cb == [t * b, t * b]
    assert torch.allclose(la, lb, atol=1e-5)
    for x, y in zip(ga, gb):
        assert torch.allclose(x, y, rtol=1e-4, atol=1e-6)
