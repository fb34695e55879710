"""Fixtures of the unit tests."""
import pytest
import torch


@pytest.fixture
def one_torch_thread():
    """Train on one thread, then restore the session's thread count.

    The matmuls of the tiny test models gain nothing from a second thread, and beside a busy
    CPU one made a 20-epoch test ten times slower (7 s against 70 s).
    """
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)
