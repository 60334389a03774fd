"""One source, two engines: a script run compiled by numba and interpreted by Python.

``code`` is a Python script that saves a 2-D array of a run's log to ``sys.argv[1]`` and
prints, last, which engine ran it (``twr.core.jit``'s ``ENGINE``). Both runs use the same
libm and the same MuJoCo, so their logs agree to rounding: the tests' 1e-9 is far above
it and far below any physical difference.
"""

import os
import subprocess
import sys

import numpy as np


def assert_engines_agree(tmp_path, code: str, atol: float = 1e-9) -> None:
    """Runs ``code`` with numba and with ``NUMBA_DISABLE_JIT=1``; asserts that each ran on
    the engine asked for and that the logs agree within ``atol``, NaN where NaN."""
    logs = {}
    for engine, disable in (("jit", "0"), ("python", "1")):
        out = tmp_path / f"{engine}.npy"
        done = subprocess.run(
            [sys.executable, "-c", code, str(out)], capture_output=True, text=True,
            env={**os.environ, "NUMBA_DISABLE_JIT": disable}, timeout=900,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
        assert done.stdout.split()[-1] == engine
        logs[engine] = np.load(out)
    finite = np.isfinite(logs["jit"])
    assert np.array_equal(finite, np.isfinite(logs["python"]))
    np.testing.assert_allclose(logs["jit"][finite], logs["python"][finite], rtol=0, atol=atol)
