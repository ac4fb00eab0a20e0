"""Contextual Bayesian optimisation in an Optuna study: CGP-UCB (Krause & Ong, "Contextual Gaussian
process bandit optimization", NeurIPS 2011) on Optuna's own Gaussian process.

The study's search space holds the *context* (the descent condition, fixed per trial with
``study.enqueue_trial({name: value, ...})``) and the *parameters* (chosen by the sampler). One GP models
the objective f(context, parameters) over both; for each new trial, :class:`ContextualGPSampler`
maximises the upper confidence bound ``μ + √β_t σ`` over the parameters **with the context held at the
trial's enqueued values**. That is the difference from a plain ``GPSampler`` (or TPE) with an enqueued
context: those optimise their acquisition over every dimension, context included, and the enqueued value
then overrides the context they picked, so their parameters do not depend on the context at all
(``tests/test_contextual.py`` shows both).

:func:`fit_model` fits the same GP to a study's finished trials; :meth:`ContextualModel.recommend` returns
its best guess of the parameters for a new context without a trial: the maximiser of the posterior mean
(``kappa > 0``: of the lower bound ``μ − κσ``) over the parameters at that context.

Why UCB and not Optuna's (constrained) log-EI: EI needs an incumbent, and the best value seen so far is
the best over *all* contexts, which most contexts cannot reach (a hard descent's best reward is below an
easy one's); EI then degenerates to pure exploration. CGP-UCB needs no incumbent and is the method with a
regret bound for this setting. β_t is Srinivas et al.'s (2010) finite-set schedule 2 log(t² π² / 6δ),
scaled by ``beta_scale`` (0.2 by default: their own experiments scale β_t down by 5, the bound being
known to over-explore).

Reused from Optuna (``optuna._gp``, private, pinned by ``optuna`` 5.x): the search-space normalisation,
the Matérn-5/2 ARD GP with its hyper-parameter prior and fit, and the acquisition optimiser (QMC
samples, then batched L-BFGS-B from the best of them). Single objective; constraints are not modelled
(the landing reward already ranks every failure below every success). The feasibility of a
recommendation follows from that order: :meth:`ContextualModel.recommend_with_feasibility` returns the
posterior probability that the reward beats a threshold in the gap between failures and successes
(``fllwr_gym.fllwr.objectives.reward_bounds``), the one GP standing in for constraint models.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import optuna
from optuna.distributions import BaseDistribution, FloatDistribution
from optuna.samplers import GPSampler
from optuna.study import StudyDirection
from optuna.trial import FrozenTrial, TrialState

if TYPE_CHECKING:
    import torch
    from optuna._gp.gp import GPRegressor
    from optuna._gp.search_space import SearchSpace

__all__ = ["ContextualGPSampler", "ContextualModel", "fit_model", "ucb_beta"]

FIXED_PARAMS_KEY = "fixed_params"
"""Where ``Study.enqueue_trial`` keeps a trial's fixed values (``trial.system_attrs``)."""
_EPS = 1e-10


def ucb_beta(t: int, *, delta: float = 0.1, scale: float = 0.2) -> float:
    """β_t = scale · 2 log(t² π² / (6 δ)) (Srinivas et al. 2010, Theorem 1 with |D| = 1), t ≥ 1."""
    if t < 1:
        raise ValueError(f"t must be >= 1, got {t}")
    return scale * 2.0 * math.log(t * t * math.pi**2 / (6.0 * delta))


def _torch() -> Any:
    import torch

    return torch


def _context_acqf(kind: str, gpr: GPRegressor, coefficient: float, reduced: SearchSpace, fill: Any) -> Any:
    """An Optuna acquisition function over the parameters alone: ``fill`` puts the fixed context back
    into the full input; ``kind`` "ucb" (μ + √coefficient σ) or "mean" (μ − coefficient σ)."""
    from optuna._gp.acqf import BaseAcquisitionFunc

    torch = _torch()
    free = fill.free

    class _Acqf(BaseAcquisitionFunc):
        def eval_acqf(self, x: torch.Tensor) -> torch.Tensor:
            mean, var = gpr.posterior(fill(x))
            if kind == "ucb":
                return mean + torch.sqrt(coefficient * var)
            return mean - coefficient * torch.sqrt(var) if coefficient else mean

    return _Acqf(gpr.length_scales[free], reduced)


class _Fill:
    """Maps a batch of normalised parameter vectors to full inputs with the context dimensions fixed."""

    def __init__(self, dim: int, context_index: Sequence[int], context_value: np.ndarray) -> None:
        torch = _torch()
        self.free = np.array([i for i in range(dim) if i not in set(context_index)], dtype=int)
        order = np.concatenate([self.free, np.asarray(context_index, dtype=int)])
        self._perm = torch.from_numpy(np.argsort(order))
        self._context = torch.from_numpy(np.asarray(context_value, dtype=np.float64))

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        torch = _torch()
        context = self._context.expand(*x.shape[:-1], len(self._context))
        return torch.cat([x, context], dim=-1).index_select(-1, self._perm)


def _normalised(space: SearchSpace, values: Mapping[str, float]) -> np.ndarray:
    """``values`` (every name of ``space``) normalised as Optuna's GP sees them."""
    # get_normalized_params sizes its output by the trials, and reads the values from trial_params
    return space.get_normalized_params([None], [dict(values)])[0]  # type: ignore[list-item]


@dataclass
class ContextualModel:
    """A GP fitted to a study's trials over (context, parameters), maximising ``sign`` · value."""

    gpr: GPRegressor
    search_space: dict[str, BaseDistribution]
    context: tuple[str, ...]
    X: np.ndarray
    """The normalised inputs of the trials, in ``search_space`` order."""
    n_preliminary_samples: int = 1024
    n_local_search: int = 10
    tol: float = 1e-4
    y_mean: float = 0.0
    """Mean of the signed objective: the GP's standardisation."""
    y_std: float = 1.0
    """Standard deviation of the signed objective: the GP's standardisation."""
    sign: float = 1.0
    """+1 for a maximised study, −1 for a minimised one."""

    def __post_init__(self) -> None:
        from optuna._gp.search_space import SearchSpace

        missing = [c for c in self.context if c not in self.search_space]
        if missing:
            raise ValueError(f"context {missing} not in the search space {list(self.search_space)}")
        self._names = list(self.search_space)
        self._internal = SearchSpace(self.search_space)
        self.context_index = [self._names.index(c) for c in self.context]
        self.param_names = [n for n in self._names if n not in self.context]
        self._reduced = SearchSpace({n: self.search_space[n] for n in self.param_names})
        self._context_space = SearchSpace({n: self.search_space[n] for n in self.context})

    def normalise_context(self, context: Mapping[str, float]) -> np.ndarray:
        """The normalised values of a context (``{name: value}``, every context name)."""
        missing = [c for c in self.context if c not in context]
        if missing:
            raise ValueError(f"context values missing for {missing}")
        return _normalised(self._context_space, {n: float(context[n]) for n in self.context})

    def _maximise(
        self, kind: str, coefficient: float, context: Mapping[str, float], rng: np.random.RandomState
    ) -> dict[str, Any]:
        from optuna._gp.optim_mixed import optimize_acqf_mixed

        torch = _torch()
        value = self.normalise_context(context)
        fill = _Fill(len(self._names), self.context_index, value)
        acqf = _context_acqf(kind, self.gpr, coefficient, self._reduced, fill)
        # warm starts: the parameters of the trials the posterior mean likes best at this context
        with torch.no_grad():
            mean, _ = self.gpr.posterior(fill(torch.from_numpy(self.X[:, fill.free])))
        top = np.argsort(-mean.numpy(), kind="stable")[: max(0, min(3, self.n_local_search - 1))]
        best, _ = optimize_acqf_mixed(
            acqf,
            warmstart_normalized_params_array=self.X[top][:, fill.free],
            n_preliminary_samples=self.n_preliminary_samples,
            n_local_search=self.n_local_search,
            tol=self.tol,
            rng=rng,
        )
        return self._reduced.get_unnormalized_param(best)

    def recommend(self, context: Mapping[str, float], *, kappa: float = 0.0, seed: int = 0) -> dict[str, Any]:
        """The parameters maximising the posterior mean (``kappa`` > 0: μ − κσ) at ``context``, with no
        trial; ``seed`` seeds the optimiser's QMC samples (same seed, same answer)."""
        return self._maximise("mean", kappa, context, np.random.RandomState(seed))

    def probability_better(
        self, context: Mapping[str, float], params: Mapping[str, float], threshold: float
    ) -> float:
        """The posterior probability that the objective at (``context``, ``params``) is better than
        ``threshold`` (above it in a maximised study, below in a minimised one): Φ((μ − t) / σ) in the
        standardised scale."""
        mean, std = self.predict(context, params)
        t = (self.sign * threshold - self.y_mean) / self.y_std
        return float(0.5 * math.erfc(-(mean - t) / (max(std, _EPS) * math.sqrt(2.0))))

    def recommend_with_feasibility(
        self, context: Mapping[str, float], threshold: float, *, kappa: float = 0.0, seed: int = 0
    ) -> tuple[dict[str, Any], float]:
        """:meth:`recommend` and :meth:`probability_better` of its answer: the parameters and the
        probability that they beat ``threshold`` (for the landing reward, the gap between every
        failure and every success: the probability that the set lands safely)."""
        params = self.recommend(context, kappa=kappa, seed=seed)
        return params, self.probability_better(context, params, threshold)

    def posterior_of_batch(self, context: Any, params: Any) -> tuple[Any, Any]:
        """Posterior mean and variance (of the standardised, maximised objective) at a batch of inputs,
        differentiable in both: ``context`` (b, len(context)) and ``params`` (b, len(param_names))
        torch tensors in the distributions' own units, columns in :attr:`context` and
        :attr:`param_names` order. Every distribution must be a linear float one (as the env's
        normalised spaces are), whose normalisation is (v − low) / (high − low)."""
        torch = _torch()
        low, high = [], []
        for name in self._names:
            d = self.search_space[name]
            if not isinstance(d, FloatDistribution) or d.log or d.step is not None:
                raise ValueError(f"posterior_of_batch needs linear float distributions; {name} is {d}")
            low.append(d.low)
            high.append(d.high)
        columns = [*self.context_index, *(self._names.index(n) for n in self.param_names)]
        order = torch.from_numpy(np.argsort(np.asarray(columns)))
        values = torch.cat([context, params], dim=-1).to(torch.float64).index_select(-1, order)
        low_t, high_t = torch.tensor(low, dtype=torch.float64), torch.tensor(high, dtype=torch.float64)
        return self.gpr.posterior((values - low_t) / (high_t - low_t))

    def predict(self, context: Mapping[str, float], params: Mapping[str, float]) -> tuple[float, float]:
        """Posterior mean and standard deviation of the *standardised, maximised* objective."""
        torch = _torch()
        full = {**params, **context}
        x = _normalised(self._internal, full)[None, :]
        with torch.no_grad():
            mean, var = self.gpr.posterior(torch.from_numpy(x))
        return float(mean[0]), float(var[0].sqrt())


def _completed(study: optuna.Study, trials: Sequence[FrozenTrial] | None) -> list[FrozenTrial]:
    if trials is None:
        trials = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    return [t for t in trials if t.state == TrialState.COMPLETE]


def fit_model(
    study: optuna.Study,
    context: Sequence[str],
    *,
    trials: Sequence[FrozenTrial] | None = None,
    search_space: dict[str, BaseDistribution] | None = None,
    cache: GPRegressor | None = None,
    refit: bool = True,
    deterministic_objective: bool = False,
) -> ContextualModel:
    """The GP of the completed ``trials`` (default: the study's) over ``search_space`` (default: the
    distributions of the first trial), the objective standardised and signed to be maximised, as
    ``GPSampler`` does. ``cache``: kernel parameters to start from; with ``refit=False`` they are used
    as they are (no hyper-parameter fit: the cost is one Cholesky factorisation)."""
    import torch
    from optuna._gp import gp, prior
    from optuna._gp.search_space import SearchSpace

    if len(study.directions) != 1:
        raise ValueError("contextual BO here is single-objective")
    done = _completed(study, trials)
    if not done:
        raise ValueError("no completed trial to fit")
    space = dict(done[0].distributions) if search_space is None else dict(search_space)
    internal = SearchSpace(space)
    X = internal.get_normalized_params(done)
    sign = -1.0 if study.direction == StudyDirection.MINIMIZE else 1.0
    y = gp.warn_and_convert_inf(sign * np.array([t.value for t in done], dtype=float))
    y_mean, y_std = float(y.mean()), max(_EPS, float(y.std()))
    y = (y - y_mean) / y_std
    if cache is not None and not refit:
        gpr = gp.GPRegressor(
            is_categorical=torch.from_numpy(internal.is_categorical),
            X_train=torch.from_numpy(X),
            y_train=torch.from_numpy(y),
            inverse_squared_lengthscales=cache.inverse_squared_lengthscales.clone(),
            kernel_scale=cache.kernel_scale.clone(),
            noise_var=cache.noise_var.clone(),
        )
        gpr._cache_matrix()
    else:
        gpr = gp.fit_kernel_params(
            X=X,
            Y=y,
            is_categorical=internal.is_categorical,
            log_prior=prior.default_log_prior,
            minimum_noise=prior.DEFAULT_MINIMUM_NOISE_VAR,
            gpr_cache=cache,
            deterministic_objective=deterministic_objective,
        )
    return ContextualModel(
        gpr=gpr, search_space=space, context=tuple(context), X=X, y_mean=y_mean, y_std=y_std, sign=sign
    )


class ContextualGPSampler(GPSampler):
    """CGP-UCB: ``GPSampler``'s GP over (context, parameters); each trial's parameters maximise
    μ + √β_t σ with the context at the trial's enqueued values (module docstring).

    ``context``: the names of the context parameters; every trial after the first ``n_startup_trials``
    (drawn by ``independent_sampler``, random by default) must have them fixed by
    ``study.enqueue_trial``, else ``ValueError``. ``refit_every``: fit the kernel hyper-parameters on
    every ``refit_every``-th trial only, reusing the last fit in between (1: every trial, as
    ``GPSampler``). Seeded: the same seed and the same history in one process give the same trials.
    """

    def __init__(
        self,
        context: Sequence[str],
        *,
        seed: int | None = None,
        independent_sampler: optuna.samplers.BaseSampler | None = None,
        n_startup_trials: int = 10,
        beta_delta: float = 0.1,
        beta_scale: float = 0.2,
        refit_every: int = 1,
        n_preliminary_samples: int = 1024,
        n_local_search: int = 10,
        deterministic_objective: bool = False,
    ) -> None:
        if not context:
            raise ValueError("context must name at least one parameter")
        if refit_every < 1:
            raise ValueError(f"refit_every must be >= 1, got {refit_every}")
        super().__init__(
            seed=seed,
            independent_sampler=independent_sampler,
            n_startup_trials=n_startup_trials,
            warn_independent_sampling=False,
        )
        self.context = tuple(context)
        self.beta_delta, self.beta_scale = beta_delta, beta_scale
        self.refit_every = refit_every
        self._n_preliminary_samples = n_preliminary_samples
        self._n_local_search = n_local_search
        self._deterministic_objective = deterministic_objective
        self._cache: GPRegressor | None = None
        self._fitted_at = -1
        self.last_model: ContextualModel | None = None

    def sample_relative(
        self, study: optuna.Study, trial: FrozenTrial, search_space: dict[str, BaseDistribution]
    ) -> dict[str, Any]:
        if not search_space:
            return {}
        done = _completed(study, None)
        if len(done) < self._n_startup_trials:
            return {}
        fixed = trial.system_attrs.get(FIXED_PARAMS_KEY, {})
        missing = [c for c in self.context if c not in fixed]
        if missing:
            raise ValueError(
                f"trial {trial.number}: context {missing} not fixed; enqueue it with study.enqueue_trial"
            )
        absent = [c for c in self.context if c not in search_space]
        if absent:
            raise ValueError(f"context {absent} not in the search space {list(search_space)}")
        free = [n for n in search_space if n not in self.context]
        if not free:
            return {}
        refit = self._cache is None or len(done) - self._fitted_at >= self.refit_every
        model = fit_model(
            study,
            self.context,
            trials=done,
            search_space=search_space,
            cache=self._cache,
            refit=refit,
            deterministic_objective=self._deterministic_objective,
        )
        if refit:
            self._fitted_at = len(done)
        self._cache = model.gpr
        model.n_preliminary_samples = self._n_preliminary_samples
        model.n_local_search = self._n_local_search
        self.last_model = model
        beta = ucb_beta(len(done) + 1, delta=self.beta_delta, scale=self.beta_scale)
        return model._maximise("ucb", beta, {c: fixed[c] for c in self.context}, self._rng.rng)
