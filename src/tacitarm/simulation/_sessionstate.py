"""The arrays of a :class:`tacitarm.Session` as one compiled object, passed whole to its loop.

A session's loop takes about thirty arrays and tuples of arrays. Passed one
by one, numba checks and unboxes each on every call, which cost several
times the physics of a 10 ms control interval. :class:`SessionState` holds
references to them all (never copies: the session writes its arrays in
place), so a call unboxes one object. It is built once per session by the
generated loop's ``make_state`` (compiled and cached with the loop).

The references do not own the arrays' memory (their numba meminfo is
null): the loop takes a view of each array for each lane, and numba counts
the references of every view, an atomic increment and decrement on the
parent's counter; with two threads stepping lanes the counters' cache lines
went back and forth between the cores. Measured on the project's 2-core
machine, 1024 lanes at 0 steps (the cost of a call per lane, CPU time):
about 950 ns a lane on one thread and 2000 to 2500 ns on two, against
730 to 920 ns either way without the counts. The session keeps every array
alive as long as the state object (the session's ``_kept``), and
the state object has no Python attributes, so no array can be boxed from it.
"""

from __future__ import annotations

from numba.core import cgutils, types
from numba.experimental import structref
from numba.extending import intrinsic, overload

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
    "TSC",
)


@structref.register
class SessionStateType(types.StructRef):
    """The numba type of :class:`SessionState`: its fields typed by what they hold."""

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class SessionState(structref.StructRefProxy):
    """References to a session's arrays (see the module docstring)."""


def _strip(context, builder, typ, value):
    """``value`` with every array in it (nested in tuples too) not owning its memory."""
    if isinstance(typ, types.Array):
        ary = context.make_array(typ)(context, builder, value=value)
        ary.meminfo = cgutils.get_null_value(ary.meminfo.type)
        ary.parent = cgutils.get_null_value(ary.parent.type)
        return ary._getvalue()
    if isinstance(typ, types.BaseTuple):
        out = cgutils.get_null_value(context.get_value_type(typ))
        for i, item in enumerate(typ):
            part = _strip(context, builder, item, builder.extract_value(value, i))
            out = builder.insert_value(out, part, i)
        return out
    return value


@intrinsic
def _unowned(typingctx, value):  # pragma: no cover - compiled
    """The same value, its arrays with a null meminfo (no reference counting)."""

    def codegen(context, builder, signature, args):
        return _strip(context, builder, signature.args[0], args[0])

    return value(value), codegen


def _define_constructor() -> None:
    """``SessionState(*fields)`` in compiled code: a new state holding unowned references."""
    names = ", ".join(FIELDS)
    sets = "".join(f"        st.{name} = unowned({name})\n" for name in FIELDS)
    source = (
        f"def constructor({names}):\n"
        f"    struct_type = SessionStateType(list(zip(FIELDS, [{names}])))\n\n"
        f"    def impl({names}):\n"
        f"        st = new(struct_type)\n{sets}"
        "        return st\n\n"
        "    return impl\n"
    )
    space = {
        "FIELDS": FIELDS,
        "SessionStateType": SessionStateType,
        "new": structref.new,
        "unowned": _unowned,
    }
    exec(source, space)
    overload(SessionState)(space["constructor"])


_define_constructor()
structref.define_boxing(SessionStateType, SessionState)
