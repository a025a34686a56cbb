import os
import sys

# the suite keeps the bytecode of its modules and of tacitarm's (in __pycache__, ignored by
# git) even where PYTHONDONTWRITEBYTECODE is set: each test process would otherwise compile
# them, and pytest rewrite the asserts of every test module, afresh (about 4 s a process)
sys.dont_write_bytecode = False

os.environ.setdefault("MUJOCO_GL", "egl")  # headless offscreen rendering for the MuJoCo tests
os.environ.setdefault("MPLBACKEND", "Agg")  # figures are drawn headless in the tests

import numpy as np  # noqa: E402 (after the bytecode switch above)
import pytest  # noqa: E402

from tacitarm.arm.model import ArmParams, Segment  # noqa: E402


def random_arm(rng: np.random.Generator, n: int, load: bool = True) -> ArmParams:
    """An arm with parameters in human ranges: 0.05-0.4 m, 0.1-3 kg."""
    segs = []
    for _ in range(n):
        L = rng.uniform(0.05, 0.4)
        m = rng.uniform(0.1, 3.0)
        segs.append(Segment(L, m, rng.uniform(0.2, 0.8) * L, m * (rng.uniform(0.2, 0.4) * L) ** 2))
    return ArmParams(tuple(segs), load_mass=rng.uniform(0.0, 1.0) if load else 0.0)


@pytest.fixture
def rng():
    return np.random.default_rng(20140101)
