import torch

from memnav.models.memory import MemoryBuffer, MemoryConfig, NoveltyMemory


def test_buffer_fifo_reset_and_masks():
    buf = MemoryBuffer(num_envs=2, capacity=3, dim=2)
    for k in range(5):  # env 0 writes 5 times, env 1 only on even steps
        buf.add(torch.tensor([[k, k], [10 + k, 10 + k]], dtype=torch.float),
                torch.tensor([True, k % 2 == 0]))
    assert buf.size().tolist() == [3, 3]
    assert sorted(buf.data[0, :, 0].tolist()) == [2.0, 3.0, 4.0]  # oldest two replaced
    assert sorted(buf.data[1, :, 0].tolist()) == [10.0, 12.0, 14.0]
    buf.reset(torch.tensor([True, False]))
    assert buf.size().tolist() == [0, 3]
    buf.add(torch.ones(2, 2), torch.tensor([True, False]))
    assert buf.size().tolist() == [1, 3] and buf.valid[0, 0]


class FakeReach(torch.nn.Module):
    """R = 1 when two 'panoramas' carry the same id (first pixel), else 0."""

    embed_dim = 4

    def embed(self, pano):
        ids = pano.reshape(len(pano), -1)[:, 0].long()
        return torch.nn.functional.one_hot(ids, self.embed_dim).float()

    def compare(self, query, memory):
        return (query.unsqueeze(1) * memory).sum(-1)


def _pano(ids):
    x = torch.zeros(len(ids), 1, 2, 2, 3, dtype=torch.uint8)
    x[:, 0, 0, 0, 0] = torch.tensor(ids, dtype=torch.uint8)
    return x


def test_novelty_threshold_and_episode_reset():
    mem = NoveltyMemory(FakeReach(), num_envs=2, config=MemoryConfig(episodic_capacity=3,
                                                                      long_term_capacity=4))
    no = torch.tensor([False, False])
    out = mem.step(_pano([1, 2]), episode_start=torch.tensor([True, True]))
    assert out["episodic_stored"].tolist() == [True, True]  # empty memory: everything is novel
    out = mem.step(_pano([1, 3]), episode_start=no)
    assert out["episodic_stored"].tolist() == [False, True]  # id 1 is already reachable
    assert out["episodic_score"].tolist() == [1.0, 0.0]
    assert mem.episodic.size().tolist() == [1, 2]
    # a new episode in env 0 clears its episodic memory but not the long-term one
    out = mem.step(_pano([1, 3]), episode_start=torch.tensor([True, False]),
                   scene_switch=no)
    assert out["episodic_stored"].tolist() == [True, False]
    assert out["long_term_stored"].tolist() == [False, False]  # both seen in this scene
    assert mem.long_term.size().tolist() == [1, 2]
    # a scene switch clears long-term memory
    out = mem.step(_pano([1, 2]), episode_start=no, scene_switch=torch.tensor([True, False]))
    assert out["long_term_stored"].tolist() == [True, False]
    data, valid, kind = mem.contents()
    assert data.shape == (2, 7, 4) and valid.shape == kind.shape == (2, 7)
    assert kind[0, :3].eq(0).all() and kind[0, 3:].eq(1).all()


def test_frozen_network_gets_no_gradients():
    from memnav.models.reachability import ReachabilityNet

    net = ReachabilityNet("small", "group", hidden=32)
    mem = NoveltyMemory(net, num_envs=2)
    assert not any(p.requires_grad for p in net.parameters()) and not net.training
    x = torch.randint(0, 256, (2, 4, 32, 32, 3), dtype=torch.uint8)
    out = mem.step(x, torch.tensor([True, True]))
    assert out["embedding"].shape == (2, net.embed_dim) and not out["embedding"].requires_grad
    assert out["episodic_stored"].all()
