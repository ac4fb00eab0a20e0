"""``python -m fllwr_gym JOB ...``: the ``fllwr`` command (:mod:`fllwr_gym.cli`)."""

from fllwr_gym.cli import main

raise SystemExit(main())
