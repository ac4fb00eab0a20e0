"""Trained Stable-Baselines3 policies as parameter maps: descent conditions → compliance parameters.

A policy trained on ``FLLWRLanding-v0`` (``python -m train.policy``) reads the normalised descent
condition and answers with a normalised action, which the env's :class:`~fllwr_gym.ParameterSpace` turns
into a full :class:`~fllwr_gym.ComplianceParams`. Both maps depend on the env's configuration (the
observed ``condition_ranges``, the ``tuned`` fields and their base), which training writes as
``config.json`` beside the model; :func:`load_policy` reads both and checks that the model's spaces are the
env's, so that a user does::

    from fllwr_gym import PAPER_CASES, simulate_landing
    from fllwr_gym.policy import load_policy, policy_params

    policy = load_policy("runs/policy/sac/model.zip")  # config.json beside it
    params = policy_params(policy, PAPER_CASES["parabolic"])
    result = simulate_landing(PAPER_CASES["parabolic"], params, options=policy.sim_options)

Also here: the JSON form of the env arguments (:func:`env_kwargs_to_json`, :func:`env_kwargs_from_json`),
the held-out condition sets (:func:`heldout_conditions`, :func:`save_condition_set`,
:func:`load_condition_set`) and :class:`FixedConditions`, the wrapper that lands a fixed list of
conditions in turn (what the training's ``EvalCallback`` evaluates on).
"""

from __future__ import annotations

import dataclasses
import json
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from fllwr_gym.atomic import write_atomic
from fllwr_gym.envs.landing import FLLWRLandingEnv
from fllwr_gym.errors import UserError
from fllwr_gym.fllwr.objectives import RewardWeights
from fllwr_gym.fllwr.params import PAPER_CASES, ComplianceParams, DescentConditions
from fllwr_gym.fllwr.simulation.simulate import SimulationOptions
from fllwr_gym.param_sets import (
    ParamFileError,
    conditions_from_dict,
    conditions_to_dict,
    options_from_dict,
    params_from_dict,
    params_to_dict,
    read_json,
    refuse_unknown_keys,
)

__all__ = [
    "ALGORITHMS",
    "CALIBRATION_LANDINGS",
    "CALIBRATION_SEED",
    "CONDITION_SET_FORMAT",
    "CONDITION_SET_KEYS",
    "CONFIG_NAME",
    "FEASIBILITY_THRESHOLD",
    "POLICY_FORMAT",
    "PRETRAINED",
    "FeasibilityModel",
    "FixedConditions",
    "LandingPolicy",
    "PolicyLoadError",
    "algorithm_class",
    "atlas_transitions",
    "calibrate_feasibility",
    "check_spaces",
    "critic_values",
    "env_kwargs_from_json",
    "env_kwargs_to_json",
    "fill_replay_buffer",
    "fit_feasibility",
    "heldout_conditions",
    "load_condition_set",
    "load_policy",
    "make_env",
    "policy_params",
    "policy_verdict",
    "read_policy_config",
    "save_condition_set",
]

POLICY_FORMAT = "fllwr_gym.policy/1"
"""Value of the ``format`` key of a policy's ``config.json``."""
CONDITION_SET_FORMAT = "fllwr_gym.conditions/1"
"""Value of the ``format`` key of a held-out condition set file."""
CONDITION_SET_KEYS = ("format", "seed", "env", "run", "conditions")
"""The keys of a held-out condition set file: its format, the seed and env it was drawn with, the run that
wrote it and the conditions."""
CONFIG_NAME = "config.json"
"""The configuration file training writes beside its models (and checkpoints' parent folder)."""
PRETRAINED = Path(__file__).resolve().parents[1] / "models" / "sac-fllwr" / "model.zip"
"""The policy shipped in the repository (``models/sac-fllwr``: the model, its ``config.json`` and a README
with the training command and commit); ``load_policy("pretrained")`` loads it. It lives beside the
package in a clone (an editable install), not inside a built wheel."""
ALGORITHMS: tuple[str, ...] = ("SAC", "PPO", "TD3")
"""The Stable-Baselines3 algorithms ``train.policy`` trains (SAC is the default)."""

_ENV_KEYS = ("tuned", "base_params", "param_ranges", "condition_ranges", "hidden", "base_conditions")
_ENV_KEYS += ("sim_options", "reward_weights")


class PolicyLoadError(UserError, ValueError):
    """A model file or its ``config.json`` that cannot be read (missing, empty, damaged, of the wrong
    layout), or whose spaces do not fit the env it is used with; the message names the path."""


def algorithm_class(name: str) -> type:
    """The Stable-Baselines3 class of ``name`` (one of :data:`ALGORITHMS`, any case)."""
    import stable_baselines3

    key = str(name).upper()
    if key not in ALGORITHMS:
        raise ValueError(f"algorithm must be one of {ALGORITHMS}, got {name!r}")
    return getattr(stable_baselines3, key)


# --- env arguments as JSON -------------------------------------------------------------------------


def env_kwargs_to_json(env_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """``FLLWRLanding-v0`` arguments as plain JSON values, every one resolved (defaults filled in), so the
    file does not depend on the defaults of the version that reads it."""
    unknown = sorted(set(env_kwargs) - set(_ENV_KEYS))
    if unknown:
        raise ValueError(f"env_kwargs: unsupported keys {unknown}; supported: {list(_ENV_KEYS)}")
    env = FLLWRLandingEnv(**env_kwargs)
    space = env.parameter_space
    return {
        "tuned": list(space.names),
        "base_params": params_to_dict(space.base),
        "param_ranges": {name: list(bounds) for name, bounds in space._ranges_mapping(space.ranges).items()},
        "condition_ranges": {name: [low, high] for name, (low, high, _) in env.condition_ranges.items()},
        "hidden": list(env.hidden),
        "base_conditions": conditions_to_dict(env.base_conditions),
        "sim_options": dataclasses.asdict(env.sim_options),
        "reward_weights": dataclasses.asdict(env.reward_weights),
    }


def _json_object(values: Any, what: str) -> Mapping[str, Any]:
    if not isinstance(values, Mapping):
        raise ValueError(f"{what} must be an object, got {values!r}")
    return values


def _json_ranges(values: Any, what: str) -> dict[str, tuple[Any, ...]]:
    out = {}
    for name, bounds in _json_object(values, what).items():
        if not isinstance(bounds, list | tuple) or len(bounds) != 2:
            raise ValueError(f"{what}[{name!r}] must be [low, high], got {bounds!r}")
        out[name] = tuple(bounds)
    return out


def env_kwargs_from_json(values: Mapping[str, Any]) -> dict[str, Any]:
    """The inverse of :func:`env_kwargs_to_json` (missing keys keep the env's defaults); ``ValueError``
    / ``TypeError`` naming the key whose value is of the wrong layout or type."""
    values = _json_object(values, "env configuration")
    unknown = sorted(set(values) - set(_ENV_KEYS))
    if unknown:
        raise ValueError(f"env configuration: unknown keys {unknown}; known: {list(_ENV_KEYS)}")
    out: dict[str, Any] = {}
    if "tuned" in values:
        tuned = values["tuned"]
        if not isinstance(tuned, list | tuple) or not all(isinstance(n, str) for n in tuned):
            raise ValueError(f"env.tuned must be a list of ComplianceParams field names, got {tuned!r}")
        out["tuned"] = tuple(tuned)
    if "base_params" in values:
        out["base_params"] = params_from_dict(values["base_params"], what="env.base_params")
    if values.get("param_ranges"):
        out["param_ranges"] = _json_ranges(values["param_ranges"], "env.param_ranges")
    if "condition_ranges" in values:
        out["condition_ranges"] = _json_ranges(values["condition_ranges"], "env.condition_ranges")
    if "hidden" in values:
        hidden = values["hidden"]
        if not isinstance(hidden, list | tuple) or not all(isinstance(n, str) for n in hidden):
            raise ValueError(f"env.hidden must be a list of condition names, got {hidden!r}")
        out["hidden"] = tuple(hidden)
    if "base_conditions" in values:
        base = values["base_conditions"]
        out["base_conditions"] = (
            base if isinstance(base, str) else conditions_from_dict(base, what="env.base_conditions")
        )
    if "sim_options" in values:
        out["sim_options"] = options_from_dict(values["sim_options"], what="env.sim_options")
    if "reward_weights" in values:
        weights = _json_object(values["reward_weights"], "env.reward_weights")
        try:
            out["reward_weights"] = RewardWeights(**weights)
        except (TypeError, ValueError) as error:
            raise ValueError(f"env.reward_weights: {error}") from None
    return out


def read_policy_config(path: Path, expected_format: str = POLICY_FORMAT) -> dict[str, Any]:
    """A policy's ``config.json`` of format ``expected_format`` (``PolicyLoadError`` naming the path if
    empty, damaged or not one)."""
    try:
        config = read_json(path, PolicyLoadError)
    except OSError as error:
        raise PolicyLoadError(f"{path}: cannot be read ({error})") from None
    if not isinstance(config, dict) or config.get("format") != expected_format:
        found = config.get("format") if isinstance(config, dict) else None
        raise PolicyLoadError(f"{path} is not a {expected_format} configuration (its 'format': {found!r})")
    algorithm = config.get("algorithm")
    if algorithm is not None and not isinstance(algorithm, str):
        raise PolicyLoadError(f"{path}: 'algorithm' must be a string, got {algorithm!r}")
    return config


def make_env(env_kwargs: Mapping[str, Any] | None = None) -> FLLWRLandingEnv:
    """A bare ``FLLWRLandingEnv`` (no wrappers) with ``env_kwargs``."""
    return FLLWRLandingEnv(**dict(env_kwargs or {}))


# --- held-out conditions ---------------------------------------------------------------------------


def heldout_conditions(env_kwargs: Mapping[str, Any] | None, n: int, seed: int) -> list[DescentConditions]:
    """``n`` conditions drawn from the env's distribution with ``numpy.random.default_rng(seed)``: the same
    arguments give the same list. Training streams come from the envs' own ``reset(seed=...)`` generators,
    so a seed not used for training gives conditions the policy has not landed."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"n must be an int >= 1, got {n!r}")
    env = make_env(env_kwargs)
    rng = np.random.default_rng(seed)
    return [env.sample_conditions(rng) for _ in range(n)]


def save_condition_set(path: str | Path, conditions: Sequence[DescentConditions], **header: Any) -> Path:
    """Write conditions as ``{"format": ..., **header, "conditions": [{field: value}, ...]}``; the header
    keys are those of :data:`CONDITION_SET_KEYS` (``seed``, ``env``, ``run``; ``TypeError`` otherwise)."""
    unknown = [key for key in header if key not in CONDITION_SET_KEYS[1:-1]]
    if unknown:
        raise TypeError(f"save_condition_set: unknown header keys {unknown}; allowed: seed, env, run")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    document = {"format": CONDITION_SET_FORMAT, **header}
    document["conditions"] = [conditions_to_dict(c) for c in conditions]
    write_atomic(path, json.dumps(document, indent=2) + "\n")
    return path


def load_condition_set(path: str | Path) -> list[DescentConditions]:
    """The conditions of a file written by :func:`save_condition_set` (or a bare JSON list of dicts);
    ``ParamFileError`` naming the path for a damaged file, another format or a key outside
    :data:`CONDITION_SET_KEYS`."""
    document = read_json(path, ParamFileError)
    if isinstance(document, Mapping):
        if "format" in document and document["format"] != CONDITION_SET_FORMAT:
            raise ParamFileError(f"{path}: 'format' is {document['format']!r}, not {CONDITION_SET_FORMAT!r}")
        refuse_unknown_keys(document, CONDITION_SET_KEYS, str(path), ParamFileError)
    items = document.get("conditions") if isinstance(document, Mapping) else document
    if not isinstance(items, list) or not items:
        raise ParamFileError(f"{path}: expected a non-empty list of conditions")
    try:
        return [conditions_from_dict(c, what=f"conditions[{i}]") for i, c in enumerate(items)]
    except ValueError as error:
        raise ParamFileError(f"{path}: {error}") from None


class FixedConditions(gym.Wrapper):
    """Lands ``conditions`` in turn, one per ``reset`` (cycling), whatever ``reset``'s options say; adds
    ``info["is_success"]`` (what ``EvalCallback`` counts) after each step. ``n`` consecutive episodes land
    every condition once, from whichever position the cycle is at."""

    def __init__(self, env: gym.Env, conditions: Sequence[DescentConditions]) -> None:
        super().__init__(env)
        if not conditions:
            raise ValueError("FixedConditions needs at least one condition")
        self.conditions = list(conditions)
        self.position = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        conditions = self.conditions[self.position % len(self.conditions)]
        self.position += 1
        return self.env.reset(seed=seed, options={"conditions": conditions})

    def step(self, action: Any) -> Any:
        obs, reward, terminated, truncated, info = self.env.step(action)
        info["is_success"] = bool(info.get("success", False))
        return obs, reward, terminated, truncated, info


class SuccessInfo(gym.Wrapper):
    """Adds ``info["is_success"]`` (from the landing's ``success``) after each step."""

    def step(self, action: Any) -> Any:
        obs, reward, terminated, truncated, info = self.env.step(action)
        info["is_success"] = bool(info.get("success", False))
        return obs, reward, terminated, truncated, info


# --- landings of an atlas as replay-buffer transitions ---------------------------------------------


@dataclass(frozen=True)
class Transitions:
    """One-step transitions (an episode is one landing): ``observations`` (n, m) and ``actions`` (n, k)
    float32 in the env's normalised spaces, ``rewards`` (n,) under the env's reward weights."""

    observations: NDArray[np.float32]
    actions: NDArray[np.float32]
    rewards: NDArray[np.float64]


def atlas_transitions(atlas: str | Path, env: FLLWRLandingEnv) -> Transitions:
    """Every complete landing of an atlas's studies (``train.atlas``'s ``atlas.json``) as ``env``
    transitions, to seed an off-policy learner's replay buffer (``train.policy --prefill``): the cell's
    condition observed, the landed set as the env's action, the reward recomputed from the trial's
    recorded metrics with ``env.reward_weights`` (the landing is the one ``env`` would simulate: the
    atlas's simulation options must be ``env.sim_options``). ``ValueError`` naming what does not fit (a
    system, the options, a condition outside the observed ranges, a set outside the tuned ranges)."""
    import optuna

    from fllwr_gym.fllwr.objectives import total_reward
    from fllwr_gym.tuning.atlas_query import load_atlas
    from fllwr_gym.tuning.storage import open_storage
    from fllwr_gym.tuning.sweep.results import study_spec, trial_metrics, trial_params
    from fllwr_gym.tuning.sweep.spec import comparable_options

    path = Path(atlas)
    document = load_atlas(path)
    if document.get("system") != "fllwr":
        raise ValueError(f"{path}: an atlas of the {document.get('system')!r} system, not of FLLWRLanding-v0")
    options = env.system.forms.options_to_dict(env.sim_options)  # as the atlas document writes them
    recorded = document.get("options")
    if comparable_options(recorded) != comparable_options(options):  # the decided stop keeps the reward
        raise ValueError(f"{path}: its landings used options {recorded}, the env's are {options}")
    journal = Path(document["storage"])
    if not journal.is_file():  # moved with its folder: the journal beside atlas.json
        journal = path.parent / journal.name
    storage = open_storage(journal)
    space = env.parameter_space
    fixed = [f.name for f in dataclasses.fields(space.base) if f.name not in space.names]
    observations, actions, rewards = [], [], []
    for cell in document["cells"]:
        study = optuna.load_study(study_name=cell["study"], storage=storage)
        conditions = study_spec(study).conditions
        observation = env.conditions_to_observation(conditions)
        for trial in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,)):
            params = trial_params(study, trial)
            # a field the env does not tune must be at the env's base, or the landing differs
            for name in fixed:
                value, base = getattr(params, name), getattr(space.base, name)
                if value != base:
                    raise ValueError(
                        f"{path}: {cell['study']} trial {trial.number} landed {name}={value!r}, "
                        f"which the env does not tune (its base: {base!r})"
                    )
            observations.append(observation)
            actions.append(env.params_to_action(params))
            rewards.append(total_reward(env.system.reward_terms(trial_metrics(trial))))
    if not rewards:
        raise ValueError(f"{path}: its studies hold no complete landing")
    return Transitions(
        np.asarray(observations, dtype=np.float32),
        np.asarray(actions, dtype=np.float32),
        np.asarray(rewards, dtype=np.float64),
    )


def fill_replay_buffer(model: Any, transitions: Transitions) -> int:
    """Put ``transitions`` into an off-policy SB3 ``model``'s replay buffer, in rows of one transition
    per training env (a remainder that fills no row is left out); returns how many went in. Every episode
    ends after its one step, so the next observation (never read) is the observation itself."""
    n_envs = model.n_envs
    used = len(transitions.rewards) // n_envs * n_envs
    for start in range(0, used, n_envs):
        rows = slice(start, start + n_envs)
        obs = transitions.observations[rows]
        model.replay_buffer.add(
            obs,
            obs,
            transitions.actions[rows],
            transitions.rewards[rows].astype(np.float32),
            np.ones(n_envs, dtype=bool),
            [{} for _ in range(n_envs)],
        )
    return used


# --- loading and using a policy --------------------------------------------------------------------


def _describe(space: gym.Space) -> str:
    if isinstance(space, gym.spaces.Box):
        low, high = space.low, space.high
        return (
            f"Box(shape={space.shape}, low={low.min():g}..{low.max():g}, high={high.min():g}..{high.max():g})"
        )
    return repr(space)


def check_spaces(model: Any, env: gym.Env, what: str = "model") -> None:
    """``PolicyLoadError`` unless ``model``'s observation and action spaces are ``env``'s (same shape,
    bounds and dtype kind): a policy trained on other observed conditions or another tuned subset would
    silently read or write the wrong fields."""
    for name in ("observation_space", "action_space"):
        mine, theirs = getattr(model, name), getattr(env, name)
        same = (
            isinstance(mine, gym.spaces.Box)
            and isinstance(theirs, gym.spaces.Box)
            and mine.shape == theirs.shape
            and np.array_equal(mine.low, theirs.low)
            and np.array_equal(mine.high, theirs.high)
        )
        if not same:
            extra = ""
            if name == "observation_space" and hasattr(env, "observation_names"):
                extra = f" (the env observes {list(env.observation_names)})"
            if name == "action_space" and hasattr(env, "parameter_space"):
                extra = f" (the env tunes {list(env.parameter_space.names)})"
            raise PolicyLoadError(
                f"{what} was trained with {name} {_describe(mine)}, but the env has {_describe(theirs)}"
                f"{extra}; use the env configuration it was trained with (its {CONFIG_NAME})"
            )


def _archive_algorithm(path: Path) -> str:
    """The algorithm an SB3 archive was saved by (from its ``data`` entry); ``PolicyLoadError`` if the
    file is not an SB3 archive."""
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data"))
        module = data["policy_class"]["__module__"]  # e.g. stable_baselines3.sac.policies
    except (OSError, zipfile.BadZipFile, KeyError, ValueError, TypeError) as error:
        raise PolicyLoadError(
            f"{path} is not a readable Stable-Baselines3 model archive ({type(error).__name__}: {error})"
        ) from error
    name = str(module).split(".")[1].upper() if "." in str(module) else ""
    if str(module) == "stable_baselines3.common.policies" and "clip_range" in data:
        name = "PPO"  # PPO's ActorCriticPolicy lives in common.policies (A2C's too, without clip_range)
    if name not in ALGORITHMS:
        raise PolicyLoadError(f"{path} holds a {module} policy; supported algorithms: {ALGORITHMS}")
    return name


def _find_config(path: Path) -> Path | None:
    for folder in (path.parent, path.parent.parent):
        if (folder / CONFIG_NAME).is_file():
            return folder / CONFIG_NAME
    return None


@dataclass
class LandingPolicy:
    """A loaded policy and the env configuration it was trained with; :meth:`params` maps conditions to
    compliance parameters (deterministic: the mean action)."""

    model: Any
    env_kwargs: dict[str, Any]
    config: dict[str, Any]
    path: Path | None = None

    def __post_init__(self) -> None:
        self.env = make_env(self.env_kwargs)
        check_spaces(self.model, self.env, str(self.path) if self.path else "model")

    @property
    def sim_options(self) -> SimulationOptions:
        """The simulation options the policy was trained with, each landing to its end (training stops a
        landing once its reward and constraints are decided, ``stop_when_decided``; a landing to show or
        plot runs its whole window): pass them to ``simulate_landing``."""
        return dataclasses.replace(self.env.sim_options, stop_when_decided=False)

    def observation(self, conditions: DescentConditions | str) -> NDArray[np.float32]:
        if isinstance(conditions, str):
            conditions = PAPER_CASES[conditions]
        return self.env.conditions_to_observation(conditions)

    def action(self, conditions: DescentConditions | str) -> NDArray[np.float32]:
        action, _ = self.model.predict(self.observation(conditions), deterministic=True)
        return np.asarray(action, dtype=np.float32)

    def params(self, conditions: DescentConditions | str) -> ComplianceParams:
        return self.env.action_to_params(np.clip(self.action(conditions), -1.0, 1.0))


def load_policy(
    path: str | Path,
    *,
    env_kwargs: Mapping[str, Any] | None = None,
    algorithm: str | None = None,
    device: str = "cpu",
) -> LandingPolicy:
    """Load an SB3 model file and the env configuration it was trained with: ``env_kwargs`` if given,
    else the ``config.json`` beside the file (or one folder up, for checkpoints). ``PolicyLoadError``
    (a ``ValueError``) names the problem when the file is missing, not an SB3 archive, of an algorithm
    other than the configuration's, or has other observation/action spaces than the env. ``"pretrained"``
    is the policy shipped in the repository (:data:`PRETRAINED`)."""
    if str(path) == "pretrained":
        if not PRETRAINED.is_file():
            raise PolicyLoadError(
                f"no pretrained policy at {PRETRAINED}: it ships in the repository's models/ folder (a "
                "clone with an editable install), not in a built wheel; pass the path of a model file"
            )
        path = PRETRAINED
    path = Path(path)
    if not path.is_file():
        raise PolicyLoadError(f"no model file at {path}")
    config: dict[str, Any] = {}
    config_path = _find_config(path)
    if config_path is not None:
        config = read_policy_config(config_path)
    found = _archive_algorithm(path)
    wanted = (algorithm or config.get("algorithm") or found).upper()
    if wanted != found:
        raise PolicyLoadError(f"{path} holds a {found} model, not {wanted}")
    from_config = env_kwargs is None
    if from_config:
        if config_path is None:
            raise PolicyLoadError(
                f"no {CONFIG_NAME} beside {path}: pass env_kwargs= (the env it was trained with)"
            )
        try:
            env_kwargs = env_kwargs_from_json(config.get("env", {}))
        except (TypeError, ValueError) as error:
            raise PolicyLoadError(f"{config_path}: {error}") from None
    try:
        model = algorithm_class(found).load(path, device=device)
    except Exception as error:  # SB3 raises many kinds on a damaged archive
        raise PolicyLoadError(
            f"{path} could not be loaded as a {found} model ({type(error).__name__}: {error})"
        ) from error
    try:
        return LandingPolicy(model=model, env_kwargs=dict(env_kwargs), config=config, path=path)
    except PolicyLoadError:
        raise
    except (TypeError, ValueError) as error:  # the env the configuration describes cannot be made
        if not from_config:
            raise
        raise PolicyLoadError(f"{config_path}: env: {error}") from None


def policy_params(
    model: LandingPolicy | str | Path | Any,
    conditions: DescentConditions | str | Sequence[DescentConditions],
    *,
    env_kwargs: Mapping[str, Any] | None = None,
) -> ComplianceParams | list[ComplianceParams]:
    """The compliance parameters a policy chooses for ``conditions`` (one ``DescentConditions``, a
    ``PAPER_CASES`` name, or a sequence of them → a list), ready for ``simulate_landing``. ``model``: a
    :class:`LandingPolicy`, a model file path (:func:`load_policy`), or an SB3 model in memory together
    with the ``env_kwargs`` it was trained with (default: the env's defaults), its spaces checked."""
    if isinstance(model, str | Path):
        policy = load_policy(model, env_kwargs=env_kwargs)
    elif isinstance(model, LandingPolicy):
        policy = model
    else:
        policy = LandingPolicy(model=model, env_kwargs=dict(env_kwargs or {}), config={})
    if isinstance(conditions, DescentConditions | str):
        return policy.params(conditions)
    return [policy.params(c) for c in conditions]


# --- feasibility: the policy's own estimate that its set lands safely ------------------------------

FEASIBILITY_THRESHOLD = 0.5
"""p_safe below which a verdict reads "no safe set" [-]."""
CALIBRATION_LANDINGS = 200
"""Landings of the policy that :func:`calibrate_feasibility` fits its map on by default (assumed: two
parameters of a logistic map, ≈ 0.05 s of CPU a landing, 10 s in all)."""
CALIBRATION_SEED = 7001
"""Seed of the calibration conditions (:func:`heldout_conditions`); no training or held-out seed of the
repository's runs."""
_RIDGE = 1e-3
"""L2 penalty of the logistic fit on the standardised critic value [-]: keeps the slope finite where
the calibration landings separate perfectly."""


@dataclass(frozen=True)
class FeasibilityModel:
    """p_safe = 1 / (1 + exp(−(``slope`` · v + ``intercept``))) of the policy's critic value v at its own
    action (:func:`critic_values`), fitted on ``n`` landings of the policy of which ``successes`` were
    safe (:func:`fit_feasibility`)."""

    slope: float
    intercept: float
    n: int
    successes: int

    def probability(self, values: Any) -> NDArray[np.float64]:
        z = self.slope * np.asarray(values, dtype=np.float64) + self.intercept
        return 1.0 / (1.0 + np.exp(-np.clip(z, -500.0, 500.0)))

    def to_dict(self) -> dict[str, float | int]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> FeasibilityModel:
        return cls(**{f.name: values[f.name] for f in dataclasses.fields(cls)})


def critic_values(
    policy: LandingPolicy, conditions: Sequence[DescentConditions | str]
) -> NDArray[np.float64]:
    """The policy's own value of its answer at each condition: SAC and TD3 the smallest of their critics'
    Q(s, π(s)) (an episode is one landing, so Q estimates the landing's reward), PPO its value V(s)."""
    import torch

    observations = np.stack([policy.observation(c) for c in conditions])
    actions = np.stack([np.clip(policy.action(c), -1.0, 1.0) for c in conditions])
    model = policy.model
    with torch.no_grad():
        obs = torch.as_tensor(observations, device=model.device)
        if hasattr(model, "critic"):
            act = torch.as_tensor(actions, device=model.device)
            values = torch.min(torch.cat(model.critic(obs, act), dim=1), dim=1).values
        else:
            values = model.policy.predict_values(obs).reshape(-1)
    return values.cpu().numpy().astype(np.float64)


def fit_feasibility(values: Any, successes: Any) -> FeasibilityModel:
    """The logistic map of critic values onto the landings' outcomes (maximum likelihood, Newton's
    method, a small ridge on the standardised value); ``ValueError`` unless both outcomes occur."""
    v = np.asarray(values, dtype=np.float64)
    y = np.asarray(successes, dtype=np.float64)
    if v.shape != y.shape or v.ndim != 1 or len(v) < 2:
        raise ValueError(f"values and successes must be two equal 1-d arrays, got {v.shape} and {y.shape}")
    k = int(y.sum())
    if k in (0, len(y)):
        raise ValueError(f"all {len(y)} calibration landings {'succeeded' if k else 'failed'}: no map to fit")
    centre, scale = float(v.mean()), float(v.std()) or 1.0
    X = np.column_stack([(v - centre) / scale, np.ones_like(v)])
    w = np.zeros(2)
    for _ in range(100):
        p = 1.0 / (1.0 + np.exp(-np.clip(X @ w, -500.0, 500.0)))
        gradient = X.T @ (p - y) + _RIDGE * np.array([w[0], 0.0])
        hessian = (X * (p * (1.0 - p))[:, None]).T @ X + _RIDGE * np.diag([1.0, 0.0])
        step = np.linalg.solve(hessian + 1e-12 * np.eye(2), gradient)
        w -= step
        if np.max(np.abs(step)) < 1e-10:
            break
    slope = float(w[0] / scale)
    return FeasibilityModel(slope, float(w[1] - slope * centre), len(y), k)


def calibrate_feasibility(
    policy: LandingPolicy,
    conditions: Sequence[DescentConditions] | None = None,
    *,
    n: int = CALIBRATION_LANDINGS,
    seed: int = CALIBRATION_SEED,
    n_workers: int = 1,
) -> FeasibilityModel:
    """Land the policy's set at each of ``conditions`` (default: ``n`` drawn from its env with ``seed``,
    :func:`heldout_conditions`) under its training options and fit :func:`fit_feasibility` to the
    outcomes."""
    from fllwr_gym.fllwr.simulation.batch import simulate_landings

    if conditions is None:
        conditions = heldout_conditions(policy.env_kwargs, n, seed)
    params = [policy.params(c) for c in conditions]
    metrics = simulate_landings(
        list(conditions), params, options=policy.env.sim_options, n_workers=n_workers, metrics_only=True
    )
    return fit_feasibility(critic_values(policy, conditions), [bool(m["success"]) for m in metrics])


def policy_verdict(
    policy: LandingPolicy,
    conditions: Sequence[DescentConditions | str],
    feasibility: FeasibilityModel,
) -> tuple[list[ComplianceParams], NDArray[np.float64]]:
    """The policy's sets for ``conditions`` and, for each, the probability that it lands safely
    (``feasibility`` of the critic's value, :func:`calibrate_feasibility`); p_safe below
    :data:`FEASIBILITY_THRESHOLD` reads "no safe set"."""
    conditions = list(conditions)
    return [policy.params(c) for c in conditions], feasibility.probability(critic_values(policy, conditions))
