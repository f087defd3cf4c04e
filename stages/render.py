"""Stage ``render``: a video of a policy in its MDP, optionally beside the expert in the e-MDP.

MuJoCo renders offscreen (``MUJOCO_GL=egl`` works on machines without a GPU or a display). One
episode of the policy's mean action from an evaluation seed, every ``frame_skip``-th step, the
running return drawn on each frame; with ``expert``, the expert's episode in its own MDP (the
demonstrations' e-MDP) from the same seed, side by side. ``.gif`` is written with Pillow;
``.mp4`` needs ``imageio-ffmpeg``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ailo.errors import AiloError
from ailo.policy_io import load_policy
from ailo.tasks import get_task, make_env, parse_mismatch
from ailo.vec_env import eval_env_seed, run_episodes


def _frames(loaded, task, mismatch: str, seed: int, max_steps: int, frame_skip: int, size: int, label: str):
    """Every ``frame_skip``-th frame of one episode of ``loaded``'s mean action, the running return
    drawn on it; and the episode's return and length."""
    from PIL import Image, ImageDraw

    env = make_env(task, mismatch, render_mode="rgb_array", width=size, height=size)
    frames: list = []
    total = {"ret": 0.0, "t": 0}
    env_step = env.step

    def step(action):
        o, r, term, trunc, info = env_step(action)
        total["ret"] += float(r)
        total["t"] += 1
        return o, r, term, trunc, info

    def on_step(i, e):
        if (total["t"] - 1) % frame_skip == 0:
            img = Image.fromarray(e.render())
            draw = ImageDraw.Draw(img)
            draw.rectangle([0, 0, size, 14], fill=(0, 0, 0))
            draw.text((3, 2), f"{label}  t={total['t']}  return {total['ret']:.0f}", fill=(255, 255, 255))
            frames.append(np.asarray(img))

    env.step = step
    try:
        ep = run_episodes([env], loaded.policy, loaded.normalize, [eval_env_seed(seed, 0)], max_steps, on_step=on_step)
    finally:
        env.close()
    return frames, float(ep.returns[0]), int(ep.lengths[0])


def render(policy: str | Path, out: str | Path, task: str | None = None, mismatch: str | None = None,
           expert: str | Path | None = None, seed: int = 0, max_steps: int = 300, frame_skip: int = 3,
           size: int = 160, fps: int = 30, force: bool = False) -> dict:
    """Write a video of ``policy`` (and ``expert``, side by side) to ``out`` (.gif or .mp4)."""
    from ailo.outputs import check_output_file
    from ailo.stages.collect_expert import resolve_policy_dir

    out = Path(out)
    if out.suffix.lower() not in (".gif", ".mp4"):
        raise AiloError(f"--out {out}: the video must end in .gif or .mp4")
    for name, value, lo in (("--max-steps", max_steps, 1), ("--frame-skip", frame_skip, 1), ("--size", size, 32),
                            ("--fps", fps, 1), ("--seed", seed, 0)):
        if value < lo:
            raise AiloError(f"{name} is {value}: it must be at least {lo}")
    check_output_file(out, lambda p: p.suffix.lower() in (".gif", ".mp4") and _is_video(p), "a video", force=force)
    loaded = load_policy(resolve_policy_dir(policy))
    spec = get_task(task or loaded.meta.get("task"))
    if spec.factory is not None:
        raise AiloError(f"task {spec.name!r} has no MuJoCo scene to render: pass a MuJoCo task's policy")
    mm = str(parse_mismatch(mismatch if mismatch is not None else loaded.meta.get("mismatch", "none"), spec))
    loaded.check_obs_dim(make_env(spec, mm).observation_space.shape[0], str(policy), spec.name)
    frames, ret, length = _frames(loaded, spec, mm, seed, max_steps, frame_skip, size, f"learner {mm}")
    result = {"out": str(out), "task": spec.name, "mismatch": mm, "return": ret, "steps": length}
    if expert is not None:
        ex = load_policy(resolve_policy_dir(expert))
        e_mm = str(parse_mismatch(ex.meta.get("mismatch", "none"), spec))
        ex.check_obs_dim(make_env(spec, e_mm).observation_space.shape[0], str(expert), spec.name)
        e_frames, e_ret, e_len = _frames(ex, spec, e_mm, seed, max_steps, frame_skip, size, f"expert {e_mm}")
        n = max(len(frames), len(e_frames))
        pad = lambda fs: fs + [fs[-1]] * (n - len(fs))  # noqa: E731 - the ended episode holds its last frame
        frames = [np.concatenate([a, b], axis=1) for a, b in zip(pad(frames), pad(e_frames))]
        result.update({"expert_return": e_ret, "expert_steps": e_len})
    _write_video(out, frames, fps)
    result["frames"] = len(frames)
    result["size"] = list(frames[0].shape[1::-1])
    return result


def _is_video(path: Path) -> bool:
    head = path.read_bytes()[:12]
    return head.startswith(b"GIF8") or head[4:8] == b"ftyp"


def _write_video(out: Path, frames: list, fps: int) -> None:
    from ailo.checkpoint import atomic_write

    with atomic_write(out, suffix=out.suffix) as tmp:
        if out.suffix.lower() == ".gif":
            from PIL import Image

            imgs = [Image.fromarray(f) for f in frames]
            imgs[0].save(tmp, format="GIF", save_all=True, append_images=imgs[1:], duration=int(1000 / fps), loop=0)
        else:
            try:
                import imageio.v2 as imageio
                import imageio_ffmpeg  # noqa: F401
            except ImportError:
                raise AiloError("writing .mp4 needs imageio-ffmpeg: pip install imageio-ffmpeg, or write a .gif") from None
            with imageio.get_writer(tmp, format="FFMPEG", fps=fps) as w:
                for f in frames:
                    w.append_data(f)
