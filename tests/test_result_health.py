"""Issue 8, the simulation side: files never half-written, clear load errors, nonsense named."""

import json
import math
import zipfile

import numpy as np
import pytest

import tacitarm
from tacitarm import ParameterError, SimulationResult, simulate
from tacitarm.paper import START_POSTURE, make_controller, paper_arm, paper_task
from tacitarm.simulation.stability import check_step_stability


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    res = simulate(
        paper_arm(0.5), make_controller("tacit"), paper_task(), START_POSTURE, duration=2.0
    )
    path = res.save(tmp_path_factory.mktemp("saved") / "run.npz")
    return res, path


def test_save_round_trips_learned_state_health_and_q0(saved):
    res, path = saved
    back = SimulationResult.load(path)
    np.testing.assert_array_equal(back.learned_state["integral_"], res.learned_state["integral_"])
    np.testing.assert_array_equal(back.q0, START_POSTURE)
    assert back.health == res.health and back.field is None


def test_interrupted_save_leaves_no_file(saved, tmp_path, monkeypatch):
    res, _ = saved

    def boom(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savez_compressed", boom)
    with pytest.raises(KeyboardInterrupt):
        res.save(tmp_path / "run.npz")
    assert list(tmp_path.iterdir()) == []


def test_truncated_file_is_a_clear_error(saved, tmp_path):
    _, path = saved
    data = path.read_bytes()
    bad = tmp_path / "truncated.npz"
    bad.write_bytes(data[: len(data) // 2])
    with pytest.raises(ParameterError, match=r"truncated\.npz.*not a readable tacitarm result"):
        SimulationResult.load(bad)


def test_not_an_npz_is_a_clear_error(tmp_path):
    bad = tmp_path / "notes.npz"
    bad.write_text("hello")
    with pytest.raises(ParameterError, match=r"notes\.npz"):
        SimulationResult.load(bad)


def rewrite(path, out, *, drop=(), meta_change=None):
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files if k not in drop}
    meta = json.loads(str(arrays["metadata"]))
    if meta_change:
        meta_change(meta)
    arrays["metadata"] = np.array(json.dumps(meta))
    np.savez(out, **arrays)
    return out


def test_other_version_missing_field_and_bad_metadata(saved, tmp_path):
    _, path = saved
    future = rewrite(path, tmp_path / "v9.npz", meta_change=lambda m: m.update(format_version=9))
    with pytest.raises(ParameterError, match=r"v9\.npz.*format_version 9"):
        SimulationResult.load(future)
    missing = rewrite(path, tmp_path / "noq.npz", drop=("qd",))
    with pytest.raises(ParameterError, match=r"noq\.npz.*missing the field\(s\) \['qd'\]"):
        SimulationResult.load(missing)
    noarm = rewrite(path, tmp_path / "noarm.npz", meta_change=lambda m: m.pop("arm"))
    with pytest.raises(ParameterError, match=r"noarm\.npz.*missing the metadata field 'arm'"):
        SimulationResult.load(noarm)
    with zipfile.ZipFile(tmp_path / "nometa.npz", "w") as z:
        z.writestr("q.npy", b"")
    with pytest.raises(ParameterError, match=r"nometa\.npz"):
        SimulationResult.load(tmp_path / "nometa.npz")
    with pytest.raises(FileNotFoundError, match="no saved result"):
        SimulationResult.load(tmp_path / "absent.npz")


def test_a_heavy_load_run_is_named_nonsense():
    # at the paper's gains a 1.0 kg load (0.3 kg scaled) is not tracked: the arm spins
    with pytest.warns(tacitarm.TacitarmWarning) as record:
        res = simulate(
            paper_arm(1.0), make_controller("tacit"), paper_task(), START_POSTURE, duration=70.0
        )
    assert {"spinning", "strayed"} <= set(res.health)
    assert res.status != "ok"
    text = " ".join(str(w.message) for w in record)
    assert "full turns" in text and "strayed" in text


def test_direction_2_is_named_unsettled_or_spinning():
    task = paper_task().tilted(math.radians(60.0))
    with pytest.warns(tacitarm.TacitarmWarning):
        res = simulate(
            paper_arm(0.0), make_controller("tacit"), task, START_POSTURE, duration=70.0
        )
    assert res.health and res.status != "ok"


def test_the_papers_runs_are_healthy():
    for load in (0.0, 0.5):
        for name in ("pd", "tacit", "high_gain_pd"):
            res = simulate(
                paper_arm(load), make_controller(name), paper_task(), START_POSTURE, duration=70.0
            )
            assert res.health == {} and res.status == "ok", (name, load, res.health)


def test_step_check_says_what_it_checked_and_never_advises_rk4_to_rk4():
    arm, ctrl = paper_arm(), make_controller("high_gain_pd")
    with pytest.raises(ParameterError, match="integrator='rk4'") as euler:
        check_step_stability(arm, ctrl, START_POSTURE, 0.1, "semi_implicit_euler")
    with pytest.raises(ParameterError) as rk4:
        check_step_stability(arm, ctrl, START_POSTURE, 0.1, "rk4")
    assert "integrator='rk4'" not in str(rk4.value)
    # both were refused at a sampled posture, not the start one, and say so
    for exc in (euler, rk4):
        assert "sampled over the joint space" in str(exc.value)
    # at the start posture hanging straight down, Euler at 0.05 s is refused there
    with pytest.raises(ParameterError, match="at the start posture"):
        check_step_stability(arm, ctrl, (0.0, 0.0, 0.0), 0.05, "semi_implicit_euler")


def test_a_step_close_to_the_limit_warns_and_then_diverges_with_rk4():
    # RK4 at 0.04 s passes the linear check but diverges at 1.68 s: the check warns first
    with (
        pytest.warns(tacitarm.TacitarmWarning, match="within a factor"),
        pytest.raises(tacitarm.SimulationDiverged) as info,
    ):
        simulate(
            paper_arm(),
            make_controller("high_gain_pd"),
            paper_task(),
            START_POSTURE,
            duration=10.0,
            dt=0.04,
            integrator="rk4",
        )
    assert "rk4 integrator" not in str(info.value)


def test_divergence_advice_depends_on_the_integrator():
    from tacitarm.result import SimulationDiverged

    on_rk4 = SimulationDiverged(1.0, 0, "shoulder", "x", None, integrator="rk4", dt=1e-3)
    on_euler = SimulationDiverged(
        1.0, 0, "shoulder", "x", None, integrator="semi_implicit_euler", dt=1e-3
    )
    assert "rk4" not in str(on_rk4) and "rk4 integrator" in str(on_euler)
    assert "0.0005 s" in str(on_rk4)


def test_dt_that_does_not_divide_the_duration_names_dt():
    with pytest.raises(ParameterError, match=r"dt \[s\] = 0\.0015") as info:
        simulate(
            paper_arm(),
            make_controller("pd"),
            paper_task(),
            START_POSTURE,
            duration=70.0,
            dt=0.0015,
        )
    assert "got 70.0" not in str(info.value)


def test_batch_step_check_names_the_unstable_run():
    from tacitarm import Run, simulate_batch

    arm, task = paper_arm(), paper_task()
    runs = [
        Run(arm, make_controller("tacit"), task, START_POSTURE, 2.0, dt=0.01),
        Run(arm, make_controller("high_gain_pd"), task, START_POSTURE, 2.0, dt=0.1),
    ]
    with pytest.raises(ParameterError, match=r"runs\[1\]: dt \[s\] = 0.1 is unstable"):
        simulate_batch(runs)


def _with_array(path, out, key, value):
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    arrays[key] = value
    np.savez(out, **arrays)
    return out


@pytest.mark.parametrize(
    ("key", "change", "message"),
    [
        ("q", lambda q: q[:-5], r"the field 'q' has shape \(1995, 3\); a result of 2000 rows"),
        ("q", lambda q: q[:, :2], r"the field 'q' has shape \(2000, 2\).* 3 joints"),
        ("q", lambda q: q.astype(complex), r"the field 'q' must hold real numbers, got complex"),
        ("q", lambda q: q.astype(str), r"the field 'q' must hold real numbers, got text"),
        ("q", lambda q: np.where(np.arange(len(q))[:, None] == 7, np.nan, q),
         r"the field 'q' must hold finite numbers, got nan at row 7"),
        ("t", lambda t: t.reshape(-1, 1), r"the field 't' must be one time \[s\] per row"),
        ("t", lambda t: t[:-1], r"the field 'q' has shape \(2000, 3\); a result of 1999 rows"),
        ("t", lambda t: t[::-1], r"the field 't' must be strictly increasing .*at index 0 then"),
        ("t", lambda t: np.where(np.arange(len(t)) == 9, t[8], t),
         r"the field 't' must be strictly increasing .*at index 8 then .* at index 9"),
        ("target", lambda p: p[:, :1], r"the field 'target' has shape \(2000, 1\)"),
        ("final_q", lambda q: q[:2], r"the field 'final_q' has shape \(2,\)"),
        ("tau_ff", lambda x: x.astype(bool), r"the field 'tau_ff' must hold real numbers, got bo"),
        ("state__integral_", lambda x: x.astype(complex),
         r"the field 'state__integral_' must hold real"),
    ],
)  # fmt: skip
def test_load_checks_every_array(saved, tmp_path, key, change, message):
    # an audit loaded a short, complex or string q: it must be named here, not fail later
    _, path = saved
    with np.load(path) as data:
        value = change(data[key])
    bad = _with_array(path, tmp_path / "bad.npz", key, value)
    with pytest.raises(ParameterError, match=r"bad\.npz': " + message):
        SimulationResult.load(bad)


def test_load_keeps_what_a_diverged_run_may_hold(saved, tmp_path):
    # the torques and the state after the last step of a diverged run may be inf or NaN
    res, path = saved
    tau = np.array(res.tau_fb)
    tau[-1, 0] = np.inf
    fine = _with_array(path, tmp_path / "diverged.npz", "tau_fb", tau)
    back = SimulationResult.load(fine)
    assert np.isinf(back.tau_fb[-1, 0]) and back.q.dtype == np.float64
    ints = _with_array(path, tmp_path / "ints.npz", "final_qd", np.zeros(3, dtype=np.int64))
    assert SimulationResult.load(ints).final_qd.dtype == np.float64
