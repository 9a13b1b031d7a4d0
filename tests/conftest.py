import pytest
import torch as th


@pytest.fixture
def one_thread():
    """Learning tests run on one torch thread: as fast on these small networks, and reproducible."""
    threads = th.get_num_threads()
    th.set_num_threads(1)
    yield
    th.set_num_threads(threads)
