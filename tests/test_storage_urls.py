"""No password of a storage URL is printed or saved, whatever form of connection string holds it."""

from __future__ import annotations

import pytest

from fllwr_gym.tuning.storage import StorageError, describe_storage, mask_password, open_storage

SECRET = "s3cr#t-Pw"
FORMS = [
    f"postgresql://user:{SECRET}@host/db",
    f"postgresql://user:{SECRET}@host:5432/db?sslmode=require",
    f"postgresql+psycopg://user:{SECRET}@h1:5432,h2:5433/db",
    f"postgres://user:{SECRET}@host/db",
    f"postgresql://user@host/db?password={SECRET}",
    f"postgresql://user@host/db?sslmode=require&password={SECRET}&application_name=x",
    f"postgresql:///db?host=/var/run/postgresql&user=u&password={SECRET}",
    f"postgresql://user@host/db?PASSWORD={SECRET}",
    f"postgresql://user@host/db?sslpassword={SECRET}",
    f"postgresql://user:{SECRET}@[::1]:5432/db",
    f"host=localhost user=u password={SECRET} dbname=d",
    f"host=localhost password='{SECRET} x' dbname=d",
    f"mysql+pymysql://user:{SECRET}@host/db",
]


@pytest.mark.parametrize("url", FORMS)
def test_every_password_form_is_masked(url):
    for shown in (mask_password(url), describe_storage(url)):
        assert SECRET not in shown and "***" in shown
        assert "host" in shown or "db" in shown  # the rest is kept


def test_paths_are_left_as_they_are(tmp_path):
    assert describe_storage(tmp_path / "a:b@c.log") == str(tmp_path / "a:b@c.log")


@pytest.mark.parametrize("url", [FORMS[0], FORMS[4]])
def test_an_unreachable_database_is_one_line_without_its_password(url):
    url = url.replace("host", "127.0.0.1:1", 1) if "//user" in url else url
    with pytest.raises(StorageError) as caught:
        open_storage(url.replace("@127.0.0.1:1/", "@127.0.0.1:1/"))
    message = str(caught.value)
    assert SECRET not in message and "\n" not in message
