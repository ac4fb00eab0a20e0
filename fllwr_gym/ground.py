"""The Kelvin-Voigt ground both landers land on (:class:`GroundParams`): stiffness, damping, friction.

The FLLWR's :class:`~fllwr_gym.fllwr.params.DescentConditions` and the impedance lander's conditions each
hold one; the default is the ground of the FLLWR paper's landings (000 Sec. 5)."""

from __future__ import annotations

from dataclasses import dataclass

from fllwr_gym.provenance import param, validate

__all__ = ["GroundParams"]


@dataclass(frozen=True)
class GroundParams:
    """The Kelvin-Voigt ground and its friction."""

    stiffness: float = param(
        12000.0, unit="N/m", source="000 Sec. 5 (K_g)", doc="ground stiffness", positive=True
    )
    damping: float = param(2000.0, unit="N·s/m", source="000 Sec. 5 (B_g)", doc="ground damping", low=0.0)
    friction: float = param(
        0.8,
        unit="-",
        source="assumed (000 Sec. 3.3 assumes no slipping; regolith-like Coulomb coefficient)",
        doc="Coulomb friction coefficient foot-ground",
        positive=True,
    )

    def __post_init__(self) -> None:
        validate(self)
