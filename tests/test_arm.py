"""The arm model: singular mass matrices refused at build time, De Leva arms of n links."""

import dataclasses
import itertools

import numpy as np
import pytest

from tacitarm import ParameterError, TaskSpaceGains, cycle_metrics, simulate
from tacitarm.arm import DE_LEVA, ArmParams, Segment, de_leva_arm
from tacitarm.arm import model as arm_model
from tacitarm.arm.anthropometry import link_counts
from tacitarm.controllers import TacitLearningController
from tacitarm.model import forward_dynamics, mass_matrix
from tacitarm.paper import START_POSTURE, paper_arm, paper_gains, paper_task
from test_dynamics import kernel_accel

# --- singular mass matrices --------------------------------------------------------


def unchecked_arm(segments, load_mass=0.0):
    """Build an arm without the mass-matrix check (to look at the matrix it would have)."""
    saved = arm_model._check_mass_matrix
    arm_model._check_mass_matrix = lambda arm: None
    try:
        return ArmParams(tuple(segments), load_mass=load_mass)
    finally:
        arm_model._check_mass_matrix = saved


def postures(n, rng):
    """Straight and folded joints (where chains of point masses go singular) and random ones."""
    grid = [np.array(q) for q in itertools.product((0.0, np.pi, 0.7), repeat=n)]
    return grid + [rng.uniform(-np.pi, np.pi, n) for _ in range(5)]


def singular_somewhere(arm, rng) -> bool:
    for q in postures(arm.n_joints, rng):
        eig = np.linalg.eigvalsh(mass_matrix(arm, q))
        if eig[0] <= 1e-12 * eig[-1]:
            return True
    return False


def refused(arm) -> bool:
    try:
        arm_model._check_mass_matrix(arm)
    except ParameterError:
        return True
    return False


SEGMENT_CHOICES = [
    # (mass [kg], com as a fraction of the length, inertia [kg m^2]); com is moot at no mass
    (0.0, 0.0, 0.0),
    (0.0, 0.0, 0.01),
    (1.0, 0.0, 0.0),
    (1.0, 0.5, 0.0),
    (1.0, 1.0, 0.0),
    (1.0, 0.0, 0.01),
    (1.0, 0.5, 0.01),
    (1.0, 1.0, 0.01),
]


@pytest.mark.parametrize("n", [2, 3])
def test_exactly_the_singular_chains_are_refused(n, rng):
    """Every combination of zero/non-zero mass, inertia and com at the joints, with and
    without a load: refused if and only if M(q) is singular at some posture."""
    lengths = (0.3, 0.25, 0.1)[:n]
    counts = {"refused": 0, "accepted": 0}
    for choice in itertools.product(SEGMENT_CHOICES, repeat=n):
        segs = [
            Segment(L, m, f * L, inertia)
            for L, (m, f, inertia) in zip(lengths, choice, strict=True)
        ]
        for load in (0.0, 0.5):
            arm = unchecked_arm(segs, load)
            assert refused(arm) == singular_somewhere(arm, rng), (choice, load)
            counts["refused" if refused(arm) else "accepted"] += 1
    assert min(counts.values()) > 0


def test_singular_hand_is_refused_naming_segment_field_and_value():
    arm = paper_arm()
    hand = dataclasses.replace(arm.segments[2], com=0.0, inertia=0.0)
    with pytest.raises(ParameterError) as err:
        ArmParams((*arm.segments[:2], hand), joint_names=arm.joint_names)
    msg = str(err.value)
    assert "segments[2] ('hand')" in msg and "singular" in msg
    assert "com [m] = 0.0" in msg and "inertia [kg m^2] = 0.0" in msg
    assert "load_mass" in msg  # a load at the tip is one of the fixes
    # every way of building an arm goes through the check
    with pytest.raises(ParameterError, match=r"segments\[2\] \('hand'\)"):
        dataclasses.replace(arm.with_load(0.5), segments=(*arm.segments[:2], hand)).with_load(0.0)
    data = arm.to_dict()
    data["segments"][2].update(com=0.0, inertia=0.0)
    with pytest.raises(ParameterError, match="singular"):
        ArmParams.from_dict(data)


def test_chain_singular_only_when_straight_is_refused():
    """Upper arm with its mass at the shoulder, forearm with its mass at the wrist, both
    without inertia: M is regular when bent, singular with the elbow straight."""
    a = Segment(0.3, 1.0, 0.0, 0.0, "upper")
    b = Segment(0.25, 1.0, 0.25, 0.0, "fore")
    c = Segment(0.1, 0.5, 0.05, 1e-3, "hand")
    arm = unchecked_arm((a, b, c), load_mass=0.2)
    assert np.linalg.eigvalsh(mass_matrix(arm, [0.3, 1.0, 0.2]))[0] > 1e-6
    assert np.linalg.eigvalsh(mass_matrix(arm, [0.3, 0.0, 0.2]))[0] < 1e-15
    with pytest.raises(ParameterError, match=r"segments\[0\] \('upper'\).*lined up"):
        ArmParams((a, b, c), load_mass=0.2)


@pytest.mark.parametrize(
    ("segments", "load"),
    [
        # a hand with no inertia and its mass on the wrist, but a load at the tip
        ((Segment(0.3, 1.0, 0.15, 0.01), Segment(0.1, 0.5, 0.0, 0.0)), 0.2),
        # a point mass at the end of each rod (the textbook double pendulum)
        ((Segment(0.3, 1.0, 0.3, 0.0), Segment(0.25, 1.0, 0.25, 0.0)), 0.0),
        # a massless rod carrying a point load
        ((Segment(0.3, 1.0, 0.15, 0.01), Segment(0.2, 0.0, 0.0, 0.0)), 0.5),
        # no inertia and mass at the shoulder, but a rigid body beyond
        ((Segment(0.3, 1.0, 0.0, 0.0), Segment(0.25, 1.0, 0.1, 0.004)), 0.0),
        # a massless segment with inertia only
        ((Segment(0.3, 1.0, 0.15, 0.01), Segment(0.2, 0.0, 0.1, 0.002)), 0.0),
    ],
)
def test_accepted_edge_cases_solve_in_the_ldl_kernel(segments, load, rng):
    arm = ArmParams(segments, load_mass=load)
    n = arm.n_joints
    for q in postures(n, rng):
        qd, tau = rng.uniform(-2, 2, n), rng.uniform(-1, 1, n)
        M = mass_matrix(arm, q)
        assert np.linalg.eigvalsh(M)[0] > 1e-8
        a = kernel_accel(arm, q, qd, tau)
        assert np.all(np.isfinite(a))
        np.testing.assert_allclose(a, forward_dynamics(arm, q, qd, tau), rtol=1e-8, atol=1e-8)


def test_refused_case_really_breaks_the_ldl_kernel():
    """What the check prevents: a vanishing pivot in the kernel, accelerations not finite."""
    arm = unchecked_arm((Segment(0.3, 1.0, 0.15, 0.01), Segment(0.1, 0.5, 0.0, 0.0)))
    with np.errstate(divide="ignore", invalid="ignore"):
        a = kernel_accel(arm, np.array([0.2, 0.4]), np.zeros(2), np.array([0.0, 0.1]))
    assert not np.all(np.isfinite(a))


def test_segment_fields_are_still_checked_one_by_one():
    with pytest.raises(ParameterError, match=r"mass \[kg\] must be >= 0"):
        Segment(0.3, -1.0, 0.1, 0.01)
    with pytest.raises(ParameterError, match=r"inertia \[kg m\^2\] must be >= 0"):
        Segment(0.3, 1.0, 0.1, -0.01)


# --- De Leva arms of any number of links ----------------------------------------------------


@pytest.mark.parametrize(
    "kw",
    [
        {},
        {"sex": "female"},
        {"com": "mid", "axis": "transverse"},
        {"mass_scale": 0.3, "load_mass": 0.5},
        {"lengths": (0.3, 0.25, 0.09)},
    ],
)
def test_three_links_are_de_levas_segments_exactly(kw):
    arm = de_leva_arm(73.0, **kw)
    sex, axis = kw.get("sex", "male"), kw.get("axis", "sagittal")
    lens = kw.get("lengths") or [DE_LEVA[sex][s].mean_length for s in DE_LEVA[sex]]
    for seg, (name, r), L in zip(arm.segments, DE_LEVA[sex].items(), lens, strict=True):
        f = kw.get("mass_scale", 1.0)
        mass = r.mass_fraction * 73.0
        c = r.com_ratio * L if kw.get("com", "de_leva") == "de_leva" else 0.5 * L
        assert (seg.name, seg.length, seg.com) == (name, L, c)
        assert seg.mass == mass * f and seg.inertia == mass * (r.gyration(axis) * L) ** 2 * f
    assert arm.joint_names == ("shoulder", "elbow", "wrist")


def limb_totals(arm):
    """Mass, centre of mass and inertia about the shoulder of the arm held straight."""
    x0 = np.concatenate([[0.0], np.cumsum(arm.lengths)[:-1]])
    xc = x0 + arm.coms
    m = arm.masses.sum()
    return m, (arm.masses * xc).sum() / m, (arm.inertias + arm.masses * xc**2).sum()


@pytest.mark.parametrize("n", [2, 4, 5, 6, 9, 15])
@pytest.mark.parametrize("sex", ["male", "female"])
def test_n_links_cover_the_same_limb(n, sex):
    three = de_leva_arm(70.0, sex=sex)
    arm = de_leva_arm(70.0, n_links=n, sex=sex)
    assert arm.n_joints == n == len(arm.joint_names)
    assert np.all(arm.masses > 0) and np.all(arm.inertias > 0)
    assert np.all(arm.coms > 0) and np.all(arm.coms < arm.lengths)
    assert arm.reach == pytest.approx(three.reach, rel=1e-14)
    # the same limb: total mass, centre of mass and inertia of the straight limb
    np.testing.assert_allclose(limb_totals(arm), limb_totals(three), rtol=1e-12)
    assert arm.joint_names[0] == "shoulder" and "elbow" in arm.joint_names
    assert len(set(arm.joint_names)) == n and len({s.name for s in arm.segments}) == n


def test_link_counts():
    assert link_counts(2) == (1, 2)
    assert link_counts(3) == (1, 1, 1)
    assert link_counts(4) == (2, 1, 1)
    assert link_counts(5) == (2, 2, 1)
    assert link_counts(6) == (3, 2, 1)
    for n in range(3, 30):
        assert sum(link_counts(n)) == n


def test_two_links_join_forearm_and_hand_rigidly():
    three = de_leva_arm(73.0)
    two = de_leva_arm(73.0, n_links=2)
    fore, hand = three.segments[1:]
    m = fore.mass + hand.mass
    c = (fore.mass * fore.com + hand.mass * (fore.length + hand.com)) / m
    inertia = (
        fore.inertia
        + fore.mass * (fore.com - c) ** 2
        + hand.inertia
        + hand.mass * (fore.length + hand.com - c) ** 2
    )
    seg = two.segments[1]
    assert seg.name == "forearm_hand" and two.joint_names == ("shoulder", "elbow")
    assert two.segments[0] == three.segments[0]
    assert (seg.length, seg.mass) == pytest.approx((fore.length + hand.length, m), rel=1e-14)
    assert (seg.com, seg.inertia) == pytest.approx((c, inertia), rel=1e-12)


def test_pieces_rejoined_give_back_the_segment():
    """Four links: the upper arm's two halves, joined rigidly, are De Leva's upper arm."""
    up = de_leva_arm(80.0, sex="female").segments[0]
    a, b = de_leva_arm(80.0, n_links=4, sex="female").segments[:2]
    assert a.length == pytest.approx(b.length) and a.length + b.length == pytest.approx(up.length)
    m = a.mass + b.mass
    c = (a.mass * a.com + b.mass * (a.length + b.com)) / m
    inertia = (
        a.inertia + a.mass * (a.com - c) ** 2 + b.inertia + b.mass * (a.length + b.com - c) ** 2
    )
    assert (m, c, inertia) == pytest.approx((up.mass, up.com, up.inertia), rel=1e-12)
    # the distal half holds more mass: De Leva's centre of mass lies past mid-segment
    assert b.mass > a.mass


def test_given_lengths_for_n_links():
    arm = de_leva_arm(73.0, (0.15, 0.13, 0.14, 0.12, 0.09))  # counts (2, 2, 1)
    np.testing.assert_allclose(arm.lengths, (0.15, 0.13, 0.14, 0.12, 0.09))
    three = de_leva_arm(73.0, (0.28, 0.26, 0.09))
    np.testing.assert_allclose(limb_totals(arm), limb_totals(three), rtol=1e-12)
    two = de_leva_arm(73.0, (0.28, 0.35))
    assert two.reach == pytest.approx(0.63)
    assert two.masses.sum() == pytest.approx(three.masses.sum())


def test_bad_link_numbers_are_named():
    with pytest.raises(ParameterError, match="n_links must be >= 2, got 1"):
        de_leva_arm(73.0, n_links=1)
    with pytest.raises(ParameterError, match=r"lengths .* at least 2"):
        de_leva_arm(73.0, (0.3,))
    with pytest.raises(ParameterError, match=r"n_links must equal len\(lengths\) = 3"):
        de_leva_arm(73.0, (0.3, 0.2, 0.1), n_links=4)


@pytest.mark.slow  # a five-link arm: a loop of its own to compile
def test_n_link_de_leva_arm_runs_with_tacit_learning():
    arm = de_leva_arm(73.0, n_links=5, mass_scale=0.3)
    neutral = (0.0, 0.0, np.pi / 2, 0.0, 0.0)
    gains = TaskSpaceGains(neutral=neutral, k=20.0, A=0.0, B=0.01, C=0.15)
    res = simulate(arm, TacitLearningController(gains), paper_task(), neutral, duration=4.0)
    assert np.all(np.isfinite(res.q)) and res.q.shape[1] == 5


# --- what mass_scale does -------------------------------------------------------------------


def test_mass_scale_is_the_full_arm_under_stiffer_gains():
    """Masses, inertias and load times f move exactly as the full arm under torques / f:
    with eq. 2 that is k, A and B divided by f and the same C; energies are f times."""
    f = 0.3
    scaled, full = paper_arm(0.5), paper_arm(0.5, mass_scale=1.0)
    assert scaled == full.scaled(f)
    g = paper_gains()
    stiff = g.replace(k=g.k / f, A=np.array(g.A) / f, B=np.array(g.B) / f)
    kw = {"duration": 6.0}
    a = simulate(scaled, TacitLearningController(g), paper_task(), START_POSTURE, **kw)
    b = simulate(full, TacitLearningController(stiff), paper_task(), START_POSTURE, **kw)
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-9)
    ma, mb = cycle_metrics(a), cycle_metrics(b)
    np.testing.assert_allclose(ma.energy, f * mb.energy, rtol=1e-7)
    np.testing.assert_allclose(ma.share_ff, mb.share_ff, rtol=1e-7)


def test_de_leva_mass_scale_scales_masses_inertias_and_load_only():
    a = de_leva_arm(73.0, n_links=4, load_mass=0.5)
    b = de_leva_arm(73.0, n_links=4, load_mass=0.5, mass_scale=0.3)
    np.testing.assert_allclose(b.masses, 0.3 * a.masses, rtol=1e-15)
    np.testing.assert_allclose(b.inertias, 0.3 * a.inertias, rtol=1e-15)
    assert b.load_mass == pytest.approx(0.15)
    np.testing.assert_array_equal(b.lengths, a.lengths)
    np.testing.assert_array_equal(b.coms, a.coms)


# --- the test suite's own settings (kept here with the other tests this file's owner keeps) --


def test_default_run_leaves_out_slow_tests_and_ci_runs_both():
    import shlex
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    opts = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]
    args = shlex.split(opts["addopts"])
    assert "--strict-markers" in args
    assert args[args.index("-m") + 1] == "not slow"
    assert any(m.startswith("slow:") for m in opts["markers"])
    assert opts["filterwarnings"] == ["error::tacitarm.TacitarmWarning"]
    ci = (root / ".ci" / "run").read_text().splitlines()
    runs = [line.strip() for line in ci if line.startswith(".venv/bin/python -m pytest")]
    assert runs == [".venv/bin/python -m pytest", ".venv/bin/python -m pytest -m slow"]
