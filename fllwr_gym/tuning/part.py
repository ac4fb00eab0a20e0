"""What the tuning tools need of a landing system beyond its landing: two parts, each a protocol, reached
as attributes of a system, and :class:`TunableSystem`, their composition with the landing contract.

* :class:`TuningPart` (``system.tuning``): the objectives and margins a study maximises, the metrics it
  keeps, the default tuned set, the landing a sweep runs and its replay, the atlas axes and the
  condition grids' values;
* :class:`Presentation` (``system.presentation``): presets, the command lines' options, one-line
  descriptions and the atlas's titles and ratios."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, Protocol, TypeVar

from fllwr_gym.param_sets import StoredSystem
from fllwr_gym.task import Landing

__all__ = ["Presentation", "TunableSystem", "TuningPart"]

C = TypeVar("C")
P = TypeVar("P")
O = TypeVar("O")  # noqa: E741


class TuningPart(Protocol[C, P, O]):
    """The sweeps', the atlas's and the robustness runs' view of a system (``system.tuning``)."""

    objective_names: Mapping[str, tuple[str, ...]]
    """The values of each objective mode (``"margins"``, ``"reward"``), all maximised."""
    margin_names: tuple[str, ...]
    summary_metrics: tuple[str, ...]
    """The metrics an atlas cell and a robustness row keep."""
    axes: tuple[str, ...]
    """The condition fields an atlas grid spans (the first is the descent velocity)."""
    rounds_params: bool
    """Whether a landed set is the suggested one rounded through the float32 action (the study then
    records the landed set, its action and the reward)."""
    replays: bool
    """Whether :meth:`replay` gives a time series to plot (the base-vs-best landing comparison)."""

    def default_tuned(self) -> tuple[str, ...]: ...

    def lander(self, options: O) -> Callable[[C, P], Landing[P]]:
        """A sweep's landing with ``options`` (reusable)."""
        ...

    def replay(self, conditions: C, params: P) -> Any: ...

    def check(self, conditions: object, base: object, options: object) -> None:
        """Raise ``ValueError`` when a spec's parts are not this system's types."""
        ...

    def with_axes(self, base: C, values: Mapping[str, Any]) -> C:
        """``base`` with the fields in ``values`` replaced (flat names: the atlas axes, ``--vz``'s field,
        ``ground_stiffness``, ...)."""
        ...

    def axis_values(self, conditions: C) -> dict[str, float]: ...

    def velocity_limits(self) -> tuple[float, float]: ...


class Presentation(Protocol[C, O]):
    """A system in the command lines' words (``system.presentation``)."""

    presets: Mapping[str, C]
    """Named descent conditions (``--preset``); may be empty."""
    parameter_ratios: tuple[tuple[str, str], ...]
    """(numerator, denominator) parameter pairs whose ratios the atlas also plots; may be empty."""

    def atlas_title(self, criteria: Mapping[str, Any]) -> str:
        """The atlas figure's title, given the saved options' ``criteria`` (empty if it has none)."""
        ...

    def options_from_flags(
        self,
        duration: float | None = None,
        start: str | None = None,
        torque_limit: float | None = None,
        bounce_limit: float | None = None,
    ) -> O:
        """The options of the command lines' flags (None: the default; a flag the system has no use for
        is ignored)."""
        ...

    def describe(self, conditions: C) -> str: ...

    def summary(self, metrics: Mapping[str, Any]) -> str: ...


class TunableSystem(StoredSystem[C, P, O], Protocol):
    """A system the tuning tools drive: its landing, its dict forms (studies and files), its
    :class:`TuningPart` and its :class:`Presentation`."""

    @property
    def tuning(self) -> TuningPart[C, P, O]: ...

    @property
    def presentation(self) -> Presentation[C, O]: ...
