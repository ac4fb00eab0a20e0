"""The Gymnasium envs of both landers: every env id with its entry point and keyword arguments
(:data:`ENVS`), registered by :func:`register`, which ``import fllwr_gym`` calls.

* ``FLLWRLanding-v0``: :class:`fllwr_gym.envs.landing.FLLWRLandingEnv`;
* ``FLLWRLandingControl-v0``: :class:`fllwr_gym.envs.landing_control.FLLWRLandingControlEnv`, the same
  landing paused every agent step, the compliance schedule re-tuned at each;
* ``ImpedanceLegLanding-v0`` / ``ImpedanceTripodLanding-v0``:
  :class:`fllwr_gym.envs.impedance_leg.ImpedanceLegLandingEnv`, one env class, the tripod's id with
  ``lander=TripodParams()``.

The entry points are strings, so registering imports neither env module.
"""

from __future__ import annotations

from typing import Any, NamedTuple

from fllwr_gym.impedance_leg.params import TripodParams

__all__ = ["CONTROL_ENV_ID", "ENVS", "LANDING_ENV_ID", "EnvEntry", "register"]

LANDING_ENV_ID = "FLLWRLanding-v0"
"""``gym.make(LANDING_ENV_ID)``: :class:`fllwr_gym.envs.landing.FLLWRLandingEnv`."""
CONTROL_ENV_ID = "FLLWRLandingControl-v0"
"""``gym.make(CONTROL_ENV_ID)``: :class:`fllwr_gym.envs.landing_control.FLLWRLandingControlEnv`."""


class EnvEntry(NamedTuple):
    """How one env id is registered."""

    entry_point: str
    """``"module:class"``, imported by ``gym.make``."""
    kwargs: dict[str, Any]
    """The env's keyword arguments (those of ``gym.make`` override them)."""


ENVS: dict[str, EnvEntry] = {
    LANDING_ENV_ID: EnvEntry("fllwr_gym.envs.landing:FLLWRLandingEnv", {}),
    CONTROL_ENV_ID: EnvEntry("fllwr_gym.envs.landing_control:FLLWRLandingControlEnv", {}),
    "ImpedanceLegLanding-v0": EnvEntry("fllwr_gym.envs.impedance_leg:ImpedanceLegLandingEnv", {}),
    "ImpedanceTripodLanding-v0": EnvEntry(
        "fllwr_gym.envs.impedance_leg:ImpedanceLegLandingEnv", {"lander": TripodParams()}
    ),
}
"""Every env id of the package: its entry point and keyword arguments."""


def register() -> None:
    """Register every id of :data:`ENVS` with Gymnasium that is not registered yet (idempotent).

    Without Gymnasium's passive checker (the envs pass ``gymnasium.utils.env_checker.check_env`` in the
    tests): it breaks every later step of an env whose first reset raised (a bad condition value).
    """
    import gymnasium

    for env_id, entry in ENVS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id, entry_point=entry.entry_point, kwargs=dict(entry.kwargs), disable_env_checker=True
            )
