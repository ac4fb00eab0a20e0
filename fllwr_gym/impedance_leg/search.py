"""The parameter search of 001 Sec. 4: which impedance sets give a soft landing at which descent velocity.

* :func:`grid_search` (Fig. 2): for each descent velocity, every combination of a grid of (b_fx, b_fy,
  k_fx, k_fy) at fixed m_fx = m_fy (Sec. 4 fixes both at 10 kg), and whether both peak joint torques
  stay under ``Criteria.torque_limit`` and the bounce of the main mass under ``Criteria.bounce_limit``.
* :func:`velocity_sweep` (Sec. 4's range for Case A, Fig. 3): for one parameter set, which descent
  velocities land softly; :func:`fllwr_gym.fllwr.simulation.metrics.flagged_runs` writes the result the way
  the paper does.

Every landing is one call of :func:`simulate_impedance_landing`; ``workers > 1`` spreads the calls over
processes (:func:`fllwr_gym.parallel.parallel_map`: results identical to a serial run, in the same order).
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from fllwr_gym.impedance_leg.params import (
    PAPER_CONDITIONS,
    Criteria,
    ImpedanceConditions,
    ImpedanceParams,
    LegParams,
    SimOptions,
    TripodParams,
)
from fllwr_gym.impedance_leg.simulate import simulate_impedance_landing
from fllwr_gym.parallel import parallel_map

__all__ = ["SearchRow", "grid_search", "run_landings", "velocity_sweep"]

_ROW_METRICS = (
    "peak_torque_hip",
    "peak_torque_knee",
    "peak_torque",
    "bounce_height",
    "foot_bounce",
    "slip",
    "soft_landing",
    "torque_ok",
    "success",
    "constraint_torque",
    "constraint_bounce",
    "failure_reason",
)


@dataclass(frozen=True)
class SearchRow:
    """One landing of a search: its velocity, parameters and the metrics the search judges."""

    velocity: float
    params: ImpedanceParams
    metrics: dict[str, float | bool | str]

    @property
    def feasible(self) -> bool:
        """Both torques under the limit and the bounce under its limit (001 Sec. 4)."""
        return bool(self.metrics["success"])

    @property
    def soft(self) -> bool:
        """The bounce under its limit, torques not judged."""
        return bool(self.metrics["soft_landing"])


def _one(
    job: tuple[ImpedanceConditions, ImpedanceParams, LegParams | TripodParams, SimOptions, Criteria],
) -> SearchRow:
    conditions, params, lander, options, criteria = job
    metrics = simulate_impedance_landing(conditions, params, lander, options, criteria).metrics
    return SearchRow(conditions.velocity, params, {key: metrics[key] for key in _ROW_METRICS})


def run_landings(
    jobs: Sequence[
        tuple[ImpedanceConditions, ImpedanceParams, LegParams | TripodParams, SimOptions, Criteria]
    ],
    workers: int = 1,
) -> list[SearchRow]:
    """Simulate every (conditions, params, lander, options, criteria) job on ``workers`` processes
    (:func:`~fllwr_gym.parallel.parallel_map`); rows in the jobs' order."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers!r}")
    return parallel_map(_one, jobs, workers, what="landing")


def _velocities(velocities: Iterable[float]) -> list[float]:
    values = [float(v) for v in velocities]
    if not values:
        raise ValueError("velocities must not be empty")
    for v in values:
        if not (np.isfinite(v) and v < 0.0):
            raise ValueError(f"descent velocities must be finite and < 0 m/s, got {v!r}")
    return values


def velocity_sweep(
    params: ImpedanceParams,
    velocities: Iterable[float],
    lander: LegParams | TripodParams | None = None,
    options: SimOptions | None = None,
    criteria: Criteria | None = None,
    base: ImpedanceConditions = PAPER_CONDITIONS,
    workers: int = 1,
) -> list[SearchRow]:
    """One landing of ``params`` per descent velocity (release height, gravity and ground from ``base``)."""
    lander = LegParams() if lander is None else lander
    options = SimOptions() if options is None else options
    criteria = Criteria() if criteria is None else criteria
    jobs = [
        (dataclasses.replace(base, velocity=v), params, lander, options, criteria)
        for v in _velocities(velocities)
    ]
    return run_landings(jobs, workers)


def grid_search(
    velocities: Iterable[float],
    damping: Sequence[float],
    stiffness: Sequence[float],
    mass: float = 10.0,
    lander: LegParams | TripodParams | None = None,
    options: SimOptions | None = None,
    criteria: Criteria | None = None,
    base: ImpedanceConditions = PAPER_CONDITIONS,
    workers: int = 1,
) -> list[SearchRow]:
    """Every (b_fx, b_fy) ∈ damping² and (k_fx, k_fy) ∈ stiffness² at m_fx = m_fy = ``mass``, per velocity.

    ``mass`` defaults to 001 Sec. 4's 10 kg. Returns all rows; filter with :attr:`SearchRow.feasible`.
    """
    lander = LegParams() if lander is None else lander
    options = SimOptions() if options is None else options
    criteria = Criteria() if criteria is None else criteria
    if not damping or not stiffness:
        raise ValueError("damping and stiffness grids must not be empty")
    sets = [
        ImpedanceParams(m_fx=mass, m_fy=mass, b_fx=bx, b_fy=by, k_fx=kx, k_fy=ky)
        for bx, by, kx, ky in itertools.product(damping, damping, stiffness, stiffness)
    ]
    jobs = [
        (dataclasses.replace(base, velocity=v), p, lander, options, criteria)
        for v in _velocities(velocities)
        for p in sets
    ]
    return run_landings(jobs, workers)
