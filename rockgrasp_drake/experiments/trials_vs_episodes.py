"""Do decision trials predict episodes? A method's trial success beside its episodes' success
per action, at the same budget.

A clearing episode decides on piles of every size from the full pile down to the last rock,
and it decides more often where grasps fail. The decision trials' states hold 1 to 11 rocks in
equal numbers. So the trials' rate is compared with the episodes' in two ways:

* as it is (every state size equally often), and
* **reweighted to the episodes' mix**: the trials' rate at each pile size ``n``, weighted by the
  share of the episodes' actions taken on a pile of ``n`` objects (the objects not yet
  delivered to a bin before the action). This is what the trials predict for the episodes.

The difference (reweighted trials − episodes) comes with a bootstrap 95 % interval: states
resampled within each size, and episodes resampled whole (an episode's actions are not
independent draws). The two agree when that interval holds 0.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from rockgrasp_drake.core.errors import InputError

#: Bootstrap resamples of the difference, and their seed (the same intervals every time).
RESAMPLES = 2000
_SEED = 20140727


def episode_actions(episodes_dir: Path) -> dict[tuple[str, int], list[list[tuple[int, bool]]]]:
    """Every episode in ``episodes_dir`` (a Figure 6 folder's ``episodes``) with an evaluation
    budget, by (selector, evaluations): for each episode, each judged action's pile size (the
    objects not yet delivered before it) and whether it succeeded."""
    folder = Path(episodes_dir)
    if not folder.is_dir():
        raise InputError(f"--episodes {episodes_dir}", "a Figure 6 folder with episodes/*.json")
    found: dict[tuple[str, int], list[list[tuple[int, bool]]]] = {}
    for path in sorted(folder.glob("*.json")):
        try:
            episode = json.loads(path.read_text())
        except (OSError, ValueError) as err:
            raise InputError(f"episode {path}", f"a readable episode JSON: {err}") from None
        if episode.get("budget_evals") is None or episode.get("budget_s") is not None:
            continue
        left = int(episode["objects"])
        actions = []
        for action in episode.get("actions_detail", []):
            judged = action.get("referee") or {}
            if judged.get("success") is not None:
                actions.append((left, bool(judged["success"])))
            left -= int(judged.get("delivered") or 0)
        key = (str(episode["selector"]), int(episode["budget_evals"]))
        found.setdefault(key, []).append(actions)
    return found


def _reweighted(by_size: dict[int, np.ndarray], weights: dict[int, float]) -> float:
    """The trials' rate at each size weighted by the episodes' share of actions at it (sizes
    the trials lack are left out and the weights renormalised)."""
    sizes = [n for n in weights if n in by_size and by_size[n].size]
    total = sum(weights[n] for n in sizes)
    return float(sum(weights[n] * by_size[n].mean() for n in sizes) / total) if total else np.nan


def compare(
    trials: dict[int, list[bool]], episodes: list[list[tuple[int, bool]]], rng_seed: int = _SEED
) -> dict:
    """One method and budget: ``trials`` the decision trials' outcomes by pile size,
    ``episodes`` each episode's (pile size, success) per action. Rates, the reweighted rate,
    and the difference with its bootstrap interval (module docstring)."""
    by_size = {n: np.asarray(v, dtype=float) for n, v in trials.items() if v}
    flat = [a for episode in episodes for a in episode]
    if not by_size or not flat:
        return {}
    sizes = [n for n, _ in flat]
    weights = {n: sizes.count(n) / len(sizes) for n in set(sizes)}
    episode_rate = float(np.mean([s for _, s in flat]))
    predicted = _reweighted(by_size, weights)
    rng = np.random.default_rng(rng_seed)
    differences = []
    for _ in range(RESAMPLES):
        picked = [episodes[i] for i in rng.integers(len(episodes), size=len(episodes))]
        actions = [a for episode in picked for a in episode]
        if not actions:
            continue
        resized = [n for n, _ in actions]
        w = {n: resized.count(n) / len(resized) for n in set(resized)}
        resampled = {n: rng.choice(v, size=v.size) for n, v in by_size.items()}
        differences.append(_reweighted(resampled, w) - np.mean([s for _, s in actions]))
    low, high = np.nanpercentile(differences, [2.5, 97.5])
    all_trials = np.concatenate(list(by_size.values()))
    return {
        "states": int(all_trials.size),
        "trials": round(float(all_trials.mean()), 3),
        "trials_reweighted": round(predicted, 3),
        "episodes": len(episodes),
        "actions": len(flat),
        "episodes_per_action": round(episode_rate, 3),
        "difference": round(predicted - episode_rate, 3),
        "ci_low": round(float(low), 3),
        "ci_high": round(float(high), 3),
        "agree": bool(low <= 0.0 <= high),
    }


__all__ = ["RESAMPLES", "compare", "episode_actions"]
