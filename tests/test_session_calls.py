"""The quick paths of :meth:`tacitarm.Session.advance`: live views and the torque's checks."""

from __future__ import annotations

import gc

import numpy as np
import pytest

from tacitarm import ParameterError, RunSpec, Session

pytestmark = pytest.mark.filterwarnings("ignore::tacitarm.TacitarmWarning")


def spec(**kw) -> RunSpec:
    kw.setdefault("controller", "external")
    kw.setdefault("duration_s", 2.0)
    return RunSpec.from_dict(kw)


def test_copy_false_gives_read_only_views_that_the_next_call_overwrites():
    a, b = Session(spec()), Session(spec())
    torque = np.array([0.2, -0.1, 0.05])
    live = a.advance(10, torque, copy=False)
    kept = b.advance(10, torque)
    for key in ("status", "observation", "window"):
        assert np.array_equal(getattr(live, key), getattr(kept, key)), key
        assert not getattr(live, key).flags.writeable
    assert np.array_equal(live.t, kept.t) and np.array_equal(live.ok, kept.ok)
    first = kept.observation.copy()
    again = a.advance(10, torque, copy=False)
    assert again.observation is live.observation  # the same live arrays, overwritten
    assert not np.array_equal(live.observation, first)
    assert np.array_equal(b.advance(10, torque).observation, live.observation)
    assert np.array_equal(kept.observation, first)  # a copy stays as it was


def test_a_step_without_torque_after_one_with_applies_none():
    a, b = Session(spec()), Session(spec())
    torque = np.array([0.3, -0.2, 0.1])
    a.advance(20, torque)
    b.advance(20, torque)
    a.advance(30)
    b.advance(30, np.zeros(3))
    assert np.array_equal(a.observation(), b.observation())
    assert a.advance(5).window[0, 5] == 0.0  # no external work


@pytest.mark.parametrize("lanes", [1, 3, 8])
def test_torques_of_every_accepted_form_give_the_same_bits(lanes):
    """(n,) for all lanes, (N, n), lists, float32, a strided view: one torque, one result."""
    rows = np.tile([0.25, -0.125, 0.0625], (lanes, 1))
    forms = [
        rows[0],
        rows,
        rows.tolist(),
        rows.astype(np.float32),
        np.asfortranarray(rows),
        np.repeat(rows, 2, axis=0)[::2],
    ]
    obs = []
    for form in forms:
        session = Session([spec() for _ in range(lanes)])
        obs.append(session.advance(10, form).observation)
    for o in obs[1:]:
        assert np.array_equal(o, obs[0])


@pytest.mark.parametrize("lanes", [1, 8])
def test_a_torque_that_is_not_finite_is_refused_and_nothing_is_applied(lanes):
    session = Session([spec() for _ in range(lanes)])
    before = session.state()
    for bad in (np.nan, np.inf, -np.inf):
        torque = np.zeros((lanes, 3))
        torque[-1, 1] = bad
        with pytest.raises(ParameterError, match=r"torque .* must be finite"):
            session.advance(10, torque)
    after = session.state()
    assert all(np.array_equal(before[k], after[k]) for k in before)
    # the refused torque is not held over to a call without one
    other = Session([spec() for _ in range(lanes)])
    assert np.array_equal(session.advance(10).observation, other.advance(10).observation)


def test_huge_finite_torques_are_finite():
    """Elements whose sum overflows are finite all the same (the quick check's fallback)."""
    session = Session(spec())
    step = session.advance(1, [1e308, 1e308, -1e308])
    assert step.window[0, 0] == 1.0


def test_a_reset_that_does_not_observe_is_observed_by_the_next_advance():
    def three() -> Session:
        return Session([spec(controller="tacit", delay_s=0.02, motor_noise=0.01) for _ in "abc"])

    a, b = three(), three()
    a.advance(250)
    b.advance(250)
    assert b.reset([1], seed=5, observe=False) is None
    first = a.reset([1], seed=5)
    for session in (a, b):
        step = session.advance(40, lanes=[0, 2])
    assert np.array_equal(a.observation(), b.observation())
    assert np.array_equal(step.observation[1], first[1])  # the reset lane, as reset() gave it
    assert a.steps.tolist() == b.steps.tolist() == [290, 0, 290]


def test_the_compiled_state_refers_to_the_sessions_own_arrays():
    """The state object owns no memory: it writes the arrays the session keeps, nothing else."""

    def built() -> Session:
        return Session([spec(controller="tacit") for _ in range(3)])

    a, b = built(), built()
    gc.collect()
    a.advance(123)
    b.advance(123)
    assert np.array_equal(a.state()["q"], b.state()["q"])
    assert not hasattr(a._S, "q0")  # no Python attributes: no array can be boxed from it
    del b
    gc.collect()
    assert a.advance(7).status[:, 1].tolist() == [130] * 3
