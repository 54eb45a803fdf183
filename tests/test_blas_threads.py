"""BLAS in cosim: one thread a process unless the user set OPENBLAS_NUM_THREADS; np.dot makes the same product as @."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

PROBE = """
import ctypes, sys
import cosim.cli  # the entry point of `cosim`, before numpy
assert "numpy" not in sys.modules, "cosim.cli imported numpy before it set the BLAS threads"
import numpy  # loads its OpenBLAS, which reads the variable now; asked through its own C API
blas = [line.split()[-1] for line in open("/proc/self/maps") if "openblas" in line]
get = getattr(ctypes.CDLL(blas[0]), "scipy_openblas_get_num_threads64_", None) if blas else None
print(get() if get is not None else "no-openblas-api")
"""


@pytest.mark.parametrize(("user", "threads"), [(None, "1"), ("2", "2")])
def test_the_command_line_sets_one_blas_thread_unless_the_user_chose(user, threads):
    if user is not None and (os.cpu_count() or 1) < int(user):
        pytest.skip("OpenBLAS runs no more threads than the machine has CPUs")
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if user is not None:
        env["OPENBLAS_NUM_THREADS"] = user
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    if out.stdout.split()[-1] == "no-openblas-api":
        pytest.skip("this numpy's BLAS is not the bundled OpenBLAS")
    assert out.stdout.split()[-1] == threads


@pytest.mark.parametrize(("left", "right"), [
    ((4, 4), (4,)), ((4,), (4, 4)), ((4,), (4,)),  # the plant's and the Kalman filter's model steps, the NIS
    ((15, 21), (21,)), ((30, 21), (21,)),  # the MPC's fast path: gain and constraint rows
    ((256, 4), (4,)), ((256, 256), (256,)), ((1, 256), (256,)),  # the SAC actor's layers
])
def test_np_dot_is_the_same_blas_product_as_matmul_on_the_steps_shapes(left, right):
    """The step writes its products `np.dot(a, b)` (docs/architecture.md, Determinism): the bits of `a @ b`."""
    import numpy as np

    rng = np.random.default_rng(7)
    for _ in range(200):
        a, b = rng.standard_normal(left), rng.standard_normal(right)
        assert np.dot(a, b).tobytes() == (a @ b).tobytes()
