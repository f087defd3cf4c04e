"""Task registry and dynamics mismatch.

A *task* names an environment; a *mismatch* is a string such as ``heavy``, ``drag:3`` or
``heavy:1.5+drag:3`` that turns the expert's MDP (e-MDP) into the learner's (l-MDP). Both are
parsed and validated here and only here.

Adding another Gymnasium MuJoCo task is one entry in :data:`TASKS`.

Mismatch kinds for MuJoCo tasks (applied to the compiled ``MjModel`` after ``make``):

* ``heavy[:k]`` (default k=2): density of every body times k, i.e. ``body_mass`` and
  ``body_inertia`` times k.
* ``light[:k]`` (default k=0.5): ``opt.gravity`` times k.
* ``drag[:k]`` (default k=2): ``dof_damping`` and ``dof_frictionloss`` times k for every dof that is
  not part of the root (the joints of bodies attached to the world: Hopper's rootx/rootz/rooty,
  Ant's and Humanoid's free joint).

Terms compose with ``+``, each kind at most once, factors in [0.01, 100]. After the
change :func:`mujoco.mj_setConst` recomputes the model's derived constants.

The built-in ``grid`` task (paper Appendix A.3) accepts ``none``, ``nodiag`` (a diagonal move leaves the
agent where it is) and ``axis`` (the learner has the four axis moves only); the two do not compose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import gymnasium as gym
import numpy as np

from ailo.errors import AiloError
from ailo.gridworld import GridWorld

import mujoco

# MuJoCo writes warnings to MUJOCO_LOG.TXT in the working directory unless a handler is set;
# route them to Python's warnings so no stage leaves that file behind.
try:  # pragma: no cover - depends on the mujoco build
    import warnings

    mujoco.set_mju_user_warning(lambda msg: warnings.warn(f"MuJoCo: {msg}", RuntimeWarning, stacklevel=1))
except (AttributeError, TypeError):  # a build without the hook: warnings go to MUJOCO_LOG.TXT
    pass


@dataclass(frozen=True)
class TaskSpec:
    """One task: how to make its environment, and its defaults."""

    name: str
    env_id: str | None
    """Gymnasium id for MuJoCo tasks; ``None`` for a built-in task with a ``factory``."""
    max_episode_steps: int = 1000
    demo_transitions: int = 50
    """Default number of expert transitions in a demonstration file (paper A.2)."""
    mismatch_kinds: tuple[str, ...] = ("heavy", "light", "drag")
    factory: Callable[..., gym.Env] | None = field(default=None, compare=False)
    ends_on: str = "failure"
    """What ends an episode before its time limit: ``failure`` (the agent fell: locomotion tasks)
    or ``success`` (the goal was reached: the grid world)."""
    obs_qpos_skip: int | None = 1
    """The observation starts with ``qpos[obs_qpos_skip:]`` then ``qvel`` (Gymnasium's v5 default,
    which leaves out the root's horizontal position): what :func:`set_state_from_obs` needs.
    ``None`` for tasks whose state cannot be set from an observation."""
    entropy_target: float | None = None
    """PPO's entropy target on this task when a run names none (``--ppo entropy-target``); ``None``:
    the action space's (:func:`ailo.nets.default_entropy_target`, ``-|A|``, or ``0.5 log n`` for ``n``
    discrete actions). Hopper's -6 (``-2|A|``) was chosen on tuning seeds (results/hopper_late,
    results/hopper_ent_wide), the grid's 0.2 nats likewise (results/grid_advisor: ``0.5 log n`` is above
    what a walk to the goal needs, and a learner that has found the goal loses it when alpha rises); no
    other task has been screened. Experts (``ailo train-expert``) keep the action space's target, their
    measured recipe."""


TASKS: dict[str, TaskSpec] = {
    "hopper": TaskSpec("hopper", "Hopper-v5", entropy_target=-6.0),
    "halfcheetah": TaskSpec("halfcheetah", "HalfCheetah-v5"),
    "walker": TaskSpec("walker", "Walker2d-v5"),
    "ant": TaskSpec("ant", "Ant-v5", obs_qpos_skip=2),
    "humanoid": TaskSpec("humanoid", "Humanoid-v5", demo_transitions=1000, obs_qpos_skip=2),
    "grid": TaskSpec("grid", None, max_episode_steps=20, demo_transitions=5, mismatch_kinds=("nodiag", "axis"),
                     factory=GridWorld, obs_qpos_skip=None, ends_on="success", entropy_target=0.2),
}

#: The factors a mismatch term may take (beyond them the simulation is no longer physical).
FACTOR_RANGE = (0.01, 100.0)
#: Default factor of each mismatch kind; ``None`` for kinds that take no factor.
MISMATCH_DEFAULTS: dict[str, float | None] = {"heavy": 2.0, "light": 0.5, "drag": 2.0, "nodiag": None,
                                               "axis": None}
#: Kinds that are alternatives to one another and so do not compose, each group with the reason its
#: refusal names.
EXCLUSIVE_KINDS: dict[frozenset[str], str] = {
    frozenset({"nodiag", "axis"}): "both take the diagonal moves away, in two different ways",
}


def get_task(name: str) -> TaskSpec:
    try:
        return TASKS[name]
    except KeyError:
        raise AiloError(f"unknown task {name!r}: use one of {', '.join(TASKS)}") from None


@dataclass(frozen=True)
class Mismatch:
    """A parsed mismatch: an ordered tuple of ``(kind, factor)`` terms; empty means ``none``."""

    terms: tuple[tuple[str, float], ...] = ()

    def factor(self, kind: str) -> float:
        """The product of the factors of every term of ``kind`` (1.0 when absent)."""
        out = 1.0
        for k, f in self.terms:
            if k == kind:
                out *= f
        return out

    def has(self, kind: str) -> bool:
        return any(k == kind for k, _ in self.terms)

    @property
    def is_none(self) -> bool:
        return not self.terms

    def __str__(self) -> str:
        if not self.terms:
            return "none"
        parts = []
        for k, f in self.terms:
            parts.append(k if MISMATCH_DEFAULTS[k] is None else f"{k}:{f:g}")
        return "+".join(parts)


def _mismatch_help(task: TaskSpec | None) -> str:
    """What to write instead of a bad mismatch: the kinds of ``task``, or of every task by group."""

    def forms(kinds: tuple[str, ...]) -> str:
        written = [k if MISMATCH_DEFAULTS[k] is None else f"{k}[:k]" for k in kinds]
        factored = [k for k in kinds if MISMATCH_DEFAULTS[k] is not None]
        if len(factored) > 1:
            return f"{', '.join(written)} or a '+' composition such as {factored[0]}:1.5+{factored[-1]}:3"
        return " or ".join([", ".join(written[:-1]), written[-1]] if len(written) > 1 else written)

    if task is not None:
        return f"use none, {forms(task.mismatch_kinds)}"
    groups: dict[tuple[str, ...], list[str]] = {}
    for spec in TASKS.values():
        groups.setdefault(spec.mismatch_kinds, []).append(spec.name)
    return "use none, " + "; or ".join(f"{forms(kinds)} ({', '.join(names)})" for kinds, names in groups.items())


def parse_mismatch(text: str, task: TaskSpec | str | None = None) -> Mismatch:
    """Parse ``none`` / ``heavy[:k]`` / ``light[:k]`` / ``drag[:k]`` / ``a+b`` into a :class:`Mismatch`.

    With ``task`` given, also check that every kind applies to that task.
    """
    if isinstance(task, str):
        task = get_task(task)
    if not isinstance(text, str):
        raise AiloError(f"mismatch {text!r} is not a string: {_mismatch_help(task)}")
    raw = text.strip().lower()
    if raw in ("", "none"):
        return Mismatch()
    terms = []
    for part in raw.split("+"):
        part = part.strip()
        kind, sep, value = part.partition(":")
        kind = kind.strip()
        if kind == "none":
            raise AiloError(f"'none' cannot be composed with other terms (in {text!r}): write the other terms alone")
        if kind not in MISMATCH_DEFAULTS:
            raise AiloError(f"unknown mismatch {kind!r} in {text!r}: {_mismatch_help(task)}")
        if any(k == kind for k, _ in terms):
            raise AiloError(f"mismatch {kind!r} appears twice in {text!r}: give it once, with the product of the "
                            f"factors (e.g. {kind}:4)")
        default = MISMATCH_DEFAULTS[kind]
        if default is None:
            if sep:
                raise AiloError(f"mismatch {kind!r} takes no factor (got {part!r}): write just {kind!r}")
            factor = 1.0
        elif not sep:
            factor = default
        else:
            try:
                factor = float(value)
            except ValueError:
                raise AiloError(f"mismatch factor {value!r} in {text!r} is not a number: write e.g. {kind}:2") from None
            if not math.isfinite(factor) or factor <= 0:
                raise AiloError(f"mismatch factor in {part!r} must be a positive finite number: write e.g. {kind}:2")
            if not FACTOR_RANGE[0] <= factor <= FACTOR_RANGE[1]:
                raise AiloError(f"mismatch factor in {part!r} is outside [{FACTOR_RANGE[0]:g}, {FACTOR_RANGE[1]:g}], "
                                f"where the simulation stays physical: write e.g. {kind}:2")
        terms.append((kind, factor))
    mm = Mismatch(tuple(terms))
    for group, reason in EXCLUSIVE_KINDS.items():
        both = [k for k, _ in mm.terms if k in group]
        if len(both) > 1:
            raise AiloError(f"mismatches {both[0]!r} and {both[1]!r} do not compose (in {text!r}): {reason}; "
                            f"write one of them")
    if task is not None:
        bad = [k for k, _ in mm.terms if k not in task.mismatch_kinds]
        if bad:
            raise AiloError(
                f"mismatch {bad[0]!r} does not apply to task {task.name!r}: use none or "
                f"{', '.join(task.mismatch_kinds)}"
            )
    return mm


# -- MuJoCo ---------------------------------------------------------------------------------------

def root_dofs(model) -> np.ndarray:
    """Boolean mask over dofs: True for dofs of joints on bodies attached to the world body."""
    mask = np.zeros(model.nv, dtype=bool)
    for j in range(model.njnt):
        body = model.jnt_bodyid[j]
        if model.body_parentid[body] == 0:
            start = model.jnt_dofadr[j]
            width = {0: 6, 1: 3, 2: 1, 3: 1}[int(model.jnt_type[j])]
            mask[start:start + width] = True
    return mask


def apply_mismatch(model, data, mismatch: Mismatch) -> None:
    """Scale the compiled model in place by ``mismatch`` and recompute its derived constants."""
    if mismatch.is_none:
        return
    k = mismatch.factor("heavy")
    if k != 1.0:
        model.body_mass[:] *= k
        model.body_inertia[:] *= k
    g = mismatch.factor("light")
    if g != 1.0:
        model.opt.gravity[:] *= g
    d = mismatch.factor("drag")
    if d != 1.0:
        dofs = ~root_dofs(model)
        model.dof_damping[dofs] *= d
        model.dof_frictionloss[dofs] *= d
    mujoco.mj_setConst(model, data)


def physical_parameters(env: gym.Env) -> dict:
    """The parameters a mismatch touches, as plain JSON-able values."""
    base = env.unwrapped
    if isinstance(base, GridWorld):
        return {"grid_size": base.size, "diagonal_moves": base.allow_diagonal, "actions": int(base.action_space.n)}
    model = base.model
    dofs = ~root_dofs(model)
    return {
        "total_mass": float(model.body_mass.sum()),
        "gravity": [float(v) for v in model.opt.gravity],
        "actuated_dof_damping": [float(v) for v in model.dof_damping[dofs]],
        "actuated_dof_frictionloss": [float(v) for v in model.dof_frictionloss[dofs]],
    }


def make_env(task: TaskSpec | str, mismatch: Mismatch | str = "none", **env_kwargs) -> gym.Env:
    """Create one un-wrapped environment of ``task`` with ``mismatch`` applied.

    Time limits are enforced by :class:`ailo.vec_env.VecEnv` (and :func:`ailo.vec_env.run_episodes`),
    not by a Gymnasium wrapper, so the returned env never truncates by itself.
    """
    task = get_task(task) if isinstance(task, str) else task
    mm = parse_mismatch(mismatch, task) if isinstance(mismatch, str) else mismatch
    if task.factory is not None:
        if task.name == "grid":
            return task.factory(allow_diagonal=not mm.has("nodiag"), axis_only=mm.has("axis"), **env_kwargs)
        return task.factory(**env_kwargs)
    env = gym.make(task.env_id, disable_env_checker=True, **env_kwargs).unwrapped
    apply_mismatch(env.model, env.data, mm)
    return env


def describe(task: str, mismatch: str) -> dict:
    """What a mismatch does: the touched parameters of the e-MDP and of the l-MDP, and the factors."""
    spec = get_task(task)
    mm = parse_mismatch(mismatch, spec)
    e_env, l_env = make_env(spec, Mismatch()), make_env(spec, mm)
    out = {
        "task": spec.name,
        "env_id": spec.env_id,
        "mismatch": str(mm),
        "factors": {kind: mm.factor(kind) for kind in spec.mismatch_kinds if MISMATCH_DEFAULTS[kind] is not None},
        "e_mdp": physical_parameters(e_env),
        "l_mdp": physical_parameters(l_env),
    }
    e_env.close()
    l_env.close()
    return out


def set_state_from_obs(env: gym.Env, task: TaskSpec, obs: np.ndarray) -> np.ndarray:
    """Put a MuJoCo env into the state an observation shows (the left-out root position at 0) and
    return the env's observation of it. Used to probe one step from an expert state in the l-MDP
    (a diagnostic: no algorithm trains on resets). Velocities the observation clips stay clipped."""
    if task.obs_qpos_skip is None:
        raise AiloError(f"task {task.name!r} cannot be put into the state of an observation")
    base = env.unwrapped
    k, nq, nv = task.obs_qpos_skip, base.model.nq, base.model.nv
    qpos = np.zeros(nq)
    qpos[k:] = obs[: nq - k]
    qvel = np.asarray(obs[nq - k: nq - k + nv], dtype=np.float64)
    base.set_state(qpos, qvel)
    return np.asarray(base._get_obs(), dtype=np.float64)
