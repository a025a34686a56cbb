"""The arrays of a :class:`tacitarm.Session` as one compiled object, passed whole to its loop.

A session's loop takes about thirty arrays and tuples of arrays. Passed one
by one, numba checks and unboxes each on every call, which cost several
times the physics of a 10 ms control interval. :class:`SessionState` holds
references to them all (never copies: the session writes its arrays in
place), so a call unboxes one object. It is built once per session by the
generated loop's ``make_state`` (compiled and cached with the loop).
"""

from __future__ import annotations

from numba import types
from numba.experimental import structref

#: The fields, in the order ``make_state`` takes them (the loop's argument names).
FIELDS = (
    "dt",
    "max_speed",
    "lengths",
    "q0",
    "qd0",
    "E",
    "C",
    "CS",
    "T",
    "TS",
    "F",
    "FS",
    "rec_joint",
    "rec_task",
    "stride",
    "acc",
    "n_seg",
    "status",
    "delay_steps",
    "noise_sigma",
    "noise_counter",
    "H",
    "xs",
    "ext",
    "win",
    "obs",
)


@structref.register
class SessionStateType(types.StructRef):
    """The numba type of :class:`SessionState`: its fields typed by what they hold."""

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class SessionState(structref.StructRefProxy):
    """References to a session's arrays (see the module docstring)."""


structref.define_proxy(SessionState, SessionStateType, list(FIELDS))
