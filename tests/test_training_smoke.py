"""The training and comparison scripts run end to end with tiny budgets."""

from __future__ import annotations

import json
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]  # on sys.path through pytest's `pythonpath`

pytest.importorskip("stable_baselines3")

TINY = [
    "--total-timesteps",
    "512",
    "--n-envs",
    "2",
    "--eval-freq",
    "256",
    "--eval-episodes",
    "1",
    "--checkpoint-freq",
    "512",
    "--no-progress-bar",
    "--threads",
    "1",
]


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    from training import train

    out = tmp_path_factory.mktemp("runs")
    ppo = ["--hp", "n_steps=128", "--hp", "batch_size=64", "--hp", "n_epochs=1"]
    first = train.main(
        ["--algo", "ppo", "--env", "hopper_env/Balance-v0", "--run-dir", str(out), *TINY, *ppo]
    )
    return {
        "ppo": first,
        # --env is ignored: a resumed run keeps the task of the run it continues; a
        # hyperparameter given again overrides the run's.
        "resumed": train.main(
            [
                "--resume",
                str(first),
                "--env",
                "hopper_env/Hop-v0",
                "--hp",
                "learning_rate=1.5e-4",
                "--run-dir",
                str(out),
                *TINY,
            ]
        ),
        "dagger": train.main(
            [
                "--algo",
                "ppo",
                "--env",
                "hopper_env/Balance-v0",
                "--dagger",
                "2",
                "--hp",
                # DART noise on the expert's actions, half the envs following it after the
                # first iteration, fits by a number of minibatch steps.
                "dagger={steps: 60, epochs: 2, batch: 64, lr: 1.0e-3, noise: [0.0, 0.1], mix: 0.5, "
                "updates: 5}",
                "--run-dir",
                str(out),
                *TINY,
                *ppo,
            ]
        ),
        "sac": train.main(
            [
                "--algo",
                "sac",
                "--env",
                "hopper_env/Balance-v0",
                "--run-dir",
                str(out),
                *TINY,
                "--hp",
                "learning_starts=100",
                "--hp",
                "buffer_size=1000",
            ]
        ),
        # Hop-v1's residual recipe on the robust controller, actions held for 2 periods,
        # its two updates both in the critic warm-up (one hop length: the robust
        # controller plans each length once).
        "residual": train.main(
            [
                "--algo",
                "ppo",
                "--env",
                "hopper_env/Hop-v1",
                "--residual",
                "0.3",
                "--residual-base",
                "robust",
                "--residual-hold",
                "2",
                "--critic-warmup",
                "2",
                "--hp",
                "env_kwargs={mu: [0.3, 0.8], mass_factor: [0.9, 1.1], hop_range: [0.5, 0.5]}",
                "--run-dir",
                str(out),
                *TINY,
                *ppo,
            ]
        ),
        # Hop-v1 from the analytic controller's hops as reference motions (one target).
        "imitation": train.main(
            [
                "--algo",
                "ppo",
                "--env",
                "hopper_env/Hop-v1",
                "--hp",
                "imitation={targets: [0.5], every: 100, weight: 0.1, start_prob: 0.5, terminate: 0.5}",
                "--run-dir",
                str(out),
                *TINY,
                *ppo,
            ]
        ),
        # The pure-RL Balance-v1 recipe of ppo.yml: linear actor, trained at 100 Hz.
        "balance_v1": train.main(
            ["--algo", "ppo", "--env", "hopper_env/Balance-v1", "--run-dir", str(out), *TINY, *ppo]
        ),
        # The robust Balance recipe's wrappers: the policy observes its errors' integrals
        # and its measurements low-pass filtered, its torque scaled by a mass estimate,
        # trained under a mass-factor range.
        "integral": train.main(
            [
                "--algo",
                "ppo",
                "--env",
                "hopper_env/Balance-v1",
                "--run-name",
                "Balance-v1_ppo_integral_0",
                "--hp",
                "error_integral={bound: 0.5, window: 0.2}",
                "--hp",
                "obs_filter={time_constant: 0.02}",
                "--hp",
                "mass_adapt={prior: 0.02}",
                "--hp",
                "env_kwargs={control_rate: 100, mass_factor: [0.8, 1.2]}",
                "--run-dir",
                str(out),
                *TINY,
                *ppo,
            ]
        ),
    }


def test_training_runs_write_a_reproducible_run_folder(runs: dict[str, Path]) -> None:
    for algo, run in runs.items():
        cfg = yaml.safe_load((run / "config.yaml").read_text())
        assert cfg["args"]["seed"] == 0 and cfg["hyperparams"]["total_timesteps"] == 512, algo
        assert (run / "final_model.zip").exists(), algo
        assert list((run / "tb").iterdir()), f"{algo}: no TensorBoard logs"
        assert (run / "eval" / "evaluations.npz").exists(), algo
        assert list((run / "checkpoints").glob("*.zip")), algo
        timing = json.loads((run / "timing.json").read_text())
        assert timing["env_steps"] >= 512 and 0 < timing["env_share"] < 1, algo
    assert (runs["ppo"] / "vecnormalize.pkl").exists()
    # Every run evaluates its initial policy and keeps the checkpoint with the best
    # evaluation success rate, with its own normalisation statistics.
    for algo, run in runs.items():
        best = json.loads((run / "best" / "best.json").read_text())
        assert (run / "best" / "model.zip").exists() and 0.0 <= best["success"] <= 1.0, algo
    assert (runs["ppo"] / "best" / "vecnormalize.pkl").exists()
    # --resume continues the step count of the run it starts from.
    from stable_baselines3 import PPO

    resumed = yaml.safe_load((runs["resumed"] / "config.yaml").read_text())
    assert resumed["args"]["resume"] == str(runs["ppo"]) and resumed["args"]["env"] == "hopper_env/Balance-v0"
    continued = PPO.load(runs["resumed"] / "final_model.zip")
    assert continued.num_timesteps >= 1024
    assert continued.learning_rate == resumed["hyperparams"]["learning_rate"] == 1.5e-4
    assert PPO.load(runs["ppo"] / "final_model.zip").learning_rate == 3e-4
    # --dagger: one record per iteration, the aggregated data set growing by 2 envs x 60 steps.
    stats = json.loads((runs["dagger"] / "dagger.json").read_text())
    assert [s["samples"] for s in stats] == [120, 240]
    assert all(s["loss"] < 1.0 for s in stats)
    assert json.loads((runs["dagger"] / "timing.json").read_text())["dagger_time_s"] > 0
    residual = yaml.safe_load((runs["residual"] / "config.yaml").read_text())["args"]
    assert (residual["residual"], residual["residual_base"], residual["residual_hold"]) == (0.3, "robust", 2)
    # --critic-warmup: through the warm-up (here the whole run) the actor is the zero
    # residual it started as, its log-std at the initial value.
    res = PPO.load(runs["residual"] / "final_model.zip")
    assert res.observation_space.shape == (17,)
    assert not res.policy.action_net.weight.detach().any() and not res.policy.action_net.bias.detach().any()
    assert float(res.policy.log_std.detach()[0]) == -4.0  # log_std_init of ppo.yml's Hop-v1
    # Balance-v1: the actor is linear (no hidden layer), the critic is not; it trains at
    # 100 Hz and validates (picks its checkpoint) at the task's own 250 Hz.
    v1 = PPO.load(runs["balance_v1"] / "final_model.zip")
    assert v1.observation_space.shape == (16,)
    assert len(v1.policy.mlp_extractor.policy_net) == 0 and len(v1.policy.mlp_extractor.value_net) > 0
    hp = yaml.safe_load((runs["balance_v1"] / "config.yaml").read_text())["hyperparams"]
    assert hp["env_kwargs"] == {"control_rate": 100} and hp["eval_env_kwargs"] == {}
    # Each module of the package is imported under its one name.
    assert "training.imitate" in sys.modules and "imitate" not in sys.modules


def test_dagger_returns_bootstrap_time_limits_but_not_falls() -> None:
    from training.imitate import discounted_returns

    r = np.ones((4, 3))
    done = np.zeros((4, 3), bool)
    trunc = np.zeros((4, 3), bool)
    done[2, 0] = True  # env 0 falls at step 2
    done[1, 1] = trunc[1, 1] = True  # env 1 hits the time limit at step 1
    g = discounted_returns(r, done, trunc, 0.5)
    assert g[:, 0].tolist() == [1.75, 1.5, 1.0, 2.0]  # a fall ends the sum
    assert g[:, 1].tolist() == [2.0, 2.0, 2.0, 2.0]  # a time-out is worth r / (1 - gamma)
    assert g[:, 2].tolist() == [2.0, 2.0, 2.0, 2.0]  # so is the end of the rollout


@pytest.mark.parametrize(
    "flag",
    [
        ["--residual-gate", "0.3"],
        ["--residual-hold", "4"],
        ["--residual-base", "robust"],
        ["--residual-phase"],
    ],
)
def test_residual_options_without_a_residual_are_refused(flag: list[str], tmp_path: Path) -> None:
    from training import train

    with pytest.raises(SystemExit, match="add --residual SCALE"):
        train.main(["--env", "hopper_env/Hop-v1", *flag, "--run-dir", str(tmp_path), *TINY])
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--residual", "0.1", "--hp", "error_integral={bound: 1.0}"], "cannot be combined with --residual"),
        (["--residual", "0.1", "--hp", "obs_filter={time_constant: 1}"], "cannot be combined with"),
        (["--residual", "0.1", "--hp", "mass_adapt={}"], "mass_adapt is for a policy acting alone"),
        (["--hp", "freeze_normalization=true"], "use it with --resume"),
    ],
)
def test_inconsistent_training_options_are_refused(argv: list[str], message: str, tmp_path: Path) -> None:
    from training import train

    with pytest.raises(SystemExit, match=message):
        train.main(["--env", "hopper_env/Balance-v1", *argv, "--run-dir", str(tmp_path), *TINY])
    assert not list(tmp_path.iterdir())


def test_resume_continues_a_shipped_run_from_its_best_checkpoint(
    runs: dict[str, Path], tmp_path: Path
) -> None:
    """A shipped run (training/models/) keeps only config.yaml and best/: --resume
    continues its kept checkpoint, with that checkpoint's normalisation statistics."""
    import shutil

    from stable_baselines3 import PPO

    from training import train

    shipped = tmp_path / "shipped"
    shipped.mkdir()
    shutil.copy(runs["ppo"] / "config.yaml", shipped)
    shutil.copytree(runs["ppo"] / "best", shipped / "best")
    out = train.main(["--resume", str(shipped), "--run-dir", str(tmp_path / "runs"), *TINY])
    kept = json.loads((shipped / "best" / "best.json").read_text())["timesteps"]
    assert PPO.load(out / "final_model.zip").num_timesteps >= kept + 512
    (shipped / "best" / "model.zip").unlink()
    with pytest.raises(SystemExit, match=r"neither final_model\.zip nor best/model\.zip"):
        train.main(["--resume", str(shipped), "--run-dir", str(tmp_path / "runs"), *TINY])


def test_resume_from_a_periodic_checkpoint_continues_it(runs: dict[str, Path], tmp_path: Path) -> None:
    """A run stopped before its end has no final model: --resume continues one of its
    periodic checkpoints, with that checkpoint's statistics and the run's settings."""
    from stable_baselines3 import PPO

    from training import train

    ckpt = runs["ppo"] / "checkpoints" / "model_512_steps.zip"
    assert train.resume_files(ckpt) == (ckpt, ckpt.with_name("model_vecnormalize_512_steps.pkl"))
    assert train.run_folder(ckpt) == runs["ppo"]
    out = train.main(["--resume", str(ckpt), "--run-dir", str(tmp_path), *TINY])
    assert out.name == f"{runs['ppo'].name}_resumed"
    assert PPO.load(out / "final_model.zip").num_timesteps >= 1024


def test_checkpoint_names_are_the_callbacks(runs: dict[str, Path], tmp_path: Path) -> None:
    """`training.checkpoints` reads the files SB3's CheckpointCallback wrote in a real run:
    every model with its statistics, in the order of their steps (numeric, not by name)."""
    from training import checkpoints

    written = list((runs["ppo"] / "checkpoints").glob("model_*_steps.zip"))
    found = checkpoints.in_run(runs["ppo"])
    assert sorted(found) == sorted(written) and len(found) >= 1
    steps = [checkpoints.steps(p) for p in found]
    assert all(isinstance(n, int) and n > 0 for n in steps)
    assert all(checkpoints.stats_path(p).is_file() for p in found)
    assert checkpoints.model_path(runs["ppo"], steps[0]) == found[0]
    assert checkpoints.steps(Path("model_9_steps.pkl")) is None
    with pytest.raises(ValueError, match="not a periodic checkpoint"):
        checkpoints.stats_path(runs["ppo"] / "final_model.zip")
    # The order is the steps', which the names' would not be (512 after 1024 by name).
    for n in (1024, 512, 4096):
        checkpoints.model_path(tmp_path, n).parent.mkdir(exist_ok=True)
        checkpoints.model_path(tmp_path, n).touch()
    assert [checkpoints.steps(p) for p in checkpoints.in_run(tmp_path)] == [512, 1024, 4096]


def test_resume_from_a_best_folder_continues_that_checkpoint(runs: dict[str, Path], tmp_path: Path) -> None:
    """--resume RUN/best continues the kept checkpoint of a run that also has a final
    model, with the run's settings (here its error integral) and name; with
    freeze_normalization its observation statistics stay the checkpoint's."""
    from stable_baselines3 import PPO

    from training import train

    best = runs["integral"] / "best"
    assert train.resume_files(best) == (best / "model.zip", best / "vecnormalize.pkl")
    assert train.resume_files(runs["integral"])[0].name == "final_model.zip"
    frozen = ["--hp", "freeze_normalization=true"]
    out = train.main(["--resume", str(best), *frozen, "--run-dir", str(tmp_path), *TINY])
    assert out.name == "Balance-v1_ppo_integral_0_resumed"
    # Frozen: the continued run's statistics are the checkpoint's.
    stats = (best / "vecnormalize.pkl", out / "vecnormalize.pkl")
    before, after = (pickle.loads(p.read_bytes()) for p in stats)
    np.testing.assert_array_equal(before.obs_rms.mean, after.obs_rms.mean)
    assert before.obs_rms.count == after.obs_rms.count
    cfg = yaml.safe_load((out / "config.yaml").read_text())
    assert cfg["hyperparams"]["error_integral"] == {"bound": 0.5, "window": 0.2}
    assert PPO.load(out / "final_model.zip").observation_space.shape == (18,)


def test_compare_runs_on_two_short_episodes(runs: dict[str, Path], tmp_path: Path) -> None:
    from training import compare

    text = compare.main(
        [
            "--models",
            str(runs["ppo"] / "final_model.zip"),
            str(runs["residual"] / "final_model.zip"),
            str(runs["balance_v1"] / "final_model.zip"),
            str(runs["integral"] / "final_model.zip"),
            "--episodes",
            "2",
            "--quick",
            "--out",
            str(tmp_path),
        ]
    )
    report = (tmp_path / "report.md").read_text()
    assert "| analytic |" in text and "Balance-v0_ppo_0" in text
    assert "Hop-v1_ppo_residual_0" in report and "### friction µ" in report
    # The residual is evaluated on the controller it was trained on.
    assert compare.Trained(runs["residual"] / "final_model.zip").residual_robust
    # Each agent runs in its own version; the analytic controller in the latest.
    assert "Balance-v1_ppo_0" in report and "`hopper_env/Balance-v0`, `hopper_env/Balance-v1`" in report
    assert list(tmp_path.glob("*.png")) and list(tmp_path.glob("hop_*.gif"))
    # The integral agent sees the 16 + 2 columns it was trained on.
    integral = compare.Trained(runs["integral"] / "final_model.zip")
    assert integral.error_integral == {"bound": 0.5, "window": 0.2}
    assert integral.obs_filter == {"time_constant": 0.02} and integral.mass_adapt == {"prior": 0.02}
    assert integral.model.observation_space.shape == (18,)
    assert "| Balance-v1_ppo_integral_0 |" in report
    # Each task's sweep means, one row per policy (the quick run has one sweep point).
    assert report.count("### Mean over the sweeps") == 3
    # HopSequence: the analytic controllers only (no agent was trained on it), every hop landed.
    sequence = report.split("## HopSequence")[1].split("###")[1]
    assert "| analytic | 100 % | 0 % | 2 |" in sequence and "Hop-v1_ppo_residual_0" not in sequence
    assert "| policy | mean recovered over the 1 sweep point | mean fell |" in text


@pytest.mark.parametrize(
    "command", [["-m", "training.train"], ["-m", "training.compare"], ["training/compare.py"]]
)
def test_scripts_start_from_the_repository_root(command: list[str]) -> None:
    out = subprocess.run(
        [sys.executable, *command, "--help"], cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert out.stdout.startswith("usage:")


def test_select_keeps_the_checkpoint_with_the_best_mean_over_the_conditions(
    runs: dict[str, Path], tmp_path: Path
) -> None:
    """training.select_checkpoint scores best/ and every periodic checkpoint (each with its own
    normalisation statistics) over the conditions on validation seeds and keeps the
    highest mean (success − fell) in best/."""
    import shutil

    from training import select_checkpoint

    run = tmp_path / runs["integral"].name
    shutil.copytree(runs["integral"], run)
    select_checkpoint.main([str(run), "--episodes", "2", "--quick"])
    sel = json.loads((run / "best" / "selection.json").read_text())
    assert set(sel["candidates"]) == {"best/model.zip", "checkpoints/model_512_steps.zip"}
    assert sel["seed"] == 10_000 and sel["quick"] and sel["episodes"] == 2
    scores = {k: v["score"] for k, v in sel["candidates"].items()}
    assert scores[sel["chosen"]] == max(scores.values())
    for v in sel["candidates"].values():
        assert v["score"] == pytest.approx(v["success"] - v["fell"])
    if sel["chosen"] != "best/model.zip":
        kept = run / "checkpoints" / "model_512_steps.zip"
        assert (run / "best" / "model.zip").read_bytes() == kept.read_bytes()


def test_contact_gated_extractor_masks_the_observation_by_phase() -> None:
    """ContactGatedExtractor: (obs, stance-masked obs, flight-masked obs), the switch read
    as stance where it is positive (VecNormalize's normalised 1)."""
    torch = pytest.importorskip("torch")
    from gymnasium import spaces

    from training.networks import ContactGatedExtractor

    ext = ContactGatedExtractor(spaces.Box(-1, 1, (17,)))
    obs = torch.randn(4, 17)
    obs[:, 8] = torch.tensor([1.3, -0.7, 0.2, -2.0])
    out = ext(obs)
    assert out.shape == (4, 51) and ext.features_dim == 51
    stance = torch.tensor([1.0, 0.0, 1.0, 0.0])[:, None]
    torch.testing.assert_close(out, torch.cat([obs, stance * obs, (1 - stance) * obs], dim=1))
    with pytest.raises(ValueError, match="outside the observation"):
        ContactGatedExtractor(spaces.Box(-1, 1, (5,)))


def test_imitation_starts_from_reference_states_and_rewards_closeness() -> None:
    from hopper_env.envs.core import REWARD_TERMS
    from hopper_env.sb3 import HopperVecEnv
    from training.reference import ImitationVecEnv, imitation_reward, record

    motions = record("hopper_env/Hop-v1", {}, [0.4], every=50)
    ref = motions.obs[0]
    assert len(motions.snapshots[0]) == -(-len(ref) // 50) and len(motions.actions[0]) == len(ref)
    # The hop lands within 3 cm and ends rebalanced: its last rows are upright at 0.4 m.
    assert abs(ref[-1, 0] - 0.4) < 0.03

    venv = ImitationVecEnv(
        HopperVecEnv("hopper_env/Hop-v1", 2), motions, weight=0.1, start_prob=1.0, terminate=0.3, seed=0
    )
    obs = venv.reset()
    np.testing.assert_array_equal(obs, ref[[0, 0]])
    # The reference's own actions, replayed from its start, reproduce it bit for bit: the
    # imitation reward is the full weight at every step, on top of the env's reward.
    for t in range(400):
        obs, rewards, dones, infos = venv.step(np.repeat(motions.actions[0][t][None], 2, axis=0))
        np.testing.assert_array_equal(obs, ref[[t + 1, t + 1]])
        env_reward = sum(infos[0][k] for k in REWARD_TERMS)
        assert rewards[0] == pytest.approx(env_reward + 0.1, abs=1e-6) and not dones.any()
    # Full torque leaves the reference: the episode ends early, a termination, with
    # its terminal observation, and the next starts from the reference again.
    for _ in range(200):
        obs, rewards, dones, infos = venv.step(np.ones((2, 1)))
        if dones[0]:
            break
    # The env's episode did not end (no episode metrics): the wrapper ended it, 0.3 rad off.
    assert dones[0] and not infos[0]["TimeLimit.truncated"] and "episode_metrics" not in infos[0]
    final = infos[0]["terminal_observation"]
    at = ref[min(round(final[16] / 0.004), len(ref) - 1)]
    assert np.abs(final[2:4] - at[2:4]).max() > 0.3
    np.testing.assert_array_equal(obs[0], ref[0])
    # launch_boost: the starts concentrate from 0.5 s before the lift-off to the touchdown.
    air = np.flatnonzero(ref[:, 8] < 0.5)
    boosted = ImitationVecEnv(
        HopperVecEnv("hopper_env/Hop-v1", 8),
        motions,
        weight=0.1,
        start_prob=0.0,
        terminate=0.3,
        seed=1,
        launch_boost=1e9,
    )
    boosted.reset()
    assert all(air[0] - 125 <= t <= air[-1] for t in boosted._t)
    with pytest.raises(ValueError, match="launch_boost"):
        ImitationVecEnv(
            venv.hopper, motions, weight=0.1, start_prob=0.0, terminate=0.3, seed=1, launch_boost=-1
        )
    widths = (0.3, 3.0, 0.1)
    assert imitation_reward(ref[:1], ref[:1], widths)[0] == pytest.approx(1.0)
    near, far = (imitation_reward(ref[:1] + d, ref[:1], widths)[0] for d in (0.01, 0.05))
    assert far < near < 1.0


def test_robust_search_corrects_a_linear_law_on_common_episodes(
    runs: dict[str, Path], tmp_path: Path
) -> None:
    """training.robust_search: every group of a condition runs the same episodes; a
    correction θ folded into the base law's weights (`merged`, saved as a PPO checkpoint)
    scores in compare.evaluate exactly what it scored in the search, the zero correction
    what the base scores; a short search writes checkpoints that select_checkpoint
    judges."""
    from training import compare, robust_search, select_checkpoint

    base = compare.Trained(runs["integral"] / "best" / "model.zip")
    env = robust_search.conditions_env(base, groups=3, episodes=2)
    env.episode_seed = 20_000
    rng = np.random.default_rng(1)
    n = len(robust_search.SEARCH_FEATURES)
    thetas = np.stack([np.zeros(n), np.zeros(n), 0.5 * rng.standard_normal(n)])
    out = robust_search.outcomes(env, thetas).reshape(-1, 3, 2)
    conds = compare.task_conditions("balance", quick=False)
    assert out.shape[0] == len(conds) and set(np.unique(out)) <= {-1.0, 0.0, 1.0}
    np.testing.assert_array_equal(out[:, 0], out[:, 1])
    run = tmp_path / "law"
    (run / "best").mkdir(parents=True)
    (run / "config.yaml").write_text((runs["integral"] / "config.yaml").read_text())
    (run / "best" / "vecnormalize.pkl").write_bytes(base.norm.read_bytes())
    for g in (0, 2):
        robust_search.export(env.merged(thetas[g]), base.path, run / "best" / "model.zip")
        law = compare.Trained(run / "best" / "model.zip")
        for k in (0, 5, len(conds) - 1):  # nominal, sensor noise, pushes
            m = compare.evaluate(law if g else base, "balance", conds[k], 2, 20_000 + 1000 * k)
            np.testing.assert_array_equal(out[k, g], m["success"] - m["fell"])

    tiny = ["--updates", "2", "--episodes", "1", "--n-delta", "1", "--n-top", "1", "--checkpoint-every", "1"]
    blend = ["--blend-analytic", "0.3", "--fit-episodes", "2"]
    searched = robust_search.main(
        [str(runs["integral"]), "--run-name", "search", "--run-dir", str(tmp_path), *tiny, *blend]
    )
    curve = json.loads((searched / "curve.json").read_text())
    assert [c["update"] for c in curve] == [0, 1] and curve[1]["env_steps"] > curve[0]["env_steps"]
    assert yaml.safe_load((searched / "config.yaml").read_text())["robust_search"]["updates"] == 2
    assert len(list((searched / "checkpoints").glob("model_*_steps.zip"))) == 2
    select_checkpoint.main([str(searched), "--episodes", "1", "--quick"])
    assert json.loads((searched / "best" / "selection.json").read_text())["chosen"]


def test_observe_trains_and_compares_on_the_named_columns(tmp_path: Path) -> None:
    """The hyperparameter `observe: [names]` gives the policy those columns only, in
    training and when compare.py rebuilds the run's pipeline; with --residual it is refused."""
    from training import compare, train

    keep = "[q1_error, q2_error, q1dot, q2dot, Xdot, q2_error_integral]"
    hp = ["--hp", "error_integral={bound: 1.0, window: 0.1}", "--hp", f"observe={keep}"]
    ppo = ["--hp", "n_steps=128", "--hp", "batch_size=64", "--hp", "n_epochs=1"]
    env = ["--env", "hopper_env/Balance-v1", "--run-dir", str(tmp_path)]
    run = train.main(["--algo", "ppo", *env, *TINY, *hp, *ppo])
    policy = compare.Trained(run / "best" / "model.zip")
    assert policy.model.observation_space.shape == (6,)
    m = compare.evaluate(policy, "balance", compare.conditions(quick=True)[0], 2, 10_000)
    assert m["success"].shape == (2,)
    with pytest.raises(SystemExit, match="observe is for a policy acting alone"):
        train.main([*env, "--residual", "0.1", *TINY, *hp])


def test_robust_search_behind_a_filter_and_window_saves_that_pipeline(
    runs: dict[str, Path], tmp_path: Path
) -> None:
    """--obs-filter, --integral-window and --mass-adapt search the law behind a changed
    pipeline: the run's config carries it, and compare.Trained rebuilds it for every
    checkpoint, the torque scale on the env itself; bad values are refused before
    anything is written."""
    from hopper_env.sb3 import ErrorIntegralVecEnv, HopperVecEnv, MassAdaptVecEnv, ObservationFilterVecEnv
    from training import compare, robust_search

    tiny = ["--updates", "1", "--episodes", "1", "--n-delta", "1", "--n-top", "1", "--checkpoint-every", "1"]
    pipe = ["--obs-filter", "0.01", "--integral-window", "0.2", "--mass-adapt"]
    base = [str(runs["integral"]), "--run-dir", str(tmp_path)]
    searched = robust_search.main([*base, "--run-name", "filtered", *tiny, *pipe])
    hp = yaml.safe_load((searched / "config.yaml").read_text())["hyperparams"]
    assert hp["obs_filter"] == {"time_constant": 0.01} and hp["error_integral"]["window"] == 0.2
    assert hp["mass_adapt"] == {}
    (checkpoint,) = (searched / "checkpoints").glob("model_*_steps.zip")
    raw = HopperVecEnv("hopper_env/Balance-v1", 2)
    venv = compare.Trained(checkpoint).bind(raw)
    integral = venv.venv
    assert isinstance(integral, ErrorIntegralVecEnv) and integral.window == 0.2
    assert isinstance(integral.venv, ObservationFilterVecEnv) and integral.venv.time_constant == 0.01
    assert isinstance(integral.venv.venv, MassAdaptVecEnv) and integral.venv.venv.venv is raw
    for flag, value in (("--obs-filter", "0"), ("--integral-window", "-1")):
        with pytest.raises(SystemExit, match=flag):
            robust_search.main([*base, "--run-name", "bad", *tiny, flag, value])
    assert not (tmp_path / "bad").exists()


def test_plot_draws_trained_and_searched_runs(tmp_path: Path) -> None:
    """training/plot.py draws a PPO run's evaluations and a random search's curve.json
    (the shipped runs' own files) into one figure; a folder with neither is refused."""
    from training import plot

    models = Path(__file__).resolve().parents[1] / "training" / "models"
    out = tmp_path / "curves.png"
    plot.main([str(models / "Balance-v1_ppo_0"), str(models / "Balance-v1_ars_filter_0"), "--out", str(out)])
    import matplotlib.image

    height, width, _ = matplotlib.image.imread(out).shape
    assert (height, width) == (720, 1300)  # two rows of 3.6 in at 100 dpi
    with pytest.raises(SystemExit, match="no run with"):
        plot.main([str(tmp_path), "--out", str(tmp_path / "none.png")])
