"""GAE and time-out bootstrapping against a hand computation; the minibatch generator."""
import torch

from training.storage import RolloutStorage, bootstrap_time_outs, compute_gae

GAMMA, LAM = 0.9, 0.8


def test_gae_matches_hand_computation_with_time_out_and_terminal():
    # env 0 times out at t = 1; env 1 terminates at t = 0 (no bootstrap).
    raw_rewards = torch.tensor([[1.0, 0.0], [2.0, -1.0], [3.0, 1.0]])
    values = torch.tensor([[0.5, 0.2], [1.0, 0.4], [1.5, 0.6]])
    dones = torch.tensor([[False, True], [True, False], [False, False]])
    time_outs = torch.tensor([[False, False], [True, False], [False, False]])
    last_values = torch.tensor([2.0, 1.0])
    rewards = torch.stack([bootstrap_time_outs(raw_rewards[t], values[t], time_outs[t], GAMMA)
                           for t in range(3)])
    assert torch.allclose(rewards[1], torch.tensor([2.0 + 0.9 * 1.0, -1.0]))

    returns, adv = compute_gae(rewards, values, dones, last_values, GAMMA, LAM)
    # env 0: A2 = 3 + .9*2 - 1.5 = 3.3; A1 = 2.9 - 1 = 1.9 (done); A0 = 1 + .9*1 - .5 + .72*1.9
    # env 1: A2 = 1 + .9*1 - .6 = 1.3; A1 = -1 + .9*.6 - .4 + .72*1.3 = 0.076; A0 = -0.2 (done)
    expected_adv = torch.tensor([[2.768, -0.2], [1.9, 0.076], [3.3, 1.3]])
    torch.testing.assert_close(adv, expected_adv)
    torch.testing.assert_close(returns, expected_adv + values)


def test_storage_minibatches_cover_the_rollout_once_per_epoch():
    T, N = 4, 6
    storage = RolloutStorage(N, T, {"proprio": 2}, 1, {"z": 3})
    for t in range(T):
        index = torch.arange(N, dtype=torch.float32) + 100 * t
        storage.add({"proprio": index[:, None].repeat(1, 2)}, index[:, None], index, index,
                    index[:, None], index[:, None], index, torch.zeros(N, dtype=torch.bool),
                    overrides={"z": index[:, None].repeat(1, 3)})
    storage.compute_returns(torch.zeros(N), GAMMA, LAM)
    torch.manual_seed(0)
    batches = list(storage.mini_batches(num_mini_batches=3, num_epochs=2))
    assert len(batches) == 6
    for epoch in range(2):
        seen = torch.cat([b.actions[:, 0] for b in batches[3 * epoch:3 * epoch + 3]])
        assert sorted(seen.tolist()) == sorted((torch.arange(N) + 100 * torch.arange(T)[:, None])
                                               .flatten().float().tolist())
    b = batches[0]
    assert torch.equal(b.obs["proprio"][:, 0], b.actions[:, 0])  # rows stay aligned
    assert torch.equal(b.overrides["z"][:, 0], b.actions[:, 0])
    storage.clear()
    assert storage.step == 0 and not storage.active_overrides
