"""The NMPC on compiled C (``jit=True``) and its estimator on the compiled integrator (``backend``).

Both are speed options that must not change a number: the tests compare to the bit. The NMPC's
problems here are small (horizon 2, one RK4 step per period: a second or two of gcc), so that
the compile runs on every test run; the default NMPC's 25 s compile is not repeated here.
"""

import os
import subprocess

import gymnasium as gym
import numpy as np
import pytest
from numpy.testing import assert_array_equal

import ballbeam_gym  # noqa: F401
from ballbeam_gym.disturbances import Pulse
from ballbeam_gym.model import BallBeamModel
from ballbeam_gym.references import Sine

ca = pytest.importorskip("casadi")
from ballbeam_gym.controllers import NMPC, _compiled  # noqa: E402

SMALL = {"horizon": 2, "rk4_substeps": 1}


def _voltages(ctrl, seed=3, steps=1500):
    """The voltages of an episode of the v1 observation (a moving reference, a pulse)."""
    env = gym.make("BallBeam-v1", target=Sine(0.2, 0.05, 4.0), disturbance=Pulse(0.7, 0.1, 0.01))
    obs, _ = env.reset(seed=seed)
    state, out = None, []
    for _ in range(steps):
        u, state = ctrl.predict(obs, state)
        out.append(float(np.ravel(u)[0]))
        obs, *_ = env.step(u)
    return np.array(out)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A cache directory of the test's own, and a working directory that must stay empty."""
    monkeypatch.setenv("BALLBEAM_CACHE_DIR", str(tmp_path / "cache"))
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    return tmp_path / "cache" / "casadi"


def _compiles(monkeypatch):
    """Count the compiler's runs (the real compiler still runs)."""
    runs = []
    real = subprocess.run

    def counting(command, *args, **kwargs):
        runs.append(command)
        return real(command, *args, **kwargs)

    monkeypatch.setattr(_compiled.subprocess, "run", counting)
    return runs


@pytest.mark.parametrize("solver", ["fatrop", "ipopt", "sqpmethod"])
def test_compiled_nmpc_gives_the_same_voltages_to_the_bit(cache, monkeypatch, solver):
    runs = _compiles(monkeypatch)
    plain = NMPC(solver=solver, **SMALL)
    compiled = NMPC(solver=solver, jit=True, **SMALL)
    assert compiled.jit and not plain.jit and "jit=True" in repr(compiled)
    assert "External" in str(compiled._nlpsol.get_function("nlp_hess_l"))
    assert "External" in str(compiled._gamma) and "External" in str(compiled._phi_num)
    assert len(runs) == 1  # one library: the solver's functions, Gamma and the model step
    u_plain, u_compiled = _voltages(plain), _voltages(compiled)
    assert np.ptp(u_plain) > 1.0  # the episode moves the beam: the comparison means something
    assert_array_equal(u_compiled, u_plain)
    assert os.listdir(".") == []  # nothing written where the user works
    assert [p.suffix for p in cache.iterdir()] == [".so"]


def test_a_problem_compiles_once_and_loads_from_the_cache_after(cache, monkeypatch):
    runs = _compiles(monkeypatch)
    NMPC(jit=True, **SMALL)
    NMPC(jit=True, **SMALL)  # the same problem: loaded
    assert len(runs) == 1
    NMPC(jit=True, horizon=1, rk4_substeps=1)  # another problem: its own library
    NMPC(jit=True, q=(500.0, 100.0, 100.0, 1.0), **SMALL)  # the weights are in the code too
    assert len(runs) == 3
    assert len(list(cache.glob("*.so"))) == 3
    assert not list(cache.glob(".*.tmp"))  # no half-written library left behind


def test_an_unwritable_cache_compiles_into_a_directory_of_the_process(tmp_path, monkeypatch):
    blocked = tmp_path / "file"
    blocked.write_text("a file where the cache's parent directory would be")
    monkeypatch.setenv("BALLBEAM_CACHE_DIR", str(blocked))
    ctrl = NMPC(jit=True, **SMALL)
    assert np.isfinite(_voltages(ctrl, steps=100)).all()
    assert blocked.read_text().startswith("a file")


def test_without_a_compiler_or_with_a_failing_one_jit_is_refused_by_name(cache, monkeypatch):
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", "")
    with pytest.raises(RuntimeError, match=r"needs a C compiler.*jit=False"):
        NMPC(jit=True, **SMALL)
    monkeypatch.undo()
    monkeypatch.setenv("BALLBEAM_CACHE_DIR", str(cache.parent))
    monkeypatch.setenv("CC", "false")
    with pytest.raises(RuntimeError, match=r"compiling ballbeam_nmpc's C code failed \(false "):
        NMPC(jit=True, **SMALL)
    assert not cache.exists() or not list(cache.iterdir())


def test_jit_must_be_a_bool():
    with pytest.raises(ValueError, match=r"NMPC jit must be True or False, got 'yes'"):
        NMPC(jit="yes", **SMALL)


def test_cache_directory_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("BALLBEAM_CACHE_DIR", str(tmp_path))
    assert _compiled.cache_directory() == tmp_path / "casadi"
    monkeypatch.delenv("BALLBEAM_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert _compiled.cache_directory() == tmp_path / "xdg" / "ballbeam-tsfadsc" / "casadi"


# --- the estimator's integrator: Numba or Python, the same numbers ---------------------------------
def test_the_estimator_on_numba_gives_the_python_voltages_to_the_bit():
    pytest.importorskip("numba")
    python = NMPC(backend="python", **SMALL)
    compiled = NMPC(backend="numba", **SMALL)
    assert (python.backend, compiled.backend, NMPC(**SMALL).backend) == ("python", "numba", "numba")
    assert_array_equal(_voltages(compiled), _voltages(python))
    state = python.predict(np.array([0.1, 0.05, 0.08, 0.3, 0.2, 0.0, 0.0]))[1]
    row = state.ravel().tolist()
    x, fields = [0.11, 0.06, 0.07, 0.2], python.state_fields
    assert python._estimate(x, 0.1, row) == compiled._estimate(x, 0.1, row)
    # the estimator's prediction is the public model's step, which the docs say it is
    x_prev = row[fields.index("x1_prev") : fields.index("x4_prev") + 1]
    u_prev = row[fields.index("held_voltage")] + 0.1
    m = compiled.estimator_model
    predicted = compiled._integrate(
        m.code, *x_prev, u_prev, 0, 20, (0, 20, 0.0), m.c, m.omega, 0.001, m.params.x3_stop
    )[:4]
    assert_array_equal(np.array(predicted), BallBeamModel("nominal").phi(x_prev, u_prev, 0.02))


def test_a_bad_backend_is_refused_by_name():
    with pytest.raises(ValueError, match=r"unknown backend 'gpu'; valid backends are"):
        NMPC(backend="gpu", **SMALL)


def test_compare_with_a_compiled_nmpc_spec_on_the_default_executor(tmp_path):
    """As a user runs it: the spec turns jit on, the parent compiles, the workers load the cache."""
    import csv
    import sys

    cache = tmp_path / "cache"
    env = {**os.environ, "BALLBEAM_CACHE_DIR": str(cache)}
    spec = "small=nmpc:jit=True:horizon=2:rk4_substeps=1"
    plain = "plain=nmpc:horizon=2:rk4_substeps=1"
    done = subprocess.run(
        [sys.executable, "-m", "ballbeam_gym.lab", "compare", "--suite", "paper", "--policy",
         spec, plain, "--seconds", "1", "--out", str(tmp_path / "r"), "--no-figures",
         "--no-timing", "--jobs", "2"],
        capture_output=True, text=True, timeout=300, env=env, cwd=tmp_path,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    assert len(list((cache / "casadi").glob("*.so"))) == 1
    with open(tmp_path / "r" / "episodes.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    by_policy = {}
    for row in rows:
        metrics = {k: v for k, v in row.items() if k not in ("policy", "label")}
        by_policy.setdefault(row["policy"], []).append(metrics)
    assert set(by_policy) == {"small", "plain"} and len(by_policy["small"]) >= 4
    assert by_policy["small"] == by_policy["plain"]  # the same episodes, to the last digit
