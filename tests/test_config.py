"""Bad input: one line naming the field, the value and what is allowed; exit 2; nothing written."""

from __future__ import annotations

import pytest
from helpers import TINY, compose_cfg, run_cli

from td3lab.config import ConfigError, field_docs, validate


@pytest.mark.parametrize("override, field", [
    ("agent.tau=0", "agent.tau"),
    ("agent.tau=1.5", "agent.tau"),
    ("agent.gamma=1.0", "agent.gamma"),
    ("agent.gamma=-0.1", "agent.gamma"),
    ("agent.policy_delay=0", "agent.policy_delay"),
    ("agent.target_policy_noise=-0.1", "agent.target_policy_noise"),
    ("agent.target_noise_clip=-1", "agent.target_noise_clip"),
    ("agent.exploration_noise=-0.5", "agent.exploration_noise"),
    ("agent.batch_size=2000000", "agent.batch_size"),
    ("agent.start_steps=1000000", "agent.start_steps"),
    ("agent.actor_lr=0", "agent.actor_lr"),
    ("agent.hidden_sizes=[]", "agent.hidden_sizes"),
    ("train.eval_episodes=0", "train.eval_episodes"),
    ("threads=0", "threads"),
    ("seed=-3", "seed"),
    ("device=tpu", "device"),
    ("name=../escape", "name"),
])
def test_validate_names_the_field(override, field):
    cfg = compose_cfg([override])
    with pytest.raises(ConfigError) as info:
        validate(cfg)
    assert info.value.field == field
    assert field in str(info.value) and "not allowed" in str(info.value)


def test_defaults_are_valid_and_the_papers():
    cfg = compose_cfg([])
    validate(cfg)
    a = cfg.agent
    assert (a.hidden_sizes, a.actor_lr, a.critic_lr, a.batch_size, a.buffer_size, a.gamma, a.tau) == \
        ([400, 300], 1e-3, 1e-3, 100, 1_000_000, 0.99, 0.005)
    assert (a.policy_delay, a.target_policy_noise, a.target_noise_clip, a.exploration_noise, a.start_steps,
            a.twin_critics) == (2, 0.2, 0.5, 0.1, 1000, True)
    assert (cfg.env.id, cfg.env.solve_threshold) == ("BipedalWalker-v3", 300.0)
    t = cfg.train
    assert (t.total_steps, t.eval_every, t.eval_episodes, t.checkpoint_every) == (1_000_000, 5000, 10, 50_000)
    assert (cfg.seed, cfg.device, cfg.threads, cfg.name, cfg.study) == (0, "cpu", 1, "baseline", "BipedalWalker-v3")


def test_every_field_is_documented():
    from td3lab.config import AgentConfig, Config, EnvConfig, TrainConfig

    for cls in (AgentConfig, EnvConfig, TrainConfig):
        assert set(field_docs(cls)) == set(cls.__dataclass_fields__), cls.__name__
    assert set(field_docs(Config)) == set(Config.__dataclass_fields__) - {"agent", "env", "train"}


# -- through the command line: exit code, one line, no traceback, nothing written ----------

QUICK = ["env=pendulum", "agent.hidden_sizes=[8]", "agent.start_steps=10", "agent.batch_size=8",
         "train.total_steps=20", "train.eval_every=20", "train.eval_episodes=1"]
BAD = [
    (["agent.tau=2"], "agent.tau=2.0"),
    (["agent.gamma=1"], "agent.gamma"),
    (["agent.policy_delay=0"], "agent.policy_delay"),
    (["agent.target_policy_noise=-1"], "agent.target_policy_noise"),
    (["agent.batch_size=10", "agent.buffer_size=5"], "agent.batch_size"),
    (["agent.start_steps=500", "train.total_steps=500"], "agent.start_steps"),
    (["env.id=NoSuchEnv-v0"], "env.id='NoSuchEnv-v0'"),
    (["env.id=CartPole-v1"], "Box action space"),
    (["ablation=no_such_ablation"], "Available options in 'ablation': baseline"),
    (["agent.no_such_key=1"], "agent.no_such_key"),
    (["agent.tau=fast"], "agent.tau=fast"),
    # The loop's switches: a value outside the choices, a misspelt name (with its section's keys and the closest),
    # and a misspelt name added with '+', which Hydra composes and td3lab refuses rather than drop.
    (["train.update_every=block"], "train.update_every='block' is not allowed: step or episode"),
    (["train.warmup=random"], "train.warmup='random' is not allowed: uniform or policy"),
    (["train.truncation_as_terminal=maybe"], "Value 'maybe' is not a valid bool"),
    (["protocol=seedstudy"], "Available options in 'protocol': per_step; seed_study"),
    (["train.update_evry=episode"], "not a key of train, whose keys are total_steps,"),
    (["train.update_evry=episode"], "warmup (did you mean train.update_every?)"),
    # (On a tiny Pendulum run, so that were the key ignored, the launch would train quickly and exit 0.)
    (["+train.update_evry=episode", *QUICK], "train.update_evry='episode' is not allowed: not a key of train, whose "
                                             "keys "),
    (["+train.update_evry=episode", *QUICK], "(did you mean train.update_every?)"),
    (["+agent.taux=0.1", *QUICK], "agent.taux=0.1 is not allowed: not a key of agent, whose keys are hidden_sizes,"),
    (["+bogus=1", *QUICK], "bogus=1 is not allowed: not a key of the config, whose keys are name, description,"),
]


@pytest.mark.parametrize("overrides, expected", BAD, ids=[" ".join(b[0][:1] if b[0][1:] == QUICK else b[0])
                                                          for b in BAD])
def test_cli_rejects_bad_config(tmp_cwd, overrides, expected):
    run_dir = tmp_cwd / "run"
    result = run_cli([*overrides, f"hydra.run.dir={run_dir}"], cwd=tmp_cwd)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("td3lab-train: config error:") and expected in lines[0]
    assert "Traceback" not in result.stderr
    assert not run_dir.exists()


def test_a_refused_launch_leaves_no_empty_folders(tmp_cwd):
    """The default run dir is runs/<study>/<name>/seed_<k>: none of the folders Hydra made for it stays."""
    (tmp_cwd / "kept").mkdir()  # a folder of the user's is never touched
    result = run_cli(["agent.tau=2"], cwd=tmp_cwd)
    assert result.returncode == 2 and "agent.tau=2.0" in result.stderr
    assert sorted(p.name for p in tmp_cwd.iterdir()) == ["kept"]
    (tmp_cwd / "runs" / "mine").mkdir(parents=True)  # a runs/ that holds something stays, with its contents
    assert run_cli(["agent.tau=2"], cwd=tmp_cwd).returncode == 2
    assert sorted(p.name for p in (tmp_cwd / "runs").iterdir()) == ["mine"]


def test_cli_refuses_a_changed_config_in_an_existing_run_dir(tmp_cwd):
    run_dir = tmp_cwd / "run"
    args = ["env=pendulum", *TINY, "train.total_steps=400", f"hydra.run.dir={run_dir}"]
    assert run_cli(args, cwd=tmp_cwd).returncode == 0
    before = {p: p.read_bytes() for p in run_dir.rglob("*") if p.is_file()}

    result = run_cli([*args, "agent.tau=0.01"], cwd=tmp_cwd)
    assert result.returncode == 2
    assert "agent.tau=0.01" in result.stderr and "0.005" in result.stderr
    after = {p: p.read_bytes() for p in run_dir.rglob("*") if p.is_file()}
    assert after == before

    again = run_cli(args, cwd=tmp_cwd)  # the unchanged command: already completed, nothing rerun
    assert again.returncode == 0 and "completed" in again.stdout
    assert {p: p.read_bytes() for p in run_dir.rglob("*") if p.is_file()} == before


@pytest.mark.parametrize("overrides, threshold", [
    ([], 300.0),  # BipedalWalker-v3: gymnasium's reward_threshold
    (["env.id=LunarLanderContinuous-v3"], 200.0),  # another id under the default env group: its own, not 300
    (["env.id=Pendulum-v1"], None),  # gymnasium sets none: no solved bookkeeping
    (["env=pendulum"], -200.0),  # an env config may set its own
    (["env.id=LunarLanderContinuous-v3", "env.solve_threshold=250"], 250.0),  # and the command line wins
])
def test_the_solve_threshold_is_gymnasiums_unless_a_config_sets_one(overrides, threshold):
    cfg = compose_cfg(overrides)
    validate(cfg)
    assert cfg.env.solve_threshold == threshold


@pytest.mark.parametrize("value", ["0", "-3", "2.5", "true"])
def test_a_bad_episode_budget_is_refused_naming_the_field(value, tmp_path):
    result = run_cli(["env=pendulum", f"train.total_episodes={value}", f"hydra.run.dir={tmp_path / 'r'}"],
                     cwd=tmp_path, timeout=120)
    assert result.returncode != 0
    assert "train.total_episodes" in result.stderr
    assert not (tmp_path / "r").exists()


def test_help_shows_the_episode_budget(tmp_path):
    result = run_cli(["--help"], cwd=tmp_path, timeout=120)
    assert "train.total_episodes = None" in result.stdout
    assert "Training episodes to train for (episodes)" in result.stdout
