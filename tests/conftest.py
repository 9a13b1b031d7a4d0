import os

import pytest
import torch as th

if os.environ.get("PYTEST_XDIST_WORKER"):
    # make test runs one pytest-xdist worker per core: one torch thread each, so that they do not fight for cores
    th.set_num_threads(1)


@pytest.fixture
def one_thread():
    """Learning tests run on one torch thread: as fast on these small networks, and reproducible."""
    threads = th.get_num_threads()
    th.set_num_threads(1)
    yield
    th.set_num_threads(threads)
