"""The kernel contract: compiled loop against the Python loop, batches, fields, learned state."""

import math
import warnings

import numpy as np
import pytest

import tacitarm as ta
from tacitarm import (
    ArmParams,
    CentreOutTask,
    FeedbackController,
    Run,
    Segment,
    TacitLearningController,
    TaskSpaceGains,
    VelocityField,
    simulate,
    simulate_batch,
)
from tacitarm.metrics import cycle_metrics
from tacitarm.paper import START_POSTURE, make_controller, paper_arm, paper_task

mujoco = pytest.importorskip("mujoco")

# these are tests of the loop's mechanics on short runs, which are still settling
pytestmark = pytest.mark.filterwarnings("ignore::tacitarm.TacitarmWarning")


def chain(n: int, load: float = 0.1) -> ArmParams:
    """An n-link arm of the paper's total length (0.637 m) and 30 % of its mass, tapering."""
    total = 0.637
    w = np.linspace(1.5, 0.5, n)
    lengths = total * w / w.sum()
    masses = 1.08 * w / w.sum()
    segs = tuple(
        Segment(float(L), float(m), 0.45 * float(L), float(m) * (0.3 * float(L)) ** 2)
        for L, m in zip(lengths, masses, strict=True)
    )
    return ArmParams(segs, load_mass=load)


def posture(n: int) -> tuple[float, ...]:
    """The paper's start posture for n = 3; a bent arm for other n."""
    if n == 3:
        return START_POSTURE
    return (0.0, math.pi / 2) + (0.0,) * (n - 2)


def controllers(n: int):
    neutral = posture(n)
    C = (0.15,) * n
    B = (0.01,) * n
    A = (0.0,) * (n - 1) + (0.05,)
    return {
        "pd": FeedbackController(TaskSpaceGains(neutral, 20.0, A, B, C)),
        "tacit": TacitLearningController(TaskSpaceGains(neutral, 20.0, A, B, C)),
        "high_gain_pd": FeedbackController(TaskSpaceGains(neutral, 80.0, A, B, C)),
    }


CURL = VelocityField.curl(2.0)


def _parity_cases():
    """Every integrator x n x engine x field. Each leg compiles a loop of its own; the
    default suite keeps the paper's arm (n = 3) on the semi-implicit Euler step, on both
    engines and, on the native one, with a field (the loops other default tests use too);
    the other legs (RK4, n = 2 and 5, MuJoCo with a field: loops no other default test
    needs) run with the slow tests (CI runs both)."""
    cases = []
    for integrator in ("semi_implicit_euler", "rk4"):
        for n in (2, 3, 5):
            for engine in ("native", "mujoco"):
                for with_field in (False, True):
                    if with_field and n != 3:
                        continue  # the field is checked on the paper's arm
                    slow = integrator == "rk4" or n != 3 or (engine == "mujoco" and with_field)
                    ident = (
                        f"{integrator}-{n}-{engine}-{'curl-field' if with_field else 'no-field'}"
                    )
                    marks = (pytest.mark.slow,) if slow else ()
                    cases.append(
                        pytest.param(integrator, n, engine, with_field, id=ident, marks=marks)
                    )
    return cases


@pytest.mark.parametrize(("integrator", "n", "engine", "with_field"), _parity_cases())
def test_compiled_equals_python(integrator, n, engine, with_field):
    arm, task = chain(n) if n != 3 else paper_arm(0.5), paper_task()
    field = CURL if with_field else None
    kw = {"duration": 1.0, "integrator": integrator, "engine": engine, "field": field}
    for name in ("pd", "tacit", "high_gain_pd"):
        fast_c = controllers(n)[name]
        slow_c = controllers(n)[name]
        fast = simulate(arm, fast_c, task, posture(n), compiled=True, **kw)
        slow = simulate(arm, slow_c, task, posture(n), compiled=False, **kw)
        assert fast.settings["path"] == "compiled" and slow.settings["path"] == "python"
        # same law, same floating-point operations up to the target's sine (rotation
        # in the kernel, np.sin in Python: 1e-15) and summation order: ~1e-13 here
        for key in ("q", "qd", "tau_fb", "tau_ff", "endpoint", "target"):
            np.testing.assert_allclose(
                getattr(fast, key), getattr(slow, key), rtol=0, atol=1e-10, err_msg=f"{name} {key}"
            )
        np.testing.assert_allclose(
            fast.learned_state["integral_"], slow.learned_state["integral_"], rtol=0, atol=1e-10
        )
        # the controller keeps its state on both paths
        np.testing.assert_array_equal(fast_c.integral_, fast.learned_state["integral_"])
        np.testing.assert_array_equal(slow_c.integral_, slow.learned_state["integral_"])
        assert np.any(fast_c.integral_ != 0.0)


@pytest.mark.parametrize("engine", ["native", "mujoco"])
def test_divergence_report_is_the_same_on_both_paths(engine):
    arm, task = paper_arm(0.5), paper_task()
    reports = []
    for compiled in (True, False):
        with pytest.raises(ta.SimulationDiverged) as info:
            simulate(
                arm,
                make_controller("tacit"),
                task,
                START_POSTURE,
                duration=2.0,
                engine=engine,
                max_speed=1.0,
                compiled=compiled,
            )
        e = info.value
        reports.append((e.time, e.joint, e.reason, e.partial.t.shape[0]))
    assert reports[0] == reports[1]


def test_zero_field_gives_the_same_bits_as_no_field():
    arm, task = paper_arm(0.5), paper_task()
    a = simulate(arm, make_controller("tacit"), task, START_POSTURE, duration=4.0)
    b = simulate(
        arm, make_controller("tacit"), task, START_POSTURE, duration=4.0, field=VelocityField()
    )
    for key in ("q", "qd", "tau_fb", "tau_ff"):
        assert np.array_equal(getattr(a, key), getattr(b, key)), key


def test_field_is_applied_by_the_plant_and_unseen_by_the_controller():
    arm, task = paper_arm(0.5), paper_task()
    a = simulate(arm, make_controller("pd"), task, START_POSTURE, duration=2.0)
    b = simulate(arm, make_controller("pd"), task, START_POSTURE, duration=2.0, field=CURL)
    assert np.abs(a.q - b.q).max() > 1e-3  # the field moves the arm
    # the first step's torques are equal: the controller saw the same state, not the field
    np.testing.assert_array_equal(a.tau_fb[0], b.tau_fb[0])
    assert b.field == {"kind": "velocity", "B": [[0.0, 2.0], [-2.0, 0.0]]}


def test_batch_equals_single_runs_bit_for_bit():
    arm, task = paper_arm(0.5), paper_task()
    gains = [
        TaskSpaceGains(START_POSTURE, k, (0, 0, 0.05), 0.01, C)
        for k, C in ((20.0, 0.15), (10.0, 0.3), (40.0, 0.05), (20.0, 0.6))
    ]
    runs = [Run(arm, TacitLearningController(g), task, START_POSTURE, 6.0) for g in gains]
    batch = simulate_batch(runs, record="full", threads=2)
    for g, res in zip(gains, batch.results, strict=True):
        with warnings.catch_warnings():  # some of these gains spin the elbow: not the point here
            warnings.simplefilter("ignore", ta.TacitarmWarning)
            one = simulate(arm, TacitLearningController(g), task, START_POSTURE, duration=6.0)
        assert one.health == res.health
        for key in ("q", "qd", "tau_fb", "tau_ff", "endpoint", "target"):
            assert np.array_equal(getattr(one, key), getattr(res, key)), key
        assert np.array_equal(one.learned_state["integral_"], res.learned_state["integral_"])


@pytest.mark.parametrize("record", ["full", "cycles"])
def test_runs_in_lock_step_give_the_bits_of_runs_alone_when_a_lane_diverges(record, monkeypatch):
    # two runs advance in lock step (codegen.LANES, in a batch of LANES_FROM runs or more,
    # here lowered to 2): the first lane of the first pair and the second lane of the
    # second pair diverge mid-run, and the fifth run has no partner; every run must still
    # give exactly the bits it gives alone
    from tacitarm.simulation import _codegen

    assert _codegen.LANES == 2 and _codegen.lanes_for(_codegen.LANES_FROM) == 2
    assert _codegen.lanes_for(_codegen.LANES_FROM - 1) == 1
    monkeypatch.setattr(_codegen, "LANES_FROM", 2)
    arm, task = paper_arm(0.5), paper_task()
    Cs = (30.0, 0.15, 0.3, 60.0, 0.05)

    def run(C):
        g = TaskSpaceGains(START_POSTURE, 20.0, (0, 0, 0.05), 0.01, C)
        return Run(arm, TacitLearningController(g), task, START_POSTURE, 6.0)

    batch = simulate_batch([run(C) for C in Cs], record=record, threads=2)
    assert [s["status"] for s in batch.status] == ["diverged", "ok", "ok", "diverged", "ok"]
    assert batch.status[0]["t_stop_s"] != batch.status[3]["t_stop_s"]
    for i, C in enumerate(Cs):
        one = simulate_batch([run(C)], record=record)
        assert one.status[0] == batch.status[i]
        if record == "full":
            for key in ("q", "qd", "tau_fb", "tau_ff", "endpoint", "target"):
                assert np.array_equal(getattr(one.results[0], key), getattr(batch.results[i], key))
        else:
            a = one.cycles().drop(columns="run").reset_index(drop=True)
            b = batch.cycles().query("run == @i").drop(columns="run").reset_index(drop=True)
            assert a.equals(b), i
        assert np.array_equal(one.final_q[0], batch.final_q[i])
        assert np.array_equal(one.final_qd[0], batch.final_qd[i])
        assert np.array_equal(
            one.learned_state[0]["integral_"], batch.learned_state[i]["integral_"]
        )


def test_in_loop_cycle_metrics_equal_cycle_metrics_of_the_full_record():
    from tacitarm.metrics import ENERGY_READINGS

    arm, task = paper_arm(0.5), paper_task()
    runs = [
        Run(arm, make_controller(name), task, START_POSTURE, 9.0)
        for name in ("pd", "tacit", "high_gain_pd")
    ]
    full = simulate_batch(runs, record="full")
    runs = [
        Run(arm, make_controller(name), task, START_POSTURE, 9.0)
        for name in ("pd", "tacit", "high_gain_pd")
    ]
    cyc = simulate_batch(runs, record="cycles")
    assert cyc.results is None
    for i in range(3):
        for reading in ENERGY_READINGS:
            a = cycle_metrics(full.results[i], energy=reading)
            b = cyc.segment_metrics(i, reading)
            assert len(a) == len(b) == 4  # whole cycles only
            for key in (
                "t_end",
                "error_rms",
                "energy",
                "energy_ff",
                "energy_fb",
                "share_ff",
                "share_fb",
                "energy_joint",
                "correlation",
            ):
                np.testing.assert_allclose(
                    getattr(b, key),
                    getattr(a, key),
                    rtol=1e-9,
                    atol=0,
                    err_msg=f"{i} {reading} {key}",
                )
    df = cyc.cycles()
    for col in (
        "run",
        "cycle",
        "t_end_s",
        "error_rms_m",
        "energy_j",
        "energy_ff_j",
        "energy_fb_j",
        "share_ff",
        "share_fb",
        "correlation",
    ):
        assert col in df.columns
    assert len(df) == 12 and df["cycle"].tolist()[:4] == [1, 2, 3, 4]


def test_a_diverging_run_does_not_stop_the_others():
    arm, task = paper_arm(0.5), paper_task()
    runs = [
        Run(arm, make_controller("tacit"), task, START_POSTURE, 4.0),
        Run(arm, make_controller("tacit"), task, START_POSTURE, 4.0, max_speed=1.0),
    ]
    out = simulate_batch(runs, record="cycles")
    assert out.status[0]["status"] == "ok" and out.status[0]["t_stop_s"] == 4.0
    assert out.status[1]["status"] == "diverged" and out.status[1]["t_stop_s"] < 1.0
    assert out.status[1]["joint"] in arm.joint_names
    assert len(out.segment_metrics(0)) == 2 and len(out.segment_metrics(1)) == 0


def test_bad_run_is_rejected_before_any_work_with_its_index():
    arm, task = paper_arm(0.5), paper_task()
    runs = [
        Run(arm, make_controller("tacit"), task, START_POSTURE, 4.0),
        Run(arm, make_controller("tacit"), task, START_POSTURE, 4.0, dt=-1e-3),
    ]
    with pytest.raises(ta.ParameterError, match=r"runs\[1\]: dt \[s\] must be > 0"):
        simulate_batch(runs)
    with pytest.raises(ta.ParameterError, match="record must be"):
        simulate_batch(runs[:1], record="every:0")
    shared = make_controller("tacit")
    with pytest.raises(ta.ParameterError, match=r"runs\[1\]\.controller is the same object"):
        simulate_batch([Run(arm, shared, task, START_POSTURE, 2.0)] * 2)


def test_record_every_k_subsamples_the_full_record():
    arm, task = paper_arm(0.5), paper_task()
    full = simulate(arm, make_controller("tacit"), task, START_POSTURE, duration=4.0)
    sub = simulate(
        arm, make_controller("tacit"), task, START_POSTURE, duration=4.0, record="every:10"
    )
    np.testing.assert_array_equal(sub.q, full.q[::10])
    np.testing.assert_array_equal(sub.t, full.t[::10])
    assert sub.sample_dt == pytest.approx(0.01)


def test_reset_false_continues_learning():
    arm, task = paper_arm(0.5), paper_task()
    whole = simulate(arm, make_controller("tacit"), task, START_POSTURE, duration=8.0)
    ctrl = make_controller("tacit")
    first = simulate(arm, ctrl, task, START_POSTURE, duration=4.0)
    second = simulate(arm, ctrl, task, first.final_q, first.final_qd, duration=4.0, reset=False)
    # the second half of one 8 s run, up to the target's sine evaluated from t = 0 again
    np.testing.assert_allclose(second.q, whole.q[4000:], rtol=0, atol=1e-9)
    np.testing.assert_allclose(ctrl.integral_, whole.learned_state["integral_"], atol=1e-9)
    # and the default resets it
    third = simulate(arm, ctrl, task, START_POSTURE, duration=4.0)
    np.testing.assert_array_equal(third.q, first.q)


class DoubledTacit(TacitLearningController):
    """A subclass that changes the law but not the kernel."""

    def compute(self, obs):
        fb, ff = super().compute(obs)
        return ta.ControlOutput(2.0 * fb, ff)


def test_overriding_compute_without_a_kernel_runs_on_the_python_path():
    arm, task = paper_arm(0.5), paper_task()
    g = make_controller("tacit").gains
    res = simulate(arm, DoubledTacit(g), task, START_POSTURE, duration=0.5)
    base = simulate(arm, TacitLearningController(g), task, START_POSTURE, duration=0.5)
    assert res.settings["path"] == "python"
    assert "overrides compute()" in res.settings["path_reason"]
    assert res.controller["class"].endswith("DoubledTacit")
    # its own law ran: the first step's feedback is doubled (later steps follow another path)
    np.testing.assert_allclose(res.tau_fb[0], 2.0 * base.tau_fb[0], rtol=1e-12)
    with pytest.raises(ta.ParameterError, match="compiled=True"):
        simulate(arm, DoubledTacit(g), task, START_POSTURE, duration=0.5, compiled=True)


def test_centre_out_trials_and_metrics_per_trial():
    task = CentreOutTask(n_trials=16, seed=3)
    order = task.order()
    assert sorted(order[:8]) == list(range(8)) and sorted(order[8:]) == list(range(8))
    assert not np.array_equal(order, CentreOutTask(n_trials=16, seed=4).order())
    arm = paper_arm(0.0)
    res = simulate(arm, make_controller("tacit"), task, START_POSTURE, duration=8.0)
    m = cycle_metrics(res)
    assert len(m) == 4 and np.allclose(m.t_end, [2.0, 4.0, 6.0, 8.0])
    # the kernel's target equals the task's own numpy formula
    r = task.evaluate(res.t)[0]
    np.testing.assert_allclose(res.target, r, rtol=0, atol=1e-12)
    # the reach goes out to the circle and back
    d = np.linalg.norm(res.target - np.array(task.centre), axis=1)
    assert d.max() == pytest.approx(0.1) and d[0] == 0.0
    # in-loop per-trial metrics equal cycle_metrics of the record
    cyc = simulate_batch([Run(arm, make_controller("tacit"), task, START_POSTURE, 8.0)])
    np.testing.assert_allclose(cyc.segment_metrics(0).error_rms, m.error_rms, rtol=1e-9)


def test_centre_out_velocity_and_acceleration_are_derivatives():
    task = CentreOutTask()
    t = np.linspace(0.0, 6.0, 60001)
    r, rd, rdd = task.evaluate(t)
    h = t[1] - t[0]
    np.testing.assert_allclose(np.gradient(r, h, axis=0), rd, atol=2e-5)
    np.testing.assert_allclose(np.gradient(rd, h, axis=0), rdd, atol=2e-3)


def test_line_task_velocity_and_acceleration():
    task = paper_task()
    t = np.linspace(0.0, 4.0, 40001)
    r, rd, rdd = task.evaluate(t)
    h = t[1] - t[0]
    np.testing.assert_allclose(np.gradient(r, h, axis=0)[1:-1], rd[1:-1], atol=1e-6)
    np.testing.assert_allclose(np.gradient(rd, h, axis=0)[1:-1], rdd[1:-1], atol=1e-5)


def test_segment_bounds_match_the_kernels_segment_index():
    from tacitarm.kernel import Kernel

    for task, dt in ((paper_task(), 1e-3), (CentreOutTask(n_trials=3), 2e-3)):
        k: Kernel = task.kernel(dt)
        n_steps = 4000
        seg = np.empty(n_steps, dtype=np.int64)
        state = tuple(s.copy() for s in k.state)
        r, rd, rdd = np.zeros(2), np.zeros(2), np.zeros(2)
        for j in range(n_steps):
            seg[j] = k.fn(j, j * dt, k.params, state, r, rd, rdd)
        for i, (a, b) in enumerate(task.segment_bounds(n_steps, dt)):
            assert np.all(seg[a:b] == i)


def test_a_users_own_kernel_runs_compiled_and_matches_its_python_law():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "own_controller.py"
    spec = importlib.util.spec_from_file_location("own_controller", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    arm, task = paper_arm(0.5), paper_task()
    fast = simulate(arm, mod.DampedTracking(), task, START_POSTURE, duration=2.0, compiled=True)
    slow = simulate(arm, mod.DampedTracking(), task, START_POSTURE, duration=2.0, compiled=False)
    assert fast.settings["path"] == "compiled"
    np.testing.assert_allclose(fast.q, slow.q, rtol=0, atol=1e-10)
    np.testing.assert_allclose(fast.tau_fb, slow.tau_fb, rtol=0, atol=1e-10)
    assert fast.controller["k"] == 20.0


def test_cycles_table_equals_each_runs_metrics():
    arm, task = paper_arm(0.5), paper_task()
    runs = [Run(arm, make_controller(n), task, START_POSTURE, 8.0) for n in ("pd", "tacit")]
    out = simulate_batch(runs, record="cycles")
    df = out.cycles()
    for i in range(2):
        m = out.segment_metrics(i)
        rows = df[df.run == i]
        np.testing.assert_array_equal(rows.energy_j.to_numpy(), m.energy)
        np.testing.assert_array_equal(rows.var_energy_j.to_numpy(), m.variability["energy"])
        np.testing.assert_array_equal(rows.energy_shoulder_j.to_numpy(), m.energy_joint[:, 0])


def test_fma_rounds_once():
    # 0.1 * 10 rounds to exactly 1.0, so unfused (0.1 * 10) - 1 is 0; fused, the
    # exact product's excess over 1 survives: 2**-54 (0.1 is 0.1 + 2**-54 / 10)
    from numba import njit

    from tacitarm.kernel import fma

    @njit
    def fused(a, b, c):
        return fma(a, b, c)

    assert 0.1 * 10.0 - 1.0 == 0.0
    assert fused(0.1, 10.0, -1.0) == 2.0**-54
    assert fused(3, 2, 1) == 7.0  # integers are converted
