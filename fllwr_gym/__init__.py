"""fllwr_gym: tune the landing controller of the FLLWR lunar lander (Yin et al. 2022) in MuJoCo."""

# First: without a display and without MUJOCO_GL, importing _gl sets MUJOCO_GL=egl or osmesa before
# anything below imports mujoco (which reads it once, at import).
from fllwr_gym import _gl  # noqa: F401
from fllwr_gym.envs import LANDING_ENV_ID
from fllwr_gym.envs import register as _register_envs
from fllwr_gym.fllwr.model import load_model
from fllwr_gym.fllwr.objectives import (
    CONSTRAINT_NAMES,
    REWARD_TERMS,
    RewardWeights,
    landing_constraints,
    landing_reward,
    total_reward,
)
from fllwr_gym.fllwr.params import (
    BASELINE_PARAMS,
    LUNAR_GRAVITY,
    PAPER_CASES,
    ComplianceParams,
    DescentConditions,
    GroundParams,
    RobotParams,
)
from fllwr_gym.fllwr.params.faults import Faults
from fllwr_gym.fllwr.simulation.batch import simulate_landings
from fllwr_gym.fllwr.simulation.simulate import (
    LandingResult,
    SimulationOptions,
    landing_model,
    simulate_landing,
)
from fllwr_gym.fllwr.spaces import DEFAULT_TUNED
from fllwr_gym.parameter_space import ParameterSpace

__all__ = [
    "BASELINE_PARAMS",
    "CONSTRAINT_NAMES",
    "DEFAULT_TUNED",
    "LANDING_ENV_ID",
    "LUNAR_GRAVITY",
    "PAPER_CASES",
    "REWARD_TERMS",
    "ComplianceParams",
    "DescentConditions",
    "Faults",
    "GroundParams",
    "LandingResult",
    "ParameterSpace",
    "RewardWeights",
    "RobotParams",
    "SimulationOptions",
    "landing_constraints",
    "landing_model",
    "landing_reward",
    "load_model",
    "simulate_landing",
    "simulate_landings",
    "total_reward",
]
__version__ = "0.1.0"

_register_envs()  # every env id of fllwr_gym.envs.ENVS
