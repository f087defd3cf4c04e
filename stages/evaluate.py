"""Stage ``evaluate``: mean/std return of a saved policy over fresh episodes, normalized given demos."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ailo.checkpoint import write_json
from ailo.demos import load_demos
from ailo.errors import AiloError
from ailo.evaluation import Evaluator, summarize
from ailo.outputs import check_output_file
from ailo.policy_io import load_policy
from ailo.tasks import get_task, parse_mismatch
from ailo.stages.collect_expert import resolve_policy_dir


def _is_evaluation(path: Path) -> bool:
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        return False
    return isinstance(data, dict) and {"policy", "returns", "note"} <= set(data)


def _is_metrics(path: Path) -> bool:
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        return False
    return isinstance(data, dict) and set(data) <= set(METRIC_KEYS) and "return" in data


#: The flat keys of ``--metrics`` (the same for an expert and a learner, so ``dvc metrics show``
#: reads as one table): mean and std of the return, normalized return, forward-progress part,
#: whether the policy only survives, mean episode length.
METRIC_KEYS = ("return", "return_std", "normalized", "forward", "only_survives", "length")


def evaluate(policy: str | Path, task: str | None = None, mismatch: str | None = None, episodes: int = 10,
             seed: int = 0, demos: str | Path | None = None, out: str | Path | None = None, force: bool = False,
             metrics: str | Path | None = None) -> dict:
    """Mean/std return of a saved policy's mean action over fresh episodes (normalized given ``demos``);
    with ``out``, also written there (a new file, an earlier evaluation, or with ``force`` any file)."""
    for name, value, lo in (("--episodes", episodes, 1), ("--seed", seed, 0)):
        if value < lo:
            raise AiloError(f"{name} is {value}: it must be at least {lo}")
    if out is not None:
        check_output_file(out, _is_evaluation, "an ailo evaluation", force=force)
    if metrics is not None:
        check_output_file(metrics, _is_metrics, "an ailo metrics file", force=force)
    loaded = load_policy(resolve_policy_dir(policy))
    task = task or loaded.meta.get("task")
    spec = get_task(task)
    mm = parse_mismatch(mismatch if mismatch is not None else loaded.meta.get("mismatch", "none"), spec)
    expert_mean = None
    if demos is not None:
        d = load_demos(demos)
        d.check_task(spec.name)
        expert_mean = d.expert_return_mean
    ev = Evaluator(spec, mm, episodes, seed)
    try:
        loaded.check_obs_dim(ev.vec.observation_space.shape[0], str(policy), task)
        res = ev.run(loaded.policy, loaded.normalize)
    finally:
        ev.close()
    returns = res.returns
    result = {"policy": str(policy), "task": spec.name, "mismatch": str(mm), "seed": seed,
              "returns": [float(r) for r in returns], **summarize(returns, expert_mean),
              **({"forward_mean": float(np.mean(res.forward)), "standing": res.standing}
                 if res.forward is not None else {}),
              "note": "separate episodes, mean action, evaluation seeds disjoint from training"}
    if out is not None:
        write_json(out, result)
    if metrics is not None:
        flat = res.summary(expert_mean)     # return, return_std, length, normalized, forward, standing
        flat["only_survives"] = bool(flat.pop("standing", 0.0))
        write_json(metrics, flat)
    return result
