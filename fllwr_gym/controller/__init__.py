"""The landing controller of 000 Sec. 4, one module per part.

``phases`` (state switching, Sec. 4.2), ``trajectory`` (Sec. 4.3, Eq. 21-22), ``compliance`` (Sec. 4.4,
Eq. 23-24), ``stabilizer`` (PID of Eq. 27-28, the demand of Eq. 29, joint impedance Eq. 18) and
``force_distribution`` (Eq. 29-31); ``landing.LandingController`` composes them on the robot's sensors
(the readable reference). ``_compiled`` holds numba twins of the hot kernels and ``_tick`` the whole
controller tick compiled, which :func:`fllwr_gym.simulate_landing` runs.
"""

from fllwr_gym._numba_cache import COMPILED_SOURCES, drop_stale_numba_caches

drop_stale_numba_caches(COMPILED_SOURCES)
