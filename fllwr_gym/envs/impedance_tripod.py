"""``ImpedanceTripodLanding-v0``: the impedance filter of 001's tripod lander (Sec. 6) for a descent."""

from __future__ import annotations

from fllwr_gym.envs.impedance_leg import ImpedanceLegLandingEnv
from fllwr_gym.impedance_leg.params import (
    ConditionBounds,
    Criteria,
    ImpedanceBounds,
    SimOptions,
    TripodParams,
)

__all__ = ["ImpedanceTripodLandingEnv"]


class ImpedanceTripodLandingEnv(ImpedanceLegLandingEnv):
    """
    ## Description

    The tripod lander of seed 001 Sec. 6: a main mass of m_l = 90 kg (three times the single leg's
    30 kg, Sec. 2) sliding vertically (zero pitch, Sec. 2) on three copies of the single leg at 120°,
    every leg running its own impedance controller (Eq. 9-14) with the same filter parameters, the
    computed torque of Eq. 14 using the coupled 7-DoF model (Schur complement on the main mass). One
    step simulates the whole landing; peak torques, foot bounce and slip are the largest over the legs.
    By symmetry each leg carries a third of the main mass, so a vertical descent lands as the single leg
    does (``tests/test_impedance_leg.py`` checks this).

    ## Action Space

    As ``ImpedanceLegLanding-v0``: ``Box(-1, 1, (6,), float32)``, log-scaled onto
    (m_fx, m_fy [kg], b_fx, b_fy [N·s/m], k_fx, k_fy [N/m]) within ``ImpedanceBounds``.

    ## Observation Space

    As ``ImpedanceLegLanding-v0``: ``Box(-1, 1, (4,), float32)``, (release velocity [m/s], gravity
    [m/s², log], ground stiffness [N/m, log], ground damping [N·s/m, log]) normalised onto
    ``ConditionBounds``.

    ## Rewards

    As ``ImpedanceLegLanding-v0``: ``reward_soft + reward_bounce + reward_torque + reward_failure``,
    each in ``info`` with the metrics and the constraints ``constraint_torque`` [N·m] and
    ``constraint_bounce`` [m] (≤ 0 feasible).

    ## Starting State

    As ``ImpedanceLegLanding-v0``: conditions sampled within ``ConditionBounds`` or given by
    ``options={"conditions": ...}``; released 10.85 m up, legs in the initial posture.

    ## Episode End

    One step: ``terminated=True``.

    ## Arguments

    | Argument | Default | Meaning |
    |----------|---------|---------|
    | ``lander`` | ``TripodParams()`` | three legs at 120°, hips on the body axis (``hip_radius`` 0 m) |
    | ``options`` | ``SimOptions()`` | timestep [s], window after touchdown [s], ground law |
    | ``criteria`` | ``Criteria()`` | torque limit 100 N·m, bounce limit 0.8 m (001 Sec. 4) |
    | ``action_bounds`` | ``ImpedanceBounds()`` | ranges of the action |
    | ``condition_bounds`` | ``ConditionBounds()`` | ranges of the sampled conditions and the observation |
    | ``soft_weight``, ``bounce_weight`` | 1.0, 1.0 | reward weights [-] |
    | ``torque_weight``, ``failure_penalty`` | 0.1, 10.0 | reward weights [-] |
    """

    def __init__(
        self,
        lander: TripodParams | None = None,
        options: SimOptions | None = None,
        criteria: Criteria | None = None,
        action_bounds: ImpedanceBounds | None = None,
        condition_bounds: ConditionBounds | None = None,
        soft_weight: float = 1.0,
        bounce_weight: float = 1.0,
        torque_weight: float = 0.1,
        failure_penalty: float = 10.0,
    ) -> None:
        lander = TripodParams() if lander is None else lander
        if not isinstance(lander, TripodParams):
            raise ValueError(f"lander must be a TripodParams, got {lander!r}")
        super().__init__(
            lander,
            options,
            criteria,
            action_bounds,
            condition_bounds,
            soft_weight,
            bounce_weight,
            torque_weight,
            failure_penalty,
        )
