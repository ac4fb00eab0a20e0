"""Many-machine storage on a real PostgreSQL: a SIGKILLed worker's trial is failed by heartbeat and retried.

The server comes from ``FLLWR_POSTGRES_URL`` (``.ci/run`` installs and starts one with
``.ci/postgres.sh`` and sets it); without it, the default URL that script creates is tried. The tests
skip, saying why, only where no server answers there (or the psycopg driver is missing).
"""

from __future__ import annotations

import os
import time
import uuid

import optuna
import pytest
from optuna.trial import TrialState
from test_sweep import SPEC, kill_mid_trial, quiet

from fllwr_gym.tuning.storage import WORKER_ATTR, has_heartbeat, open_storage
from fllwr_gym.tuning.sweep import optimize

DEFAULT_URL = "postgresql://fllwr:fllwr@127.0.0.1:5432/fllwr_test"
HEARTBEAT, GRACE = 1, 2  # s


@pytest.fixture(scope="module")
def url() -> str:
    url = os.environ.get("FLLWR_POSTGRES_URL", DEFAULT_URL)
    pytest.importorskip("psycopg", reason="the PostgreSQL driver (pip install 'psycopg[binary]') is missing")
    import sqlalchemy

    try:
        with sqlalchemy.create_engine(url).connect() as connection:
            connection.execute(sqlalchemy.text("SELECT 1"))
    except sqlalchemy.exc.OperationalError as error:
        pytest.skip(f"no PostgreSQL at {url} (bash .ci/postgres.sh starts one): {str(error).splitlines()[0]}")
    return url


def test_sigkilled_worker_trial_is_failed_by_heartbeat_and_retried(url):
    study = f"test-kill-{uuid.uuid4().hex[:8]}"
    beat = ["--heartbeat-interval", str(HEARTBEAT), "--grace-period", str(GRACE)]
    storage = open_storage(url, heartbeat_interval=HEARTBEAT, grace_period=GRACE)
    assert has_heartbeat(storage)
    completed, killed = kill_mid_trial(url, study, beat)
    assert killed.user_attrs[WORKER_ATTR]["pid"] != os.getpid()
    time.sleep(GRACE + 0.5)  # the dead worker's heartbeat goes stale
    settings = quiet(storage=url, heartbeat_interval=HEARTBEAT, grace_period=GRACE)
    result = optimize(
        study, SPEC, settings, 2
    )  # the next trial start fails the stale trial, then runs its retry
    by_number = {t.number: t for t in result.trials}
    for trial in completed:
        assert (
            by_number[trial.number].state == TrialState.COMPLETE
            and by_number[trial.number].values == trial.values
        )
    assert by_number[killed.number].state == TrialState.FAIL
    retries = [t for t in result.trials if t.system_attrs.get("failed_trial") == killed.number]
    assert len(retries) == 1 and retries[0].state == TrialState.COMPLETE
    assert killed.params.items() <= retries[0].params.items()  # a kill inside suggest leaves fewer params
    optuna.delete_study(study_name=study, storage=storage)


def test_two_workers_share_one_postgres_study(url):
    study = f"test-workers-{uuid.uuid4().hex[:8]}"
    result = optimize(study, SPEC, quiet(storage=url, n_workers=2), 4)
    assert len(result.trials) == 4 and all(t.state == TrialState.COMPLETE for t in result.trials)
    assert len({t.user_attrs[WORKER_ATTR]["pid"] for t in result.trials}) == 2
    optuna.delete_study(study_name=study, storage=open_storage(url))
