from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from ex2_gym.curiosity_model import (
    Curiosity,
    CuriosityConfig,
    ForwardModel,
    RandomFeatures,
    RepeatPenalty,
    dynamics_loss,
    forward_loss,
    inverse_loss,
    surprisal,
)


def test_forward_loss_and_surprisal_by_hand():
    pred = torch.tensor([[1.0, 2.0], [0.0, 0.0]])
    true = torch.tensor([[0.0, 0.0], [3.0, 4.0]])
    # ½‖·‖²: ½(1 + 4) = 2.5 and ½(9 + 16) = 12.5
    np.testing.assert_allclose(surprisal(pred, true, eta=1.0).numpy(), [2.5, 12.5])
    np.testing.assert_allclose(surprisal(pred, true, eta=0.2).numpy(), [0.5, 2.5], rtol=1e-6)
    assert float(forward_loss(pred, true)) == pytest.approx(7.5)


def test_inverse_loss_is_cross_entropy_by_hand():
    logits = torch.tensor([[0.0, math.log(3.0), 0.0]])  # softmax = (1/5, 3/5, 1/5)
    assert float(inverse_loss(logits, torch.tensor([1]))) == pytest.approx(-math.log(0.6))
    assert float(inverse_loss(logits, torch.tensor([0]))) == pytest.approx(-math.log(0.2))


def test_joint_dynamics_objective_weights():
    # Eq. 8: (1 − β) L_I + β L_F, β weighing the forward loss
    assert float(dynamics_loss(torch.tensor(2.0), torch.tensor(10.0), beta=0.2)) == pytest.approx(1.6 + 2.0)
    cfg = CuriosityConfig()
    assert (cfg.lam, cfg.beta, cfg.penalty, cfg.penalty_after) == (0.1, 0.2, 0.01, 5)


def test_penalty_starts_at_the_fifth_repeat_and_resets():
    p = RepeatPenalty(n_envs=2, penalty=0.01, after=5)
    got = [p(np.array([0, t % 2])).tolist() for t in range(7)]
    assert [g[0] for g in got] == [0, 0, 0, 0, 0.01, 0.01, 0.01]
    assert all(g[1] == 0 for g in got)
    assert p(np.array([1, 0]))[0] == 0  # a different action breaks the run
    for _ in range(4):
        p(np.array([1, 0]))
    assert p(np.array([1, 0]), dones=np.array([True, False]))[0] == 0.01
    assert p(np.array([1, 0]))[0] == 0  # a new episode starts a new run


def test_random_features_are_fixed_seeded_and_512d():
    a, b = RandomFeatures(seed=3), RandomFeatures(seed=3)
    obs = torch.randint(0, 256, (4, 8, 84, 84), dtype=torch.uint8)
    fa, fb = a(obs), b(obs)
    assert fa.shape == (4, 512)
    torch.testing.assert_close(fa, fb)
    assert not torch.allclose(RandomFeatures(seed=4)(obs), fa)
    assert all(not p.requires_grad for p in a.parameters())
    a.train()
    assert not a.training


def test_update_reduces_the_forward_error_and_leaves_phi_alone():
    torch.manual_seed(0)
    cur = Curiosity(CuriosityConfig(learning_rate=1e-3))
    obs = torch.randint(0, 256, (64, 8, 84, 84), dtype=torch.uint8)
    phi = cur.features(obs)
    act = torch.randint(0, 3, (64,))
    nxt = cur.features(torch.roll(obs, 1, dims=0))
    before = cur.reward(phi, act, nxt).mean()
    w = [p.clone() for p in cur.phi.parameters()]
    for _ in range(20):
        cur.update(phi, act, nxt, epochs=1, batch_size=64)
    assert cur.reward(phi, act, nxt).mean() < 0.5 * before
    assert all(torch.equal(a, b) for a, b in zip(w, cur.phi.parameters()))


def test_forward_model_uses_the_action():
    f = ForwardModel()
    phi = torch.zeros(2, 512)
    out = f(phi, torch.tensor([0, 2]))
    assert not torch.allclose(out[0], out[1])


def _curious_venv(use_penalty: bool):
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv

    import ex2_gym  # noqa: F401
    from baselines.curiosity_reward import CuriosityVecEnv
    from ex2_gym.wrappers import paper_preprocessing

    def make():
        return paper_preprocessing(gym.make("ExploreExplain-v0", scene="test/03", width=84, height=84,
                                            max_episode_steps=20))

    torch.manual_seed(0)
    venv = CuriosityVecEnv(DummyVecEnv([make, make]), Curiosity(), n_steps=8, epochs=1,
                           use_penalty=use_penalty)
    venv.seed(0)
    venv.reset()
    return venv


def test_vec_env_wrapper_rewards_trains_and_penalises():
    with_p, without = _curious_venv(True), _curious_venv(False)
    for t in range(24):
        a = np.array([1, 1])  # always turning left: penalised from the 5th step of each episode
        _, r1, d1, i1 = with_p.step(a)
        _, r0, d0, i0 = without.step(a)
        assert d1.any() == (t == 19) and np.array_equal(d0, d1)
        assert all(x["surprisal"] >= 0 for x in i1)
        step_in_episode = t if t < 20 else t - 20
        # Eq. 9 on the raw r_t, then the whole reward is scaled by the normaliser
        expected = 0.01 / with_p.normaliser.std if step_in_episode >= 4 else 0.0
        np.testing.assert_allclose(r0 - r1, expected, rtol=1e-4, atol=1e-5 * np.abs(r0).max())
        np.testing.assert_allclose(r0, [i["surprisal"] / without.normaliser.std for i in i0], rtol=1e-5)
    assert with_p.last_losses["forward_loss"] > 0 and with_p.last_losses["inverse_loss"] > 0


def test_observation_statistics_normalise_what_phi_reads():
    phi = RandomFeatures(seed=0)
    rng = np.random.default_rng(0)
    obs = rng.integers(100, 140, (32, 8, 84, 84), dtype=np.uint8)
    raw = phi(torch.as_tensor(obs))
    phi.set_statistics(obs)
    normed = phi(torch.as_tensor(obs))
    assert bool(phi.normalised) and not torch.allclose(raw, normed)
    x = (torch.as_tensor(obs).float() - phi.obs_mean) / phi.obs_std
    assert abs(float(x.mean())) < 1e-3 and float(x.std()) == pytest.approx(1.0, rel=0.05)
    again = RandomFeatures(seed=0)
    again.load_state_dict(phi.state_dict())  # the statistics travel with the weights
    torch.testing.assert_close(again(torch.as_tensor(obs)), normed)


def test_ema_normaliser_forgets_the_first_rollouts():
    from baselines.curiosity_reward import ReturnNormaliser

    ema, running = ReturnNormaliser("ema", decay=0.99), ReturnNormaliser("running")
    for _ in range(200):
        big = np.random.default_rng(0).normal(0, 10.0, 8)
        ema.update(big)
        running.update(big)
    for k in range(2000):
        small = np.random.default_rng(k).normal(0, 1.0, 8)
        ema.update(small)
        running.update(small)
    assert ema.std == pytest.approx(1.0, rel=0.2) and running.std > 2.0
    restored = ReturnNormaliser("ema", decay=0.99)
    restored.load_state_dict(ema.state_dict())
    assert restored.std == ema.std
    with pytest.raises(ValueError, match="'ema' or 'running'"):
        ReturnNormaliser("median")


def test_warm_up_calibrates_eta_to_the_papers_scale():
    from ex2_gym.curiosity_model import PAPER_RANDOM_STEP_SURPRISAL

    venv = _curious_venv(True)
    stats = venv.warm_up(16, epochs=1)
    assert stats["transitions"] == 32 and bool(venv.curiosity.phi.normalised)
    assert stats["eta"] == pytest.approx(PAPER_RANDOM_STEP_SURPRISAL / stats["surprisal_eta1"])
    assert venv.normaliser.std > 0


def test_policy_history_shows_the_run_length_the_penalty_counts():
    import gymnasium as gym

    import ex2_gym  # noqa: F401
    from ex2_gym.wrappers import PENALTY_HISTORY, PolicyInputs, paper_preprocessing, policy_state

    env = PolicyInputs(paper_preprocessing(gym.make("ExploreExplain-v0", scene="test/03", width=84, height=84)),
                       history=PENALTY_HISTORY)
    obs, _ = env.reset(seed=0)
    assert obs["state"].shape == (16,) and not obs["state"].any()
    actions = [2, 0, 1, 1, 1, 1]
    penalty = RepeatPenalty(n_envs=1, after=PENALTY_HISTORY)
    for t, a in enumerate(actions):
        obs, _, _, _, info = env.step(a)
        # the same vector the evaluation agent builds from its own actions
        np.testing.assert_array_equal(obs["state"], policy_state(actions[:t + 1], info["collision"], PENALTY_HISTORY))
        penalised_next = penalty(np.array([a]))[0] == 0 and penalty._run[0] == PENALTY_HISTORY - 1
        one_hots = obs["state"][:-1].reshape(PENALTY_HISTORY, 3)
        run = next((k for k in range(PENALTY_HISTORY) if one_hots[k].argmax() != a or not one_hots[k].any()),
                   PENALTY_HISTORY)
        assert one_hots[0, a] == 1 and (run == PENALTY_HISTORY - 1) == penalised_next
    # a single action keeps the four-value layout of the image+state checkpoints
    np.testing.assert_array_equal(policy_state(2, True), [0, 0, 1, 1])


def test_novelty_bonus_variant_decays_with_visits_and_restarts_each_episode():
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv

    import ex2_gym  # noqa: F401
    from baselines.curiosity_reward import CuriosityVecEnv
    from ex2_gym.wrappers import paper_preprocessing

    def make():
        return paper_preprocessing(gym.make("ExploreExplain-v0", scene="test/03", width=84, height=84,
                                            max_episode_steps=6))

    cfg = CuriosityConfig(novelty_bonus=0.02)
    venv = CuriosityVecEnv(DummyVecEnv([make]), Curiosity(cfg), n_steps=64, epochs=1, use_penalty=False)
    plain = CuriosityVecEnv(DummyVecEnv([make]), Curiosity(CuriosityConfig()), n_steps=64, epochs=1,
                            use_penalty=False)
    for v in (venv, plain):
        v.seed(0)
        v.reset()
    for t in range(8):  # turning in place: the same cell every step
        _, r, done, info = venv.step(np.array([1]))
        _, r0, _, info0 = plain.step(np.array([1]))
        visit = t + 1 if t < 6 else t - 5
        bonus = (r[0] - info[0]["surprisal"] / venv.normaliser.std) * venv.normaliser.std
        assert bonus == pytest.approx(0.02 / np.sqrt(visit), rel=1e-3), (t, bonus)
    assert CuriosityConfig().novelty_bonus == 0.0  # the paper's agents have none


def test_the_reference_scorer_loads_without_the_trainer():
    """Scoring a run needs the frozen networks only: building the reference surprisal model
    must not import stable-baselines3 (the PPO glue lives in ``baselines.curiosity_reward``)."""
    import subprocess
    import sys

    code = ("import sys\nfrom ex2_gym.metrics.surprisal import ReferenceSurprisal\nReferenceSurprisal()\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('stable_baselines3', 'baselines')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
