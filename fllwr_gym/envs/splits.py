"""Evaluation splits of a contextual env in the manner of CARL (Benjamins et al., "Contextualize Me -- The
Case for Context in Reinforcement Learning", TMLR 2023): which conditions a policy trains on and which
it is tested on.

:class:`ContextSplits` takes an env's condition space (its ``condition_ranges``: the observation box)
and three restrictions of it, and draws the conditions of each split:

* ``"iid"``: the training distribution itself (the env's ranges, each field of ``train`` within its
  sub-range, no draw inside a ``gaps`` interval): what :class:`SplitTraining` lets the env draw;
* ``"interpolation"``: every field of ``gaps`` inside its gap, the others as in training: values
  between trained ones that training never drew;
* ``"extrapolation"``: every field of ``train`` beyond its training sub-range but inside the env's
  range, the others as in training. The observation box is the env's range, so these conditions are
  observed (an env refuses a condition outside its box): the policy reads values it never trained on;
* ``"hidden"``: every field of ``hidden`` (a field the env does not observe: named in its ``hidden``
  or varied by no range) drawn from the range given, the others as in training: context that changes
  the landing unseen (``info["unobserved_changes"]`` names it).

Each gap or sub-range applies to every component of a field (the four ``foot_offsets``); a log-scaled
range's restrictions are taken in its log scale, so the draws keep the range's own distribution.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from fllwr_gym.task import ConditionRange, ConditionSpace

__all__ = ["SPLITS", "ContextSplits", "SplitTraining"]

SPLITS: tuple[str, ...] = ("iid", "interpolation", "extrapolation", "hidden")
"""The splits :meth:`ContextSplits.draw` draws (module docstring)."""


def _unit(r: ConditionRange, value: float) -> float:
    """``value`` on the range's own draw scale, 0 at ``low`` and 1 at ``high``."""
    return (r.normalise(value) + 1.0) / 2.0


def _value(r: ConditionRange, u: float) -> float:
    if r.high == r.low:
        return r.low
    value = r.low * (r.high / r.low) ** u if r.log else r.low + (r.high - r.low) * u
    value = min(max(value, r.low), r.high)
    return float(round(value)) if r.integer else value


def _draw(r: ConditionRange, pieces: list[tuple[float, float]], rng: np.random.Generator) -> Any:
    """One value per component, uniform on the union of ``pieces`` (intervals of the unit scale)."""
    lengths = np.array([b - a for a, b in pieces])
    draws = []
    for _ in r.components:
        k = int(rng.choice(len(pieces), p=lengths / lengths.sum())) if len(pieces) > 1 else 0
        a, b = pieces[k]
        draws.append(_value(r, a + (b - a) * float(rng.uniform())))
    return tuple(draws) if len(draws) > 1 else draws[0]


@dataclass(frozen=True)
class ContextSplits:
    """The splits of ``space`` (an env's :class:`ConditionSpace`) around ``base`` (its base conditions).

    ``train``: ``{field: (low, high)}`` inside the env's range, what training draws (the rest of the
    range is the extrapolation split); ``gaps``: ``{field: (low, high)}`` strictly inside the training
    range, held out of training (the interpolation split); ``hidden``: ``{field: (low, high)}`` of
    fields the env does not observe (the hidden-context split), checked against the fields' admissible
    ranges by ``hidden_space`` (a condition space of those fields: ``system.condition_space(hidden)``).
    ``ValueError`` naming a field that fits none of these."""

    space: ConditionSpace[Any]
    base: Any
    train: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    gaps: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    hidden: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    hidden_space: ConditionSpace[Any] | None = None

    def __post_init__(self) -> None:
        ranges = {r.name: r for r in self.space.ranges}
        for what, given in (("train", self.train), ("gaps", self.gaps)):
            for name, (low, high) in given.items():
                r = ranges.get(name)
                if r is None or name in self.space.hidden:
                    raise ValueError(f"{what} names {name!r}, which the env does not observe")
                if not r.low <= low < high <= r.high:
                    raise ValueError(
                        f"{what}[{name!r}] = {(low, high)} must be an interval inside the env's range "
                        f"[{r.low}, {r.high}]"
                    )
        for name, (low, high) in self.gaps.items():
            t_low, t_high = self.train.get(name, (ranges[name].low, ranges[name].high))
            if not t_low < low < high < t_high:
                raise ValueError(
                    f"gaps[{name!r}] = {(low, high)} must lie inside training's ({t_low}, {t_high})"
                )
        observed = {r.name for r in self.space.observed}
        seen = sorted(set(self.hidden) & observed)
        if seen:
            raise ValueError(f"hidden names {seen}, which the env observes (their split: extrapolation)")
        if self.hidden and self.hidden_space is None:
            raise ValueError("hidden needs hidden_space (system.condition_space(hidden))")
        if self.hidden_space is not None:
            given = {r.name for r in self.hidden_space.ranges}
            if given != set(self.hidden):
                raise ValueError(f"hidden_space varies {sorted(given)}, hidden names {sorted(self.hidden)}")

    def _pieces(self, r: ConditionRange, split: str) -> list[tuple[float, float]]:
        """The intervals (unit scale) that ``split`` draws ``r`` from."""
        t_low, t_high = (_unit(r, v) for v in self.train.get(r.name, (r.low, r.high)))
        if split == "interpolation" and r.name in self.gaps:
            g_low, g_high = (_unit(r, v) for v in self.gaps[r.name])
            return [(g_low, g_high)]
        if split == "extrapolation" and r.name in self.train:
            pieces = [(0.0, t_low), (t_high, 1.0)]
            return [(a, b) for a, b in pieces if b > a]
        if r.name in self.gaps:
            g_low, g_high = (_unit(r, v) for v in self.gaps[r.name])
            return [(t_low, g_low), (g_high, t_high)]
        return [(t_low, t_high)]

    def draw_one(self, split: str, rng: np.random.Generator) -> Any:
        """One condition of ``split`` (one of :data:`SPLITS`) drawn with ``rng``."""
        if split not in SPLITS:
            raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
        needs = {"interpolation": self.gaps, "extrapolation": self.train, "hidden": self.hidden}
        if split in needs and not needs[split]:
            what = {"interpolation": "gaps", "extrapolation": "train", "hidden": "hidden"}[split]
            raise ValueError(f"the {split} split needs {what}; none given")
        values = {r.name: _draw(r, self._pieces(r, split), rng) for r in self.space.ranges}
        if split == "hidden" and self.hidden_space is not None:
            for r in self.hidden_space.ranges:
                r = dataclasses.replace(r, low=self.hidden[r.name][0], high=self.hidden[r.name][1])
                values[r.name] = _draw(r, [(0.0, 1.0)], rng)
        return self.space.replace(self.base, values)

    def draw(self, split: str, n: int, seed: int) -> list[Any]:
        """``n`` conditions of ``split`` from ``numpy.random.default_rng(seed)`` (same seed, same list)."""
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ValueError(f"n must be an int >= 1, got {n!r}")
        rng = np.random.default_rng(seed)
        return [self.draw_one(split, rng) for _ in range(n)]

    @classmethod
    def of_env(cls, env: Any, **restrictions: Any) -> ContextSplits:
        """The splits of a ``ConditionToParamsEnv`` (its condition space and base conditions);
        ``restrictions``: ``train``, ``gaps``, ``hidden`` (the hidden fields' space made by the env's
        system)."""
        env = env.unwrapped
        hidden = restrictions.get("hidden") or {}
        hidden_space = env.system.condition_space(dict(hidden)) if hidden else None
        return cls(env.condition_space, env.base_conditions, hidden_space=hidden_space, **restrictions)


class SplitTraining(gym.Wrapper):
    """``env`` drawing its conditions from the ``"iid"`` split of ``splits`` (gaps and the extrapolation
    band left out) with its own generator (seeded by ``reset(seed=...)``); conditions given in
    ``reset``'s options are landed as given."""

    def __init__(self, env: gym.Env, splits: ContextSplits) -> None:
        super().__init__(env)
        self.splits = splits

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        if options and options.get("conditions") is not None:
            return self.env.reset(seed=seed, options=options)
        if seed is not None:
            self.env.reset(seed=seed)
        conditions = self.splits.draw_one("iid", self.env.unwrapped.np_random)
        return self.env.reset(options={**(options or {}), "conditions": conditions})
