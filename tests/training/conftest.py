"""Single-threaded torch for the training tests: small matrices on 2 shared cores run many
times faster without intra-op threads, and results are bitwise reproducible."""
import pytest
import torch


@pytest.fixture(autouse=True)
def single_thread_torch():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
