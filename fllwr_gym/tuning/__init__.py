"""Optuna sweeps of the landing controller's compliance parameters: storages and worker recovery
(:mod:`~fllwr_gym.tuning.storage`), one-condition sweeps (:mod:`~fllwr_gym.tuning.sweep`), the atlas
across descent conditions (:mod:`~fllwr_gym.tuning.atlas`; its grids, lookup and interpolation, figures:
``atlas_grid``, ``atlas_query``, ``atlas_plots``) and the robustness of one set
(:mod:`~fllwr_gym.tuning.robustness`), for the FLLWR or, through its envs, 001's impedance lander
(:mod:`~fllwr_gym.registry`, ``--system``); contextual BO across conditions (CGP-UCB,
:mod:`~fllwr_gym.tuning.contextual`). Command lines: ``python -m train.sweep``,
``python -m train.atlas``, ``python -m train.atlas_robustness``, ``python -m train.contextual_bo``."""
