import torch

from memnav.models.goal_cache import GoalCache


def test_goal_cache_recomputes_only_changed_rows():
    seen = []

    def fn(goal):  # one row per goal; records how many goals it was asked for
        seen.append(len(goal))
        return goal.float().flatten(1).sum(1, keepdim=True) * 2

    cache = GoalCache(fn)
    goals = torch.randint(0, 255, (3, 2, 4, 4, 3), dtype=torch.uint8)
    first = cache(goals)
    assert seen == [3] and torch.equal(first, fn(goals))
    seen.clear()
    assert torch.equal(cache(goals.clone()), first) and seen == []  # same goals: no call
    goals[1] = 0  # in place: the cache keeps its own copy, so it still sees the change
    value = cache(goals)
    assert seen == [1] and torch.equal(value, fn(goals))
    assert first[1].item() != 0 and value[1].item() == 0  # earlier callers keep theirs
    seen.clear()
    cache(goals[:2])  # another batch size: every row again
    assert seen == [2]
    cache.reset()
    seen.clear()
    cache(goals[:2])
    assert seen == [2]


def test_a_changed_stamp_recomputes_every_row():
    from memnav.models.goal_cache import weights_stamp

    net = torch.nn.Linear(4, 2)
    cache = GoalCache(net, lambda: weights_stamp(net))
    goals = torch.randn(3, 4)
    before = cache(goals)
    assert torch.equal(cache(goals), before)
    stamps = [weights_stamp(net)]
    for foreach in (False, True):  # an optimiser step, either implementation
        opt = torch.optim.Adam(net.parameters(), lr=0.1, foreach=foreach)
        net(goals).sum().backward()
        opt.step()
        stamps.append(weights_stamp(net))
        with torch.no_grad():
            assert torch.allclose(cache(goals), net(goals))
    net.load_state_dict({k: v + 1 for k, v in net.state_dict().items()})
    stamps.append(weights_stamp(net))
    with torch.no_grad():
        assert torch.allclose(cache(goals), net(goals))
    assert len(set(stamps)) == len(stamps)
    stale = GoalCache(net)  # without a stamp the cache keeps the values it computed
    first = stale(goals).detach().clone()
    with torch.no_grad():
        net.weight.add_(1.0)
        assert torch.equal(stale(goals), first) and not torch.allclose(first, net(goals))
