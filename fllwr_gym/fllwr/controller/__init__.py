"""The landing controller of 000 Sec. 4, one module per part.

``phases`` (state switching, Sec. 4.2), ``trajectory`` (Sec. 4.3, Eq. 21-22), ``compliance_planning``
(Sec. 4.4, Eq. 23-24), ``stabilizer`` (PID of Eq. 27-28, the demand of Eq. 29, joint impedance Eq. 18) and
``force_distribution`` (Eq. 29-31), each formula a numba kernel in its part's module (with the kinematics
in :mod:`fllwr_gym.fllwr.kinematics`, the readout in :mod:`fllwr_gym.fllwr.hardware.sensors` and the IDU
envelope in :mod:`fllwr_gym.fllwr.hardware.actuation`); ``landing_controller`` composes them into the one
compiled control tick that :func:`fllwr_gym.simulate_landing` runs.
"""
