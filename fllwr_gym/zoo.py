"""Hyper-parameters for RL Baselines3 Zoo (``rl_zoo3``), which has none for this package's envs.

    python -m rl_zoo3.train --algo sac --env FLLWRLanding-v0 --gym-packages fllwr_gym -conf fllwr_gym.zoo

``-conf`` takes a Python module holding a ``hyperparams`` dict keyed by env id; the values are
``train.policy``'s SAC defaults (the same lr, batch, warm-up landings, buffer and 256 × 256 MLPs) and its
15 000-landing budget, so a zoo run trains what ``fllwr train`` trains. Other algorithms take the zoo's
own keys: pass ``--hyperparams`` to override (e.g. ``n_steps:64`` for PPO).
"""

from __future__ import annotations

__all__ = ["hyperparams"]

hyperparams = {
    "FLLWRLanding-v0": {
        "n_timesteps": 15_000,
        "policy": "MlpPolicy",
        "learning_rate": 3e-4,
        "batch_size": 256,
        "learning_starts": 200,
        "buffer_size": 100_000,
        "policy_kwargs": "dict(net_arch=[256, 256])",
    }
}
