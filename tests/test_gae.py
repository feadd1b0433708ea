import pytest
import torch

from memnav.lit.gae import gae


def test_gae_by_hand():
    # one env, three steps, episode ends after step 1 (index 1)
    r = torch.tensor([[1.0], [0.0], [2.0]])
    v = torch.tensor([[0.5], [0.2], [0.1]])
    d = torch.tensor([[0.0], [1.0], [0.0]])
    last = torch.tensor([0.3])
    g, lam = 0.9, 0.8
    d2 = 2.0 + g * 0.3 - 0.1          # step 2 bootstraps from last_value
    d1 = 0.0 - 0.2                    # step 1 is terminal: no bootstrap
    d0 = 1.0 + g * 0.2 - 0.5
    a2, a1 = d2, d1                   # the advantage does not flow across the episode end
    a0 = d0 + g * lam * a1
    adv, ret = gae(r, v, d, last, g, lam)
    assert adv[:, 0].tolist() == pytest.approx([a0, a1, a2])
    assert ret[:, 0].tolist() == pytest.approx([a0 + 0.5, a1 + 0.2, a2 + 0.1])


def test_lambda_one_gives_discounted_returns():
    torch.manual_seed(0)
    r, v = torch.rand(5, 2), torch.rand(5, 2)
    d = torch.zeros(5, 2)
    last = torch.rand(2)
    _, ret = gae(r, v, d, last, gamma=0.9, lam=1.0)
    expected = last.clone()
    for t in reversed(range(5)):
        expected = r[t] + 0.9 * expected
        assert torch.allclose(ret[t], expected, atol=1e-6)


def test_lambda_zero_is_one_step_td():
    r, v = torch.tensor([[1.0, 2.0]]), torch.tensor([[0.5, 0.5]])
    adv, _ = gae(r, v, torch.tensor([[0.0, 1.0]]), torch.tensor([1.0, 1.0]), gamma=0.5, lam=0.0)
    assert adv.tolist() == [[1.0 + 0.5 - 0.5, 2.0 - 0.5]]
