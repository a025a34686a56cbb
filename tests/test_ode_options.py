"""ODE's options (stepper, ERP, CFM, inertia) as engine parameters of a run description.

The schema (:data:`tacitarm.engines.ode.engine.OPTIONS`) checks them wherever
they are given: a :class:`tacitarm.RunSpec`, the ``[run.engine_options]`` table
of an experiment file, a sweep of that table. The tests of this file that do
not build an ODE world need no ODE library.
"""

import dataclasses
import json
import math
import os
import pickle
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import tacitarm
from tacitarm import ParameterError, RunSpec
from tacitarm.engines import ENGINES, engine_class, engine_options
from tacitarm.engines.ode import _lib
from tacitarm.engines.ode.engine import (
    DEFAULT_CFM,
    DEFAULT_ERP,
    DEFAULT_QUICK_ITERATIONS,
    OPTIONS,
    OdeEngine,
    capsule_inertia,
    ode_bodies,
)
from tacitarm.paper import paper_arm
from tacitarm.spec import load_experiment

try:
    _lib.load()
    NO_ODE = None
except ParameterError as _exc:  # pragma: no cover - depends on the machine
    NO_ODE = f"the ODE shared library is not installed (apt install libode8): {_exc}"

needs_ode = pytest.mark.skipif(NO_ODE is not None, reason=NO_ODE or "")


def test_the_schema_is_registered_with_odes_defaults():
    part = ENGINES.get("ode")
    assert part.keys == (
        "stepper",
        "quick_iterations",
        "erp",
        "cfm",
        "inertia",
        "capsule_radius_m",
    )
    assert part.params is OPTIONS
    defaults = engine_options("ode")
    assert defaults["stepper"] == "world" and defaults["inertia"] == "given"
    assert (defaults["erp"], defaults["cfm"]) == (0.2, 1e-10)
    assert defaults["quick_iterations"] == 20
    # describe() comes from the schema
    text = part.describe()
    for key in part.keys:
        assert key in text
    assert "one of world, quick" in text and "<= 1" in text
    # the other engines take no options
    assert ENGINES.get("native").keys == () and ENGINES.get("mujoco").keys == ()


@needs_ode
def test_the_defaults_are_what_ode_itself_sets():
    """A fresh ODE world (libode 0.16, double precision): ERP 0.2, CFM 1e-10, 20 iterations."""
    lib = _lib.load()
    world = lib.dWorldCreate()
    try:
        assert lib.dWorldGetERP(world) == DEFAULT_ERP
        assert lib.dWorldGetCFM(world) == DEFAULT_CFM
        assert lib.dWorldGetQuickStepNumIterations(world) == DEFAULT_QUICK_ITERATIONS
    finally:
        lib.dWorldDestroy(world)


def test_unknown_and_bad_options_name_key_value_and_allowed():
    with pytest.raises(ParameterError) as info:
        RunSpec(engine="ode", engine_options={"stpper": "quick"})
    msg = str(info.value)
    assert msg.startswith("run.engine_options.stpper: engine 'ode' has no option 'stpper'")
    assert "(given 'quick')" in msg and "'stepper'" in msg and "capsule_radius_m" in msg
    with pytest.raises(ParameterError, match=r"run.engine_options.erp: must be <= 1, got 1.5"):
        RunSpec(engine="ode", engine_options={"erp": 1.5})
    with pytest.raises(ParameterError, match=r"run.engine_options.cfm: must be >= 0"):
        RunSpec(engine="ode", engine_options={"cfm": -1e-5})
    with pytest.raises(ParameterError, match=r"stepper: must be one of \['world', 'quick'\]"):
        RunSpec(engine="ode", engine_options={"stepper": "fast"})
    with pytest.raises(ParameterError, match=r"quick_iterations: must be an integer"):
        RunSpec(engine="ode", engine_options={"quick_iterations": 2.5})
    with pytest.raises(ParameterError, match=r"engine 'native' has no option 'erp' \(given 0.5\)"):
        RunSpec(engine_options={"erp": 0.5})
    with pytest.raises(ParameterError, match=r"run.engine_options: must be a table"):
        RunSpec(engine="ode", engine_options=[("erp", 0.5)])


def test_options_only_when_given_so_that_digests_stay():
    plain = RunSpec(engine="ode", controller="pd", duration_s=4.0)
    assert "engine_options" not in plain.to_dict()
    # ODE's defaults given are the same run: same table, same digest
    same = RunSpec(engine="ode", controller="pd", duration_s=4.0, engine_options={"erp": 0.2})
    assert same == plain and same.digest() == plain.digest()
    assert RunSpec(engine="ode", controller="pd", duration_s=4.0, engine_options={}) == plain
    quick = plain.replace(engine_options={"stepper": "quick", "cfm": 0})
    opts = quick.to_dict()["engine_options"]
    assert opts == {**engine_options("ode"), "stepper": "quick", "cfm": 0.0}
    assert quick != plain and quick.digest() != plain.digest()
    # round trips: dict and TOML
    assert RunSpec.from_dict(quick.to_dict()) == quick
    text = quick.to_toml()
    assert "[run.engine_options]" in text and 'stepper = "quick"' in text
    assert RunSpec.from_toml(text) == quick
    assert quick.engine_options == opts


def test_describe_names_what_differs_from_odes_defaults():
    base = RunSpec(engine="ode", controller="pd", duration_s=4.0)
    assert base.describe().endswith("4 s, engine ode")
    spec = base.replace(engine_options={"stepper": "quick", "erp": 0.5})
    assert spec.describe().endswith("4 s, engine ode (stepper quick, erp 0.5)")
    geo = base.replace(engine_options={"inertia": "geometry", "capsule_radius_m": 0.03})
    assert geo.describe().endswith("engine ode (inertia geometry, capsule_radius_m 0.03)")
    # a radius without geometry inertias changes nothing and is not named
    assert (
        base.replace(engine_options={"capsule_radius_m": 0.03}).describe().endswith("engine ode")
    )


def test_the_run_carries_the_options_to_the_engine():
    spec = RunSpec(engine="ode", controller="pd", duration_s=4.0, engine_options={"erp": 0.5})
    run = spec.to_run()
    assert type(run.engine) is str and run.engine == "ode"
    assert run.engine_options == {**engine_options("ode"), "erp": 0.5}
    back = pickle.loads(pickle.dumps(run.engine_options))
    assert back == run.engine_options
    # without options the run has none
    plain = RunSpec(engine="ode").to_run()
    assert type(plain.engine) is str and plain.engine_options is None
    assert engine_class("ode") is OdeEngine


@needs_ode
def test_the_engine_is_built_with_the_options():
    from tacitarm.simulation.run import prepare

    opts = {"stepper": "quick", "quick_iterations": 7, "erp": 0.5, "cfm": 1e-4}
    spec = RunSpec(engine="ode", controller="pd", duration_s=2.0, engine_options=opts)
    eng = prepare(None, spec.to_run(), compiled=None, reset=True).engine
    lib = _lib.load()
    assert (eng.stepper, eng.quick_iterations) == ("quick", 7)
    assert lib.dWorldGetERP(eng._world) == 0.5 and lib.dWorldGetCFM(eng._world) == 1e-4
    assert lib.dWorldGetQuickStepNumIterations(eng._world) == 7
    assert eng.kernel().params[3] is True  # the quick stepper in the compiled loop


def test_capsule_inertia_has_the_thin_rod_and_sphere_limits():
    assert capsule_inertia(2.0, 0.3, 1e-9) == pytest.approx(2.0 * 0.3**2 / 12, rel=1e-6)
    r = 0.05
    assert capsule_inertia(2.0, 0.0, r) == pytest.approx(0.4 * 2.0 * r * r, rel=1e-12)


@needs_ode
def test_capsule_inertia_is_odes_own():
    """Against ``dMassSetCapsuleTotal`` (direction 3: the capsule along z; I[0] is transverse)."""
    lib = _lib.load()
    mass = _lib.DMass()
    for m, length, r in ((0.593, 0.282, 0.04), (0.355, 0.269, 0.03), (0.13, 0.086, 0.05)):
        lib.dMassSetCapsuleTotal(mass, m, 3, r, length)
        assert capsule_inertia(m, length, r) == pytest.approx(mass.I[0], rel=1e-12)


def test_geometry_inertia_replaces_the_given_one():
    arm = paper_arm(0.5)
    given = ode_bodies(arm)
    geo = ode_bodies(arm, "geometry", 0.04)
    for i, ((m0, c0, i0), (m1, c1, i1)) in enumerate(zip(given, geo, strict=True)):
        assert (m0, c0) == (m1, c1)  # masses and centres of mass as given
        if i < 2:
            seg = arm.segments[i]
            assert i0 == seg.inertia and i1 == capsule_inertia(seg.mass, seg.length, 0.04)
    # 4 cm capsules carry about half as much again as the paper's inertias (upper arm)
    assert geo[0][2] / given[0][2] == pytest.approx(1.53, abs=0.01)
    with pytest.raises(ParameterError, match="inertia must be one of"):
        ode_bodies(arm, "measured")


def test_an_experiment_file_sets_them_in_its_run_table():
    exp = load_experiment(
        textwrap.dedent(
            """
            [run]
            engine = "ode"
            controller = "pd"
            duration_s = 4.0

            [run.engine_options]
            stepper = "quick"
            erp = 0.5

            [sweep]
            load_kg = [0.0, 0.5]
            """
        )
    )
    specs = exp.specs()
    assert exp.n_runs == 2
    for spec, load in zip(specs, (0.0, 0.5), strict=True):
        assert spec["load_kg"] == load
        assert spec["engine_options"] == {**engine_options("ode"), "stepper": "quick", "erp": 0.5}
    assert exp.estimated_seconds(threads=1) > 0  # the dry run's cost, from the registration
    with pytest.raises(ParameterError, match=r"run.engine_options.iterations: engine 'ode' has"):
        load_experiment('[run]\nengine = "ode"\n[run.engine_options]\niterations = 5\n')


@needs_ode
def test_runs_with_different_options_in_one_threaded_batch():
    """Each run steps its own world with its own options, on two threads at once.

    Before each world had a threading implementation of its own, two numba
    threads stepping two ODE worlds aborted the process ("ODE INTERNAL ERROR 1:
    ... ReleaseAJob()"): the test runs in a subprocess so that a regression fails
    it rather than killing the test session.
    """
    code = textwrap.dedent(
        """
        import json
        import numpy as np
        import tacitarm
        base = tacitarm.RunSpec(engine="ode", controller="pd", duration_s=2.0)
        options = [{}, {"stepper": "quick", "quick_iterations": 2}, {"erp": 0.9, "cfm": 1e-3},
                   {"inertia": "geometry"}]
        specs = [base.replace(engine_options=o) for o in options]
        together = tacitarm.simulate_batch(specs, threads=2)
        assert all(s["status"] == "ok" for s in together.status), together.status
        e = [together.segment_metrics(i).energy for i in range(4)]
        alone = [tacitarm.simulate_batch([s], threads=1).segment_metrics(0).energy for s in specs]
        for a, b in zip(e, alone):
            np.testing.assert_array_equal(a, b)
        # geometry's inertias change the energy; the looser constraints barely do
        print(json.dumps([float(x[-1]) for x in e]))
        """
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=600, env=os.environ
    )
    assert out.returncode == 0, out.stderr[-2000:]
    energies = json.loads(out.stdout.strip().splitlines()[-1])
    assert all(math.isfinite(x) for x in energies)
    assert abs(energies[3] / energies[0] - 1) > 1e-3
    np.testing.assert_allclose(energies[:3], energies[0], rtol=1e-2)


def test_top_level_names():
    """The options are a field of the run, not carried by the engine's name."""
    assert "EngineChoice" not in tacitarm.engines.__all__
    assert not hasattr(tacitarm.engines, "EngineChoice")
    assert "engine_options" in {f.name for f in dataclasses.fields(tacitarm.Run)}


def test_the_dry_run_cost_reads_the_stepper():
    """Measured 13.1 us a step for dWorldStep and 34.6 us for dWorldQuickStep (20 iterations)."""
    from tacitarm.spec import step_cost_factor

    world = step_cost_factor("ode", "semi_implicit_euler")
    assert world == step_cost_factor("ode", "semi_implicit_euler", engine_options("ode")) == 40.0
    quick = step_cost_factor("ode", "semi_implicit_euler", {"stepper": "quick"})
    assert quick / world == pytest.approx(2.6)
    many = {"stepper": "quick", "quick_iterations": 200}
    assert step_cost_factor("ode", "semi_implicit_euler", many) > quick
    assert step_cost_factor("native", "semi_implicit_euler", {}) == 1.0


@needs_ode
def test_the_quick_stepper_gives_the_same_bits_again_and_on_many_threads():
    """ODE's quick stepper reorders its constraints from ODE's one global generator.

    Before the seed was set at each step, the second of two identical runs in
    one process ended about 1e-10 rad from the first; several lanes on several
    threads would share the generator. Now the run gives the same bits again, on
    any number of lanes and threads (they step one after another), and on the
    plain-Python path's engine step as in the compiled loop's.
    """
    spec = RunSpec.from_dict(
        {
            "controller": "tacit",
            "duration_s": 4.0,
            "dt_s": 0.01,
            "engine": "ode",
            "engine_options": {"stepper": "quick"},
        }
    )
    first = tacitarm.simulate_batch([spec], record="cycles").final_q[0]
    again = tacitarm.simulate_batch([spec, spec, spec], record="cycles", threads=2).final_q
    for lane in again:
        np.testing.assert_array_equal(lane, first)
    session = tacitarm.Session([spec, spec, spec], record="cycles", threads=2)  # one by one too
    for _ in range(4):
        session.advance(100)
    for lane in session.result().final_q:
        np.testing.assert_array_equal(lane, first)
    eng = engine_class("ode")(paper_arm(), 0.01, stepper="quick")
    assert not eng.thread_safe and engine_class("ode")(paper_arm(), 0.01).thread_safe
    ends = []
    for _ in range(2):
        eng.reset(np.array([0.3, 0.5, 0.2]), np.zeros(3))
        for _ in range(200):
            eng.step(np.array([0.5, -0.2, 0.1]))
        ends.append(eng.q.copy())
    np.testing.assert_array_equal(ends[0], ends[1])
