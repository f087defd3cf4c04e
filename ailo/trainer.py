"""The training loop shared by every algorithm, and the one place that holds a run's whole state.

:class:`Trainer` owns the vectorized l-MDP, MaxEnt PPO (policy, critic, optimizers, normalizers,
alpha), the algorithm's own networks, the NumPy and torch RNGs, the counters and the metric rows.
:meth:`Trainer.state_dict` returns all of it, so a checkpoint taken at an iteration boundary resumes
a killed run with results identical to an uninterrupted one.
"""

from __future__ import annotations

import csv
import io
import math
import time
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from ailo.algorithms import Context, build_params, get_algorithm
from ailo.algorithms.base import INPUTS
from ailo.checkpoint import atomic_write, load_state, save_state
from ailo.config import check_field, setting, to_dict, values_before
from ailo.demos import Demos
from ailo.errors import AiloError
from ailo.evaluation import Evaluator
from ailo.nets import default_entropy_target
from ailo.tblog import write_events
from ailo.ppo import MaxEntPPO, PPOConfig
from ailo.rollout import collect
from ailo.vec_env import make_vec_env
from ailo.tasks import get_task, make_env, parse_mismatch


@dataclass
class TrainConfig:
    """One training run."""

    task: str = setting("hopper", "Task name (ailo.tasks.TASKS).")
    mismatch: str = setting("none", "The l-MDP: the mismatch applied to the task where the learner acts.")
    algo: str = setting("rl", "Algorithm name (ailo.algorithms).")
    steps: int = setting(1_000_000, "Training env steps (rounded up to whole iterations).", min=1, max=10**12)
    seed: int = setting(0, "Seed of every random number generator of the run.", min=0, max=2**31 - 1)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    algo_params: dict = field(default_factory=dict)
    """Overrides of the algorithm's ``Params`` dataclass (dash- or underscore-case keys)."""
    eval_every: int = setting(20, "Evaluate every this many iterations (0: only at the end).", min=0)
    eval_episodes: int = setting(5, "Episodes per evaluation during training.", min=1)
    final_eval_episodes: int = setting(10, "Episodes of the final evaluation.", min=1)
    checkpoint_every: int = setting(10, "Write a resumable checkpoint every this many iterations (0: only at the "
                                        "end).", min=0)

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.metadata:
                check_field(f, getattr(self, f.name))
        spec = get_task(self.task)
        parse_mismatch(self.mismatch, spec)

    @property
    def iterations(self) -> int:
        return max(1, math.ceil(self.steps / self.ppo.batch_size))

    def to_dict(self) -> dict:
        d = asdict(self)
        d["ppo"]["hidden"] = list(self.ppo.hidden)
        return d

    @staticmethod
    def from_dict(d: dict) -> "TrainConfig":
        d = dict(d)
        ppo = dict(d.pop("ppo", {}))
        if "hidden" in ppo:
            ppo["hidden"] = tuple(ppo["hidden"])
        return TrainConfig(ppo=PPOConfig(**ppo), **d)


def _nanmean(xs) -> float:
    """Mean of the non-NaN values (NaN if there are none)."""
    xs = [x for x in xs if not math.isnan(x)]
    return float(np.mean(xs)) if xs else float("nan")


def _keyed(prefix: str, values: dict) -> dict:
    """Settings as the fingerprint names them: ``prefix`` + the dash-case key."""
    return {f"{prefix}{k.replace('_', '-')}": v for k, v in values.items()}


def _show(v) -> str:
    return ",".join(map(str, v)) if isinstance(v, (list, tuple)) else repr(v) if isinstance(v, str) else str(v)


def trained_entropy_target(fingerprint: dict, act_space) -> float:
    """The entropy target a checkpoint's fingerprint was trained with: its number, or, in fingerprints
    written before they held the applied target (``None``), the action space's, which "none" meant then."""
    target = fingerprint.get("ppo.entropy-target")
    return default_entropy_target(act_space) if target is None else float(target)


def checkpoint_entropy_target(checkpoint: str | Path, task: str, mismatch: str) -> float | None:
    """:func:`trained_entropy_target` of the checkpoint in folder ``checkpoint`` of a run of ``task`` under
    ``mismatch``, for a run folder whose ``config.json`` was written before it held the applied target; None
    where the folder holds no checkpoint. Raises :class:`AiloError` where the checkpoint cannot be read."""
    state = read_checkpoint(checkpoint)
    return None if state is None else state_entropy_target(state, task, mismatch)


def read_checkpoint(folder: str | Path) -> dict | None:
    """The trainer state (:meth:`Trainer.state_dict`) saved in checkpoint folder ``folder``; None where the
    folder holds no checkpoint. Raises :class:`AiloError` where it cannot be read."""
    if not (Path(folder) / "trainer.json").exists():
        return None
    return load_state(folder, "trainer", kind="checkpoint")


def state_entropy_target(state: dict, task: str, mismatch: str) -> float:
    """:func:`trained_entropy_target` of a loaded checkpoint ``state`` (:meth:`Trainer.state_dict`) of a run of
    ``task`` under ``mismatch``. The task's env is built only for a fingerprint that predates the target too
    (its action space says what "none" meant)."""
    fingerprint = state.get("fingerprint") or {}
    if fingerprint.get("ppo.entropy-target") is not None:
        return trained_entropy_target(fingerprint, None)
    env = make_env(task, mismatch)
    try:
        return trained_entropy_target(fingerprint, env.action_space)
    finally:
        env.close()


class Trainer:
    """Runs ``cfg.algo`` in ``cfg.task`` under ``cfg.mismatch``; see the module docstring."""

    def __init__(self, cfg: TrainConfig, demos: Demos | None = None, red=None):
        self.cfg = cfg
        self.spec = get_task(cfg.task)
        self.mismatch = parse_mismatch(cfg.mismatch, self.spec)
        algo_cls = get_algorithm(cfg.algo)
        params = build_params(algo_cls.Params, cfg.algo_params, what=f"--algo {cfg.algo}")
        given = {"demos": demos, "red": red}
        for need in algo_cls.requires:
            if given.get(need) is None:
                raise AiloError(f"algorithm {cfg.algo!r} needs {INPUTS[need]}")
        torch.manual_seed(cfg.seed)
        self.rng = np.random.default_rng(cfg.seed)
        self.torch_gen = torch.Generator().manual_seed(cfg.seed)
        self.vec = make_vec_env(self.spec, self.mismatch, cfg.ppo.n_envs, cfg.seed, cfg.ppo.env_workers)
        if cfg.ppo.entropy_target is None and self.spec.entropy_target is not None:
            # the task's own target, written into the run's config as the number it is
            cfg = self.cfg = replace(cfg, ppo=replace(cfg.ppo, entropy_target=self.spec.entropy_target))
        if demos is not None:
            demos.check_task(self.spec.name, self.vec.observation_space.shape[0])
        self.demos, self.red = demos, red
        self.vec.reset()
        self.ppo = MaxEntPPO(self.vec.observation_space, self.vec.action_space, cfg.ppo, cfg.iterations)
        ctx = Context(self.ppo, self.vec.observation_space, self.vec.action_space, self.rng, self.torch_gen, demos, red,
                      cfg.ppo.policy, make_env=lambda: make_env(self.spec, self.mismatch), task=self.spec,
                      gamma=cfg.ppo.gamma)
        self.algo = algo_cls(ctx, params)
        self.params = params
        self.expert_mean = demos.expert_return_mean if demos is not None else None
        self.iteration = 0
        self.env_steps = 0
        self.episodes = 0
        self.wall_time = 0.0
        self.started_at = time.time()
        """When the run started (wall clock): the time origin of its TensorBoard events."""
        self.rows: list[dict] = []
        self.best: dict | None = None
        """The learner with the best evaluation return so far: ``{iteration, eval_return, policy, obs_norm}``.
        Model selection by true return is only legitimate where the true reward is allowed (expert
        training); imitation runs report the final policy."""
        self._evaluator: Evaluator | None = None

    # -- evaluation -----------------------------------------------------------------------------
    def evaluate(self, episodes: int) -> dict:
        """Mean-action returns of the learner (and of the algorithm's extra policies) in the l-MDP."""
        if self._evaluator is None or self._evaluator.episodes != episodes:
            if self._evaluator is not None:
                self._evaluator.close()
            self._evaluator = Evaluator(self.spec, self.mismatch, episodes, self.cfg.seed)
        out = {}
        policies = {"eval": (self.ppo.policy, self.ppo.normalize)}
        policies.update({k: (pol, norm.normalize) for k, (pol, norm) in self.algo.extra_policies().items()})
        record = self.algo.scores_episodes
        for name, (pol, normalize) in policies.items():
            res = self._evaluator.run(pol, normalize, record=record)
            out.update(res.summary(self.expert_mean, prefix=f"{name}_"))
            if record:
                out.update({f"{name}_{k}": v for k, v in self.algo.episode_metrics(res.episodes).items()})
        out.update(self.algo.probe(policies))
        return out

    # -- the loop -------------------------------------------------------------------------------
    def step(self) -> dict:
        """One iteration of Algorithm 1's skeleton; returns its metric row."""
        cfg = self.cfg
        t0 = time.perf_counter()
        self.algo.anneal(self.iteration / cfg.iterations)
        batch = collect(self.vec, self.ppo.policy, self.ppo.normalize, cfg.ppo.n_steps, self.rng)
        t_roll = time.perf_counter() - t0
        metrics = dict(self.algo.update_models(batch))
        reward = self.algo.reward(batch)
        metrics.update(self.algo.update_policy(batch, reward))
        metrics.update(self.algo.after_policy(batch))
        bad = self._not_finite(batch, reward, metrics)
        if bad:
            raise AiloError(f"training diverged at iteration {self.iteration + 1} ({self.env_steps:,} env steps done): "
                            f"{bad} is not finite; the last checkpoint before it is kept: lower the learning rates "
                            f"(--lr, --param disc-lr=...) and start a fresh --out")
        self.iteration += 1
        self.env_steps += batch.n_steps * batch.n_envs
        self.episodes += len(batch.episodes)
        rets = [r for r, _ in batch.episodes]
        row = {
            "iteration": self.iteration,
            "env_steps": self.env_steps,
            "episodes": self.episodes,
            "train_return": _nanmean(rets),
            "train_length": _nanmean([n for _, n in batch.episodes]),
        }
        if self.expert_mean:
            row["train_normalized"] = row["train_return"] / self.expert_mean
        last = self.iteration == cfg.iterations
        if last or (cfg.eval_every and self.iteration % cfg.eval_every == 0):
            row.update(self.evaluate(cfg.final_eval_episodes if last else cfg.eval_episodes))
            if self.best is None or row["eval_return"] > self.best["eval_return"]:
                self.best = {"iteration": self.iteration, "env_steps": self.env_steps,
                             "eval_return": row["eval_return"],
                             "policy": {k: v.clone() for k, v in self.ppo.policy.state_dict().items()},
                             "obs_norm": self.ppo.obs_norm.state_dict()}
        row.update(metrics)
        self.wall_time += time.perf_counter() - t0
        row["rollout_time"] = t_roll
        row["wall_time"] = self.wall_time
        self.rows.append(row)
        return row

    def _not_finite(self, batch, reward: np.ndarray, metrics: dict) -> str | None:
        """What of this iteration is NaN or infinite: observations, the reward, a loss or a parameter."""
        for name in ("obs", "next_obs"):
            if not np.isfinite(getattr(batch, name)).all():
                return f"an observation ({name})"
        if not np.isfinite(reward).all():
            return "the reward"
        for key in ("policy_loss", "value_loss"):
            v = metrics.get(key)
            if isinstance(v, float) and not math.isfinite(v):
                return key
        nets = [("policy", self.ppo.policy), ("critic", self.ppo.value)]
        nets += [(name, getattr(self.algo, name)) for name in self.algo.state
                 if isinstance(getattr(self.algo, name), torch.nn.Module)]
        for name, net in nets:
            if not all(torch.isfinite(p).all() for p in net.parameters()):
                return f"a parameter of the {name}"
        if not math.isfinite(self.ppo.alpha):
            return "alpha"
        return None

    def run(self, out: str | Path | None = None, progress: Callable[[dict], None] | None = None) -> dict:
        """Train to ``cfg.steps``; with ``out``, write curve.csv and checkpoints there as it goes."""
        cfg = self.cfg
        while self.iteration < cfg.iterations:
            row = self.step()
            if progress is not None:
                progress(row)
            if out is not None and cfg.checkpoint_every and self.iteration % cfg.checkpoint_every == 0:
                self.save_checkpoint(Path(out) / "checkpoint")
                self.write_curve(Path(out) / "curve.csv")
        if out is not None:
            self.save_checkpoint(Path(out) / "checkpoint")
            self.write_curve(Path(out) / "curve.csv")
        return self.final_metrics()

    def final_metrics(self) -> dict:
        last = self.rows[-1] if self.rows else {}
        tail = [r["train_return"] for r in self.rows[-10:] if not math.isnan(r["train_return"])]
        out = {
            "task": self.spec.name, "mismatch": str(self.mismatch), "algo": self.cfg.algo, "seed": self.cfg.seed,
            "env_steps": self.env_steps, "iterations": self.iteration, "episodes": self.episodes,
            "wall_time_s": self.wall_time, "steps_per_s": self.env_steps / self.wall_time if self.wall_time else None,
            "train_return_last10": _nanmean(tail),
            "expert_return_mean": self.expert_mean,
        }
        evaluated = tuple(f"{name}_" for name in ("eval", *self.algo.extra_policies()))
        for k, v in last.items():
            if k.startswith(evaluated):
                out[f"final_{k}"] = v
        if self.expert_mean:
            out["train_normalized_last10"] = out["train_return_last10"] / self.expert_mean
        if self.best is not None:
            out["best_eval_return"] = self.best["eval_return"]
            out["best_eval_iteration"] = self.best["iteration"]
        return out

    # -- outputs --------------------------------------------------------------------------------
    def write_curve(self, path: Path) -> None:
        keys: list[str] = []
        for r in self.rows:
            keys.extend(k for k in r if k not in keys)
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=keys, restval="")
        w.writeheader()
        for r in self.rows:
            w.writerow(r)
        with atomic_write(path) as tmp:
            tmp.write_text(buf.getvalue())
        write_events(path.parent, self.rows, self.started_at)     # the same values, for TensorBoard

    def fingerprint(self) -> dict:
        """Everything that shapes the run's numbers, compared on resume: the task, l-MDP, algorithm,
        seed, PPO settings (but the env-process count), the algorithm's resolved settings and the
        versions of its computations (:meth:`Algorithm.computations`), and the content of the
        demonstrations and of RED."""
        # the entropy target as applied (a number), so that "none" compares by what it meant
        ppo = to_dict(replace(self.cfg.ppo, env_workers=1, entropy_target=self.ppo.entropy_target))
        return {"task": self.spec.name, "mismatch": str(self.mismatch), "algo": self.cfg.algo, "seed": self.cfg.seed,
                **_keyed("ppo.", ppo), **_keyed("", to_dict(self.params)), **self.algo.computations(),
                "demos": self.demos.digest() if self.demos is not None else None,
                "red": self.red.digest() if self.red is not None else None}

    def state_dict(self) -> dict:
        return {
            "config": self.cfg.to_dict(),
            "fingerprint": self.fingerprint(),
            "ppo": self.ppo.state_dict(),
            "algo": self.algo.state_dict(),
            "vec": self.vec.state_dict(),
            "rng": self.rng.bit_generator.state,
            "torch_gen": self.torch_gen.get_state(),
            "torch_global": torch.get_rng_state(),
            "counters": {"iteration": self.iteration, "env_steps": self.env_steps, "episodes": self.episodes,
                         "wall_time": self.wall_time, "started_at": self.started_at},
            "rows": self.rows,
            "best": self.best,
        }

    def load_state_dict(self, state: dict) -> None:
        try:
            saved = state["fingerprint"]
            done = int(state["counters"]["iteration"])
        except (KeyError, TypeError, ValueError):
            raise AiloError("checkpoint lacks its fingerprint or counters (written by another version, or corrupt): "
                            "use a fresh --out folder") from None
        # a setting newer than the checkpoint: the writer ran as the setting's ``before`` value does
        before = {**_keyed("ppo.", values_before(self.cfg.ppo)), **_keyed("", values_before(self.params))}
        if isinstance(saved, dict) and saved.get("ppo.entropy-target", 0.0) is None:
            saved = {**saved, "ppo.entropy-target": trained_entropy_target(saved, self.vec.action_space)}
        now = self.fingerprint()
        for key in now:
            if saved.get(key, before.get(key)) != now[key]:
                what = {"demos": "other demonstrations (--demos)", "red": "another RED (--red)"}.get(key)
                if what:
                    raise AiloError(f"checkpoint was written with {what}: pass the files it was trained on, or a "
                                    f"fresh --out folder")
                if key in self.algo.computations():
                    raise AiloError(f"checkpoint was written by a version that computed {key} otherwise, so it would "
                                    f"not resume exactly: use a fresh --out folder")
                if key not in saved and key not in before:
                    raise AiloError(f"checkpoint was written by a version without the setting {key}: use a fresh "
                                    f"--out folder")
                was = f"{key}={_show(saved.get(key, before.get(key)))}" + ("" if key in saved else " (by a version "
                                                                             "without the setting)")
                raise AiloError(f"checkpoint was written with {was}, this run asks {key}={_show(now[key])}: pass "
                                f"the same options, or a fresh --out folder")
        if done > self.cfg.iterations:
            done_steps = done * self.cfg.ppo.batch_size
            raise AiloError(f"checkpoint has run {done_steps:,} env steps, more than --steps {self.cfg.steps:,}: "
                            f"--steps may only grow (pass --steps {done_steps} or more)")
        try:
            self.ppo.load_state_dict(state["ppo"])
            self.algo.load_state_dict(state["algo"])
            self.vec.load_state_dict(state["vec"])
            self.rng.bit_generator.state = state["rng"]
            self.torch_gen.set_state(state["torch_gen"])
            torch.set_rng_state(state["torch_global"])
            c = state["counters"]
            self.iteration, self.env_steps = int(c["iteration"]), int(c["env_steps"])
            self.episodes, self.wall_time = int(c["episodes"]), float(c["wall_time"])
            self.started_at = float(c.get("started_at", self.started_at))
            self.rows = [dict(r) for r in state["rows"]]
            self.best = state.get("best")
        except (KeyError, RuntimeError, ValueError, TypeError, IndexError) as e:
            raise AiloError(f"checkpoint does not fit this run ({str(e).splitlines()[0][:80]}): use a fresh "
                            f"--out folder") from None

    def save_checkpoint(self, folder: Path) -> None:
        save_state(folder, "trainer", self.state_dict(), kind="checkpoint", versioned=True)

    def resume(self, folder: Path) -> bool:
        """Load ``folder`` if it holds a checkpoint; returns whether it did."""
        state = read_checkpoint(folder)
        if state is None:
            return False
        self.load_state_dict(state)
        return True

    def close(self) -> None:
        self.vec.close()
        if self._evaluator is not None:
            self._evaluator.close()
