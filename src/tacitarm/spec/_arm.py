"""The arm keys of a ``[run]`` table: checked, and built into the arm they describe.

See :mod:`tacitarm.spec` for the keys; :mod:`tacitarm.spec.run` checks the
table as a whole (which keys belong to which kind of arm) and calls these.
"""

from __future__ import annotations

import dataclasses
import functools
import json
from collections.abc import Mapping
from typing import Any

from tacitarm._validation import ParameterError, _fmt
from tacitarm._validation import choice_at as _choice
from tacitarm._validation import int_at as _int
from tacitarm._validation import real_at as _real
from tacitarm._validation import table_at as _table
from tacitarm._validation import unknown_keys as _unknown
from tacitarm._validation import vector_at as _vector
from tacitarm.arm.anthropometry import de_leva_arm
from tacitarm.arm.model import ArmParams, Segment
from tacitarm.paper import paper_arm

_MISSING = object()
_MAX_JOINTS = 20
_ARMS = ("paper", "de_leva", "custom")
#: Keys of every arm: the joints' damping and armature, the load's own inertia.
_JOINT_KEYS = ("damping", "armature", "load_inertia_kg_m2")
_ARM_KEYS = {
    "paper": ("com", "mass_scale", "load_kg", *_JOINT_KEYS),
    "de_leva": ("body_mass_kg", "n_links", "com", "mass_scale", "load_kg", *_JOINT_KEYS),
    "custom": ("segments", "joint_names", "mass_scale", "load_kg", *_JOINT_KEYS),
}
#: Every arm key of a run table, in the table's order.
ARM_TABLE_KEYS = (
    "arm",
    "segments",
    "joint_names",
    "body_mass_kg",
    "n_links",
    "com",
    "mass_scale",
    "load_kg",
    *_JOINT_KEYS,
)
_SEGMENT_KEYS = ("length_m", "mass_kg", "com_m", "inertia_kg_m2", "name")


def arm_values(raw: Mapping[str, Any], where: str, arm: str) -> tuple[dict[str, Any], int]:
    """The checked arm keys of ``raw`` for an arm of kind ``arm``, and its number of joints."""
    out: dict[str, Any] = {"arm": arm}
    if arm == "custom":
        segs = raw.get("segments", _MISSING)
        if segs is _MISSING:
            raise ParameterError(
                f"{where}.segments: arm = 'custom' needs a list of segments, shoulder first, "
                "each a table {length_m, mass_kg, com_m, inertia_kg_m2}"
            )
        if not isinstance(segs, list) or not 2 <= len(segs) <= _MAX_JOINTS:
            raise ParameterError(
                f"{where}.segments: must be a list of 2 to {_MAX_JOINTS} tables, got {_fmt(segs)}"
            )
        out["segments"] = []
        for i, seg in enumerate(segs):
            w = f"{where}.segments[{i}]"
            seg = _table(w, seg)
            _unknown(w, seg, _SEGMENT_KEYS)
            one: dict[str, Any] = {}
            for key, unit, pos in (
                ("length_m", "m", True),
                ("mass_kg", "kg", False),
                ("com_m", "m", False),
                ("inertia_kg_m2", "kg m^2", False),
            ):
                if key not in seg:
                    raise ParameterError(f"{w}.{key}: missing; each segment needs {key} [{unit}]")
                one[key] = _real(f"{w}.{key}", seg[key], unit, positive=pos, nonnegative=True)
            name = seg.get("name", "")
            if not isinstance(name, str):
                raise ParameterError(f"{w}.name: must be a string, got {_fmt(name)}")
            one["name"] = name
            out["segments"].append(one)
        n = len(segs)
    elif arm == "de_leva":
        out["body_mass_kg"] = _real(
            f"{where}.body_mass_kg", raw.get("body_mass_kg", 70.0), "kg", positive=True
        )
        n = _int(f"{where}.n_links", raw.get("n_links", 3), minimum=2, maximum=_MAX_JOINTS)
        out["n_links"] = n
    else:
        n = 3
    if arm != "custom":
        out["com"] = _choice(f"{where}.com", raw.get("com", "de_leva"), ("de_leva", "mid"))
    out["mass_scale"] = _real(
        f"{where}.mass_scale",
        raw.get("mass_scale", 0.3 if arm == "paper" else 1.0),
        positive=True,
        maximum=1e6,
    )
    out["load_kg"] = _real(
        f"{where}.load_kg", raw.get("load_kg", 0.0), "kg", nonnegative=True, maximum=1e6
    )
    if "joint_names" in raw:
        names = raw["joint_names"]
        if (
            not isinstance(names, list)
            or len(names) != n
            or not all(isinstance(x, str) and x for x in names)
        ):
            raise ParameterError(
                f"{where}.joint_names: must be a list of {n} non-empty strings (one per joint, "
                f"shoulder first), got {_fmt(names)}"
            )
        out["joint_names"] = list(names)
    # the joints' own terms appear in the table only where they are not zero, so a
    # run without them has the table (and the digest) it always had
    for key, unit in (("damping", "N m s/rad"), ("armature", "kg m^2")):
        if key in raw:
            value = _joint_values(f"{where}.{key}", raw[key], n, unit)
            if any(value):
                out[key] = value
    if "load_inertia_kg_m2" in raw:
        value = _real(
            f"{where}.load_inertia_kg_m2",
            raw["load_inertia_kg_m2"],
            "kg m^2",
            nonnegative=True,
            maximum=1e6,
        )
        if value:
            out["load_inertia_kg_m2"] = value
    return out, n


def _joint_values(where: str, value: Any, n: int, unit: str) -> list[float]:
    """A number (the same on every joint) or one value per joint, each >= 0 and finite."""
    if isinstance(value, list):
        return [float(x) for x in _vector(where, value, n, unit, nonnegative=True)]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterError(
            f"{where}: must be a number or a list of {n} numbers (one per joint) [{unit}], "
            f"got {_fmt(value)}"
        )
    return [float(_real(where, value, unit, nonnegative=True, maximum=1e6))] * n


@functools.lru_cache(maxsize=4096)
def arm_cached(text: str):
    a = json.loads(text)

    if a["arm"] == "paper":
        arm = paper_arm(a["load_kg"], com=a["com"], mass_scale=a["mass_scale"])
    elif a["arm"] == "de_leva":
        arm = de_leva_arm(
            a["body_mass_kg"],
            n_links=a["n_links"],
            com=a["com"],
            mass_scale=a["mass_scale"],
            load_mass=a["load_kg"],
        )
    else:
        segs = tuple(
            Segment(s["length_m"], s["mass_kg"], s["com_m"], s["inertia_kg_m2"], s["name"])
            for s in a["segments"]
        )
        names = tuple(a.get("joint_names", ()))
        arm = ArmParams(segs, load_mass=a["load_kg"], joint_names=names).scaled(a["mass_scale"])
    if not any(k in a for k in _JOINT_KEYS):
        return arm
    # armature and the load's inertia are stated before mass_scale, like the masses
    # (ArmParams.scaled); damping acts as stated
    f = a["mass_scale"]
    return dataclasses.replace(
        arm,
        damping=tuple(a.get("damping", [0.0] * arm.n_joints)),
        armature=tuple(x * f for x in a.get("armature", [0.0] * arm.n_joints)),
        load_inertia=a.get("load_inertia_kg_m2", 0.0) * f,
    )


def arm_part(spec: Mapping[str, Any]) -> str:
    keys = ARM_TABLE_KEYS
    return json.dumps(
        {k: spec[k] for k in keys if k in spec},
        sort_keys=True,
        separators=(",", ":"),
        allow_nan=False,
    )
