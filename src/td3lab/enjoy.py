"""``td3lab enjoy``: render a run's policy into an animated GIF (or MP4), headless."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import torch
import yaml

from td3lab import schema
from td3lab.envs import EpisodeEnv, action_bounds, dims, eval_reset_seed
from td3lab.networks import Actor


class EnjoyError(ValueError):
    """A run dir or checkpoint that is not there."""


def checkpoint_path(run_dir: Path, checkpoint: str) -> Path:
    """The file ``checkpoint`` names in the run's checkpoints/ ("latest": latest.pt, else the final actor)."""
    folder = Path(run_dir) / schema.CHECKPOINTS
    path = folder / (checkpoint if checkpoint.endswith(".pt") else f"{checkpoint}.pt")
    # A shipped run (results/) keeps no latest.pt, only its final actor: "latest" then means that actor.
    if path.name == schema.LATEST and not path.is_file() and (folder / schema.FINAL_ACTOR).is_file():
        return folder / schema.FINAL_ACTOR
    return path


def load_actor(run_dir: Path, checkpoint: str) -> tuple[Actor, dict]:
    config_path = run_dir / schema.CONFIG
    if not config_path.is_file():
        raise EnjoyError(f"{run_dir} is not a td3lab run dir (no config.yaml)")
    path = checkpoint_path(run_dir, checkpoint)
    if not path.is_file():
        have = sorted(p.stem for p in (run_dir / "checkpoints").glob("*.pt"))
        raise EnjoyError(f"no checkpoint {path.name} in {run_dir / 'checkpoints'}; there are: "
                         f"{', '.join(have) or 'none'}")
    cfg = yaml.safe_load(config_path.read_text())
    state = torch.load(path, map_location="cpu", weights_only=False)
    actor_state = state["agent"]["actor"] if "agent" in state else state["actor"]
    env = EpisodeEnv(cfg["env"]["id"])
    b = action_bounds(env)
    actor = Actor(*dims(env), cfg["agent"]["hidden_sizes"], torch.as_tensor(b.center), torch.as_tensor(b.scale))
    actor.load_state_dict(actor_state)
    env.close()
    return actor.eval(), cfg


def enjoy(run_dir: str | Path, checkpoint: str = "latest", episodes: int = 3, out: str | Path = "walker.gif",
          max_steps: int | None = None, fps: int = 50) -> list[tuple[float, int]]:
    """Play ``episodes`` deterministic episodes (the run's evaluation seeds) and write every frame to ``out``."""
    run_dir, out = Path(run_dir), Path(out)
    if out.suffix.lower() not in (".gif", ".mp4"):
        raise EnjoyError(f"--out {out}: allowed endings are .gif and .mp4")
    actor, cfg = load_actor(run_dir, checkpoint)
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # rgb_array rendering needs no screen
    os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
    mujoco = is_mujoco(cfg["env"]["id"])
    if mujoco:
        os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen OpenGL, read when mujoco is first imported
    env = EpisodeEnv(cfg["env"]["id"], render_mode="rgb_array")
    frames, results = [], []
    for i in range(episodes):
        obs, _ = env.reset(seed=eval_reset_seed(cfg["seed"], i))
        frames.append(_first_frame(env) if mujoco and i == 0 else env.render())
        total, length, done = 0.0, 0, False
        while not done and (max_steps is None or length < max_steps):
            with torch.no_grad():
                action = actor(torch.as_tensor(obs, dtype=torch.float32).unsqueeze(0))[0].numpy()
            obs, reward, terminated, truncated, _ = env.step(action)
            frames.append(env.render())
            total += float(reward)
            length += 1
            done = terminated or truncated
        results.append((total, length))
    env.close()
    _write(frames, out, fps)
    return results


def is_mujoco(env_id: str) -> bool:
    """Whether gymnasium's entry point for ``env_id`` is one of its MuJoCo envs."""
    import gymnasium as gym

    return "mujoco" in str(gym.spec(env_id).entry_point)


def _first_frame(env) -> np.ndarray:
    """The first frame of a MuJoCo env, where an offscreen OpenGL (EGL or OSMesa) is what fails if anything does."""
    try:
        return env.render()
    except Exception as e:  # mujoco.FatalError, or gymnasium's viewer half made: no GL context could be created
        # The half-made viewer's __del__ fails again when it is collected; its traceback would bury the one line.
        sys.unraisablehook = lambda _: None
        gl = os.environ.get("MUJOCO_GL")
        raise EnjoyError(f"rendering a MuJoCo env needs an offscreen OpenGL, and MUJOCO_GL={gl} found none "
                         f"({type(e).__name__}): install EGL (Debian: libegl1) and run with MUJOCO_GL=egl, or "
                         "OSMesa (libosmesa6) with MUJOCO_GL=osmesa") from None


def _write(frames: list[np.ndarray], out: Path, fps: int) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix.lower() == ".mp4":
        try:
            import imageio.v3 as iio
        except ImportError:
            raise EnjoyError("writing .mp4 needs imageio with ffmpeg (pip install 'imageio[ffmpeg]'); "
                             "or use --out walker.gif") from None
        iio.imwrite(out, np.stack(frames), fps=fps)
        return
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    images[0].save(out, save_all=True, append_images=images[1:], duration=max(1, round(1000 / fps)), loop=0)
