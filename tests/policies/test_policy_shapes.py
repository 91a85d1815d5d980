"""Shapes of every network for the LEEPS group sizes, and the student's recurrence semantics."""
import pytest
import torch

from leeps_drake.policies.actor_critic import PolicyConfig, TeacherActorCritic
from leeps_drake.policies.adaptation import AdaptationConfig, AdaptationModule
from leeps_drake.policies.depth_backbone import DepthBackbone, DepthBackboneConfig
from leeps_drake.policies.encoders import EncoderConfig
from leeps_drake.policies.estimator import Estimator, EstimatorConfig
from leeps_drake.policies.student import StudentPolicy

# Placeholder LEEPS sizes; the real ones come from the env's obs_sizes.
HISTORY = 10
DEPTH_HW = (58, 87)
SIZES = {"proprio": 51, "priv": 9, "scan": 208, "apex": 27, "factors": 16,
         "history": HISTORY * 51, "depth": DEPTH_HW[0] * DEPTH_HW[1]}
N, A = 3, 12


def random_obs(sizes, *lead):
    g = torch.Generator().manual_seed(0)
    return {k: torch.randn(*lead, n, generator=g) for k, n in sizes.items()}


@pytest.fixture(scope="module")
def modules():
    torch.manual_seed(0)
    ac = TeacherActorCritic(SIZES, A, PolicyConfig())
    est = Estimator(SIZES, EstimatorConfig())
    adapt = AdaptationModule(SIZES, ac.factor_encoder.latent_size, AdaptationConfig())
    depth_cfg = DepthBackboneConfig(image_height=DEPTH_HW[0], image_width=DEPTH_HW[1])
    student = StudentPolicy(ac, SIZES, depth_cfg, adaptation=adapt, estimator=est)
    return ac, est, adapt, student


def test_teacher_shapes(modules):
    ac, _, _, _ = modules
    obs = random_obs(SIZES, N)
    assert ac.latent_sizes() == {"y": 32, "h": 16, "z": 20}
    assert ac.actor_input_size == 51 + 9 + 32 + 16 + 20
    actions, log_prob, mean, std = ac.act(obs)
    assert actions.shape == mean.shape == std.shape == (N, A)
    assert log_prob.shape == (N,)
    assert torch.allclose(std, torch.ones(N, A))  # init_noise_std = 1
    assert ac.act_inference(obs).shape == (N, A)
    assert ac.value(obs).shape == (N,)
    ev = ac.evaluate(obs, actions)
    assert ev.log_prob.shape == ev.entropy.shape == ev.value.shape == (N,)
    assert torch.allclose(ev.log_prob, log_prob)
    assert ac.encode_factors(obs).shape == (N, 20)
    assert ac.encode_perception(obs).shape == (N, 48)


def test_min_noise_std_floors_the_action_std():
    """Below the floor the std is the floor and PPO's gradient on log_std is zero; above it
    the learned std is untouched."""
    torch.manual_seed(0)
    ac = TeacherActorCritic(SIZES, A, PolicyConfig(init_noise_std=0.1, min_noise_std=0.2))
    obs = random_obs(SIZES, N)
    std = ac.act(obs)[3]
    assert torch.allclose(std, torch.full((N, A), 0.2))
    ev = ac.evaluate(obs, torch.zeros(N, A))
    ev.log_prob.sum().backward()
    assert torch.count_nonzero(ac.log_std.grad) == 0
    above = TeacherActorCritic(SIZES, A, PolicyConfig(init_noise_std=0.3, min_noise_std=0.2))
    assert torch.allclose(above.act(obs)[3], torch.full((N, A), 0.3))
    with pytest.raises(ValueError, match="min_noise_std"):
        TeacherActorCritic(SIZES, A, PolicyConfig(min_noise_std=-0.1))


def test_floored_std_still_rises_and_is_projected_back():
    """At the floor, a step that raises the std raises it above the floor; a step that lowers
    it goes below, and floor_log_std_ brings log_std back to the floor."""
    import math
    ac = TeacherActorCritic(SIZES, A, PolicyConfig(init_noise_std=0.2, min_noise_std=0.2))
    opt = torch.optim.SGD([ac.log_std], lr=0.1)
    floor = math.log(0.2)
    for sign in (-1.0, 1.0):  # maximize the std, then minimize it
        opt.zero_grad()
        (sign * ac.action_std().sum()).backward()
        opt.step()
        ac.floor_log_std_()
        if sign < 0:
            assert bool((ac.log_std > floor + 1e-3).all())
        else:
            assert torch.allclose(ac.log_std, torch.full((A,), floor))
    for _ in range(3):  # from the floor, further downward steps stay at the floor
        opt.zero_grad()
        ac.action_std().sum().backward()
        opt.step()
        ac.floor_log_std_()
    assert torch.allclose(ac.log_std.detach(), torch.full((A,), floor))


def test_overrides_replace_the_true_inputs(modules):
    ac, _, _, _ = modules
    obs = random_obs(SIZES, N)
    priv, z = torch.zeros(N, 9), torch.zeros(N, 20)
    obs_zero_priv = dict(obs, priv=priv)
    assert torch.equal(ac.actor_input(obs, priv=priv), ac.actor_input(obs_zero_priv))
    x = ac.actor_input(obs, z=z)
    assert torch.equal(x[:, -20:], z)


def test_estimator_and_adaptation_shapes(modules):
    ac, est, adapt, _ = modules
    obs = random_obs(SIZES, N)
    assert est(obs).shape == (N, 9)
    assert est.loss(obs).ndim == 0
    assert adapt(obs).shape == (N, 20)
    mlp_kind = AdaptationModule(SIZES, 20, AdaptationConfig(kind="mlp"))
    assert mlp_kind(obs).shape == (N, 20)


def test_depth_backbone_and_student_shapes(modules):
    _, _, _, student = modules
    obs = random_obs(SIZES, N)
    hidden = student.initial_hidden(N)
    assert hidden.shape == (1, N, 128)
    latent, hidden2 = student.depth_backbone(obs, hidden)
    assert latent.shape == (N, 48) and hidden2.shape == (1, N, 128)
    actions, hidden3 = student(obs, hidden)
    assert actions.shape == (N, A) and hidden3.shape == (1, N, 128)
    assert student.input_groups == ["depth", "history", "proprio"]
    T = 4
    seq = random_obs({g: SIZES[g] for g in student.input_groups}, T, N)
    acts, h_end = student.forward_sequence(seq, hidden, torch.zeros(T, N, dtype=torch.bool))
    assert acts.shape == (T, N, A) and h_end.shape == (1, N, 128)


def test_student_sequence_equals_stepping_with_resets(modules):
    """forward_sequence == step by step, zeroing the GRU state after a done."""
    _, _, _, student = modules
    T = 3
    seq = random_obs({g: SIZES[g] for g in student.input_groups}, T, N)
    dones = torch.zeros(T, N, dtype=torch.bool)
    dones[0, 1] = True  # env 1's episode ends at step 0
    hidden0 = torch.randn(1, N, 128)
    with torch.no_grad():
        acts, _ = student.forward_sequence(seq, hidden0, dones)
        h = hidden0
        for t in range(T):
            a, h = student({g: x[t] for g, x in seq.items()}, h)
            torch.testing.assert_close(acts[t], a, rtol=1e-5, atol=1e-5)
            h = h * (~dones[t]).float().view(1, -1, 1)


def test_held_depth_frames_pass_the_cnn_once_with_the_same_outputs_and_gradients(modules):
    """Frames held over steps (10 Hz frames at 50 Hz) run through the CNN once per distinct
    frame; the window's actions and every gradient are as with each step's frame its own."""
    _, _, _, student = modules
    bb = student.depth_backbone
    T = 12
    seq = random_obs({g: SIZES[g] for g in student.input_groups}, T, N)
    # Env i holds frame (t + i) // 4; env 0 gets a fresh frame at step 6 inside a hold.
    held = (torch.arange(T).unsqueeze(1) + torch.arange(N)) // 4
    seq["depth"] = seq["depth"][held.clamp(max=T - 1), torch.arange(N)]
    seq["depth"][6, 0] = torch.rand(SIZES["depth"])
    dones = torch.zeros(T, N, dtype=torch.bool)
    dones[5, 0] = True
    hidden0 = torch.randn(1, N, 128)
    cnn_rows = []
    hook = bb.cnn.register_forward_hook(lambda m, i, o: cnn_rows.append(len(o)))
    try:
        acts, _ = student.forward_sequence(seq, hidden0, dones)
    finally:
        hook.remove()
    distinct = N + int((seq["depth"][1:] != seq["depth"][:-1]).any(-1).sum())
    assert cnn_rows == [distinct] and distinct < T * N // 2
    acts.square().sum().backward()
    grads = [p.grad.clone() for p in bb.parameters()]
    student.zero_grad()
    h, step_acts = hidden0, []
    for t in range(T):  # every step's frame through the CNN
        a, h = student({g: x[t] for g, x in seq.items()}, h)
        step_acts.append(a)
        h = h * (~dones[t]).float().view(1, -1, 1)
    torch.stack(step_acts).square().sum().backward()
    torch.testing.assert_close(acts, torch.stack(step_acts), rtol=1e-5, atol=1e-5)
    for g, p in zip(grads, bb.parameters()):
        torch.testing.assert_close(g, p.grad, rtol=1e-4, atol=1e-6)
    student.zero_grad()


def test_held_frames_rerun_the_cnn_only_for_changed_frames_with_the_same_latents(modules):
    from leeps_drake.policies.depth_backbone import HeldFrames
    _, _, _, student = modules
    bb = student.depth_backbone
    frames, rows = HeldFrames(bb), []
    hook = bb.cnn.register_forward_hook(lambda m, i, o: rows.append(len(o)))
    depth = torch.rand(N, SIZES["depth"])
    try:
        with torch.inference_mode():
            for t in range(6):
                if t in (2, 4):
                    depth = depth.clone()
                    depth[t % N] = torch.rand(SIZES["depth"])  # one env's new frame
                latents = frames(depth).clone()
                rows_now = len(rows)
                torch.testing.assert_close(latents, bb.image_latents(depth), rtol=0, atol=1e-6)
                del rows[rows_now:]  # the reference call above is not HeldFrames'
    finally:
        hook.remove()
    assert rows == [N, 1, 1]  # a full batch first, then only the env whose frame changed


def test_student_actor_starts_as_teacher_copy(modules):
    ac, _, _, student = modules
    for p_t, p_s in zip(ac.actor.parameters(), student.actor.parameters()):
        assert torch.equal(p_t, p_s) and p_t.data_ptr() != p_s.data_ptr()


def test_missing_group_error_names_known_groups():
    sizes = {"proprio": 4, "priv": 2}
    with pytest.raises(ValueError, match=r"'scan'.*\['priv', 'proprio'\]"):
        TeacherActorCritic(sizes, 2, PolicyConfig())
    off = EncoderConfig(enabled=False)
    ac = TeacherActorCritic(sizes, 2, PolicyConfig(scan_encoder=off, apex_encoder=off,
                                                   factor_encoder=off,
                                                   critic_groups=["proprio", "priv"]))
    assert ac.latent_sizes() == {}


def test_depth_size_mismatch_is_an_error():
    with pytest.raises(ValueError, match="58 x 87"):
        DepthBackbone({"depth": 100, "proprio": 4}, 8, DepthBackboneConfig())
