"""fllwr_gym: tune the landing controller of the FLLWR lunar lander (Yin et al. 2022) in MuJoCo."""

from fllwr_gym.model import load_model
from fllwr_gym.params import LUNAR_GRAVITY, GroundParams, RobotParams

__all__ = ["LUNAR_GRAVITY", "GroundParams", "RobotParams", "load_model"]
__version__ = "0.1.0"
