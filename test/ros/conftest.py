"""Fixtures of the ROS tests: a client session on its own domain, and a small token bag."""
from cli_session import Session, write_bag
import pytest


@pytest.fixture
def token_bag(tmp_path):
    """Return a small token bag (cli_session.write_bag) in the test's directory."""
    return write_bag(tmp_path / 'tokens')


@pytest.fixture
def session():
    """Yield a cli_session.Session: a client node on a domain of its own, closed after."""
    with Session() as s:
        yield s
