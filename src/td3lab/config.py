"""The configuration schema: one dataclass a section, one docstring a field.

The dataclasses are the single source of every default; the YAML files under
``conf/`` only override them. ``validate`` holds every range check, so a bad
value is reported once, here, naming the field, the value and what is allowed.
No torch here; gymnasium only inside ``reward_threshold``, when an env's default solve threshold is resolved.
"""

from __future__ import annotations

import ast
import difflib
import functools
import inspect
import math
import re
import textwrap
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, is_dataclass
from typing import Any

from omegaconf import MISSING


class ConfigError(ValueError):
    """A config value outside what is allowed: names the field, the value and the rule."""

    def __init__(self, field_name: str, value: Any, allowed: str) -> None:
        self.field = field_name
        self.value = value
        self.allowed = allowed
        super().__init__(f"{field_name}={value!r} is not allowed: {allowed}")


@dataclass
class AgentConfig:
    """TD3's hyperparameters (Fujimoto et al. 2018, Table 3)."""

    hidden_sizes: list[int] = field(default_factory=lambda: [400, 300])
    """Widths of the hidden ReLU layers of the actor and of each critic."""
    actor_lr: float = 1e-3
    """Adam learning rate of the actor."""
    critic_lr: float = 1e-3
    """Adam learning rate of the critic(s)."""
    batch_size: int = 100
    """Transitions per gradient step, sampled uniformly from the replay buffer."""
    buffer_size: int = 1_000_000
    """Replay buffer capacity (transitions); the oldest are overwritten first."""
    gamma: float = 0.99
    """Discount factor, in [0, 1)."""
    tau: float = 0.005
    """Polyak rate: target <- tau * online + (1 - tau) * target, in (0, 1]."""
    policy_delay: int = 2
    """d: the actor and all target networks are updated once every d critic updates."""
    target_policy_noise: float = 0.2
    """Std of the noise added to the target actor's action (fraction of the action half-range); 0: no smoothing."""
    target_noise_clip: float = 0.5
    """The target smoothing noise is clipped to +-this (fraction of the action half-range)."""
    exploration_noise: float = 0.1
    """Std of the Gaussian noise added to the actor's action when acting (fraction of the action half-range)."""
    start_steps: int = 1000
    """Warm-up env steps before the first update (steps); what acts during them is train.warmup."""
    twin_critics: bool = True
    """Clipped double Q: two critics and min(Q1', Q2') in the target; false is a single critic."""
    impl: str = "fast"
    """Which update trains: fast (td3_fast.FastTD3, hand-written passes, the same numbers) or autograd (td3.TD3,
    the readable one). A switch the fast update does not implement, away from its default, needs autograd: the
    run is refused in one line naming it, never trained without it."""


@dataclass
class EnvConfig:
    """The gymnasium environment: any registered id with a bounded Box action space."""

    id: str = MISSING
    """gymnasium environment id, e.g. BipedalWalker-v3."""
    solve_threshold: float | None = "${td3lab_reward_threshold:${env.id}}"  # type: ignore[assignment]
    """Return that counts as solved (null: no solved bookkeeping). By default gymnasium's reward_threshold of
    env.id (300 for BipedalWalker-v3, 200 for LunarLanderContinuous-v3), null where gymnasium sets none."""
    solve_window: int = 100
    """Episodes in the moving average of training returns that must reach solve_threshold (episodes)."""


@dataclass
class TrainConfig:
    """The schedule of a run."""

    total_steps: int = 1_000_000
    """Environment steps to train for (steps); with train.total_episodes, a cap: the run stops at whichever
    budget it reaches first."""
    total_episodes: int | None = None
    """Training episodes to train for (episodes): the run stops at the end of this episode, or at
    train.total_steps if that comes first (under train.update_every=episode, after the episode's block).
    null: no episode budget. A budget like total_steps: a larger one extends a completed run."""
    eval_every: int = 5000
    """Deterministic evaluation every this many env steps, and once at the end (steps)."""
    eval_episodes: int = 10
    """Episodes per evaluation, each reset from a fixed seed sequence (episodes)."""
    checkpoint_every: int = 50_000
    """Save the full resumable state at the first episode end after every this many env steps (steps)."""
    snapshot_after_episode: int = 300
    """Policy snapshots start after this many training episodes (episodes)."""
    snapshot_every_episodes: int = 50
    """Then one policy snapshot every this many training episodes (episodes)."""
    keep_buffer: bool = False
    """Keep the replay buffer in the final checkpoint (about 200 bytes a step on disk), so a completed run can be
    extended: the same command with a larger train.total_steps continues it."""
    log_losses_every: int = 1000
    """One losses.csv row, the mean over the window, every this many gradient updates (updates)."""
    progress_every_s: float = 30.0
    """Seconds between plain status lines when stderr is not a terminal (seconds)."""
    tensorboard: bool = False
    """Also write every CSV row into TensorBoard event files in the run dir (needs the tensorboard extra); the
    CSVs stay the source of truth."""
    wandb: bool = False
    """Also mirror every CSV row and the resolved config into a Weights & Biases run (needs the wandb extra):
    offline into <run dir>/wandb unless you are logged in (or WANDB_MODE says otherwise); project td3lab-<study>,
    group the configuration's name; a resume continues the same W&B run."""
    time_phases: bool = False
    """Time each phase of the loop (acting, env step, buffer, update, logging, ...) into phase_times.json."""

    # The training protocol: td3lab's default loop (conf/protocol/per_step.yaml) or the seed study's
    # (conf/protocol/seed_study.yaml); each difference is its own switch, so each can be tried alone.
    update_every: str = "step"
    """When TD3 updates. step: one update after every env step past the warm-up (sfujim's current code, SB3,
    CleanRL). episode: none during an episode, then one block of as many updates as the episode had steps past
    the warm-up, the policy delay counted from the block's start (i % d == 0), as in the seed study (the TD3 paper's
    2018 code also trained at each episode's end). Both make the same number of updates over a run
    (total_steps - start_steps)."""
    truncation_as_terminal: bool = False
    """Store a time-limit cut (truncated) as terminal, never bootstrapped: what code that stores gym < 0.26's
    `done` did (the seed study's). false: only termination stops the target, as TD3 defines it."""
    warmup_updates: bool = False
    """Under train.update_every=episode: an episode's block is as many updates as all its steps, the warm-up's
    included, from the first episode's end on (the TD3 paper's 2018 code); false: only its steps past the warm-up
    (the seed study's reading), so that both schedules make total_steps - start_steps updates. Refused with
    train.update_every=step, where it would do nothing."""
    warmup: str = "uniform"
    """What acts during the agent.start_steps warm-up. uniform: uniformly random actions (sfujim's code).
    policy: the untrained policy plus the exploration noise (the seed study's), the pure policy when
    agent.exploration_noise is 0."""


@dataclass
class Config:
    """A td3lab training run: an ablation of TD3 on one env with one seed."""

    name: str = MISSING
    """The ablation's name: its run directory and its label in every figure legend."""
    description: str = MISSING
    """One line saying what the ablation changes."""
    study: str = "${env.id}"
    """The study a run belongs to: the first level of its run directory (runs/<study>/<name>/seed_<seed>)."""
    seed: int = 0
    """Seeds torch, numpy, exploration and every env reset."""
    device: str = "cpu"
    """Torch device: cpu, or cuda / cuda:N when present."""
    threads: int = 1
    """Torch intra-op threads of this run (one per run keeps parallel runs from oversubscribing cores)."""
    flush_denormal: bool = True
    """Flush denormal floats (below 1.2e-38) to zero on the CPU: Adam's moments of dead units decay into that
    range, where every operation on them is ~15x slower (the fused Adam step, 0.2 ms -> 3-4 ms)."""
    agent: AgentConfig = field(default_factory=AgentConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    train: TrainConfig = field(default_factory=TrainConfig)


UPDATE_EVERY = ("step", "episode")
IMPLS = ("fast", "autograd")
WARMUP = ("uniform", "policy")

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


def _check(ok: bool, field_name: str, value: Any, allowed: str) -> None:
    if not ok:
        raise ConfigError(field_name, value, allowed)


def _positive_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 1


def check_keys(data: Mapping[str, Any], schema: type = Config, prefix: str = "") -> None:
    """Refuse a key the schema lacks, such as one Hydra's ``+`` added under a misspelt name
    (``+train.update_evry=episode``): otherwise it would be dropped and the run trained without the switch. A
    switch is never ignored silently."""
    known = {f.name: f for f in fields(schema)}
    for key, value in data.items():
        f = known.get(key)
        if f is None:
            raise ConfigError(f"{prefix}{key}", value, keys_allowed(f"{prefix}{key}"))
        if is_dataclass(f.default_factory) and isinstance(value, Mapping):
            check_keys(value, f.default_factory, f"{prefix}{key}.")


def with_added_keys(flat: dict, hashable: bool = False) -> dict:
    """A stored run's config (dotted keys, as ``schema.flatten`` writes them) with each key it lacks set to its
    default: a key added to td3lab after the run was made is, at its default, the behaviour the run had (a switch
    defaults to the loop before it). The one rule by which a resume and the analysis read older run dirs, so that
    a run made before ``train.update_every`` existed is a per-step run, never pooled with an episode-schedule one."""
    sequence = tuple if hashable else list
    added = {k: sequence(v) if isinstance(v, list) else v for k, v in _flat_defaults().items() if k not in flat}
    return {**flat, **added}


@functools.cache
def _flat_defaults() -> dict:
    """Every field's default as dotted keys, without those that have none to give (MISSING, interpolations)."""
    from omegaconf import OmegaConf

    from td3lab.schema import flatten

    flat = flatten(OmegaConf.to_container(OmegaConf.structured(Config)))
    return {k: v for k, v in flat.items() if not (isinstance(v, str) and (v == MISSING or v.startswith("${")))}


def keys_allowed(dotted: str) -> str:
    """What a config has in place of the unknown key ``dotted`` (e.g. 'train.update_evry'): its section's keys,
    and the closest one."""
    *path, key = dotted.split(".")
    schema: Any = Config
    for part in path:
        f = next((f for f in fields(schema) if f.name == part), None)
        if f is None or not is_dataclass(f.default_factory):
            return "not a key of the config"
        schema = f.default_factory
    known = [f.name for f in fields(schema)]
    close = difflib.get_close_matches(key, known, n=1)
    hint = f" (did you mean {'.'.join([*path, close[0]])}?)" if close else ""
    return f"not a key of {'.'.join(path) or 'the config'}, whose keys are {', '.join(known)}{hint}"


def validate(cfg: Config) -> None:
    """Range-check every field; raise ConfigError on the first one out of range."""
    a, t = cfg.agent, cfg.train
    _check(bool(_NAME.match(cfg.name)), "name", cfg.name, "letters, digits, '_', '.', '-' (it names a directory)")
    _check(bool(_NAME.match(cfg.study)), "study", cfg.study, "letters, digits, '_', '.', '-' (it names a directory)")
    _check(cfg.seed >= 0, "seed", cfg.seed, "an integer >= 0")
    _check(_positive_int(cfg.threads), "threads", cfg.threads, "an integer >= 1")
    for flag, module in (("tensorboard", "tensorboard"), ("wandb", "wandb")):
        if getattr(t, flag):
            import importlib.util

            _check(importlib.util.find_spec(module) is not None, f"train.{flag}", True,
                   f"false, or install the extra first: pip install 'td3lab[{flag}]'")
    _check(
        cfg.device == "cpu" or re.fullmatch(r"cuda(:\d+)?", cfg.device) is not None,
        "device", cfg.device, "cpu, cuda or cuda:N",
    )

    _check(len(a.hidden_sizes) >= 1 and all(_positive_int(h) for h in a.hidden_sizes),
           "agent.hidden_sizes", list(a.hidden_sizes), "a non-empty list of integers >= 1")
    for lr_field in ("actor_lr", "critic_lr"):
        lr = getattr(a, lr_field)
        _check(math.isfinite(lr) and lr > 0, f"agent.{lr_field}", lr, "a finite number > 0")
    _check(_positive_int(a.buffer_size), "agent.buffer_size", a.buffer_size, "an integer >= 1")
    _check(_positive_int(a.batch_size) and a.batch_size <= a.buffer_size, "agent.batch_size", a.batch_size,
           f"an integer in [1, agent.buffer_size={a.buffer_size}]")
    _check(0.0 <= a.gamma < 1.0, "agent.gamma", a.gamma, "a number in [0, 1)")
    _check(0.0 < a.tau <= 1.0, "agent.tau", a.tau, "a number in (0, 1]")
    _check(_positive_int(a.policy_delay), "agent.policy_delay", a.policy_delay, "an integer >= 1")
    _check(a.impl in IMPLS, "agent.impl", a.impl, " or ".join(IMPLS))
    for noise_field in ("target_policy_noise", "target_noise_clip", "exploration_noise"):
        noise = getattr(a, noise_field)
        _check(math.isfinite(noise) and noise >= 0, f"agent.{noise_field}", noise, "a finite number >= 0")

    _check(_positive_int(t.total_steps), "train.total_steps", t.total_steps, "an integer >= 1")
    _check(t.total_episodes is None or _positive_int(t.total_episodes), "train.total_episodes", t.total_episodes,
           "an integer >= 1, or null (no episode budget)")
    _check(0 <= a.start_steps < t.total_steps, "agent.start_steps", a.start_steps,
           f"an integer in [0, train.total_steps={t.total_steps})")
    for int_field in ("eval_every", "eval_episodes", "checkpoint_every", "snapshot_every_episodes",
                      "log_losses_every"):
        _check(_positive_int(getattr(t, int_field)), f"train.{int_field}", getattr(t, int_field),
               "an integer >= 1")
    _check(t.snapshot_after_episode >= 0, "train.snapshot_after_episode", t.snapshot_after_episode,
           "an integer >= 0")
    _check(t.update_every in UPDATE_EVERY, "train.update_every", t.update_every, " or ".join(UPDATE_EVERY))
    _check(t.warmup in WARMUP, "train.warmup", t.warmup, " or ".join(WARMUP))
    _check(not t.warmup_updates or t.update_every == "episode", "train.warmup_updates", t.warmup_updates,
           "false under train.update_every=step (a block's count is a switch of the episode schedule only)")
    _check(t.progress_every_s > 0, "train.progress_every_s", t.progress_every_s, "a number > 0")

    _check(_positive_int(cfg.env.solve_window), "env.solve_window", cfg.env.solve_window, "an integer >= 1")
    if cfg.env.solve_threshold is not None:
        _check(math.isfinite(cfg.env.solve_threshold), "env.solve_threshold", cfg.env.solve_threshold,
               "a finite number or null")


def reward_threshold(env_id: str) -> float | None:
    """gymnasium's reward_threshold of a registered env id, the default solve_threshold; None where it sets none
    or the id is unknown (the env check names that id when the run starts)."""
    import gymnasium

    try:
        threshold = gymnasium.spec(env_id).reward_threshold
    except gymnasium.error.Error:
        return None
    return None if threshold is None else float(threshold)


# The TD3 paper's uniformly random start steps a task (its run_experiments.sh): 10,000 on HalfCheetah and Ant,
# 1,000 on the others.
PAPER_START_STEPS = {"HalfCheetah": 10_000, "Ant": 10_000}


def paper_start_steps(env_id: str) -> int:
    """agent.start_steps under protocol=td3_paper: the paper's for ``env_id``'s task, whatever its version."""
    return PAPER_START_STEPS.get(str(env_id).split("-")[0], 1_000)


def field_docs(cls: type) -> dict[str, str]:
    """The docstring under each field of a dataclass, read from its source."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    for stmt, nxt in zip(body, body[1:], strict=False):
        if (isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name)
                and isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant)):
            docs[stmt.target.id] = str(nxt.value.value)
    return docs


def describe(cls: type = Config, prefix: str = "") -> list[str]:
    """One line a field, 'key (default): doc', for ``td3lab-train --help``."""
    lines: list[str] = []
    docs = field_docs(cls)
    default_obj = cls()
    for f in fields(cls):
        value = getattr(default_obj, f.name)
        key = f"{prefix}{f.name}"
        if is_dataclass(value):
            lines.append(f"{key}: {inspect.getdoc(type(value))}")
            lines.extend(describe(type(value), prefix=f"{key}."))
        else:
            default = "(set by its config group)" if value == MISSING else f"= {value}"
            lines.append(f"  {key} {default}\n      {docs.get(f.name, '')}")
    return lines


def register_configs() -> None:
    """Register the schema (and a help page generated from it) in Hydra's ConfigStore."""
    from hydra.core.config_store import ConfigStore
    from omegaconf import OmegaConf

    OmegaConf.register_new_resolver("td3lab_reward_threshold", reward_threshold, replace=True)
    OmegaConf.register_new_resolver("td3lab_paper_start_steps", paper_start_steps, replace=True)
    cs = ConfigStore.instance()
    cs.store(name="td3lab_schema", node=Config)
    header = (
        "td3lab-train: train TD3 (Fujimoto et al. 2018) or one of its ablations.\n"
        "Override any key as key=value; pick a group option as group=option.\n"
        "Examples: td3lab-train ablation=no_target_noise seed=3 | "
        "td3lab-train env=pendulum train.total_steps=20000\n"
    )
    cs.store(
        group="hydra/help",
        name="td3lab",
        node={
            "app_name": "td3lab-train",
            "header": header,
            "footer": "Hydra's own options: td3lab-train --hydra-help",
            "template": "${hydra.help.header}\n== Config groups ==\n$APP_CONFIG_GROUPS\n"
            "== Fields ==\n" + "\n".join(describe()).replace("${", "$\\${")
            + "\n\n== Composed config ==\n$CONFIG\n${hydra.help.footer}\n",
        },
    )
