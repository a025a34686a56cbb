"""Generate a MuJoCo model (MJCF XML) from any tacitarm arm.

The chain lies in the x-y plane with hinge axes along +z and gravity along
-y. Every body frame sits at its proximal joint; at zero angle a segment
points along -y, so that a positive hinge angle turns it counterclockwise:
the conventions of :mod:`tacitarm.arm.model`. Each segment's inertial is
given explicitly (mass, centre of mass at ``(0, -com, 0)``, in-plane inertia
about z); geoms are visual only (no contacts, no mass).

The endpoint load is merged into the last segment's inertial (combined mass,
centre of mass, and inertia by the parallel-axis theorem), which is exact for
a rigid point load. Joints have no damping, friction or armature, and torque
motors without limits drive each hinge, so that the model is the same plant
as tacitarm's native engine.
"""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

from tacitarm import _validation as v
from tacitarm.arm.model import ArmParams

__all__ = ["INTEGRATORS", "mujoco_xml"]

#: tacitarm integrator name -> MuJoCo's. MuJoCo's "Euler" is semi-implicit
#: (velocity first, then position with the new velocity), like ours.
INTEGRATORS = {"semi_implicit_euler": "Euler", "rk4": "RK4"}


def _g(x: float) -> str:
    return repr(float(x))


def _merged_last(arm: ArmParams) -> tuple[float, float, float]:
    last = arm.segments[-1]
    if arm.load_mass == 0.0:
        return last.mass, last.com, last.inertia + arm.load_inertia
    m = last.mass + arm.load_mass
    com = (last.mass * last.com + arm.load_mass * last.length) / m
    inertia = (
        last.inertia
        + last.mass * (last.com - com) ** 2
        + arm.load_mass * (last.length - com) ** 2
        + arm.load_inertia
    )
    return m, com, inertia


def mujoco_xml(arm: ArmParams, dt: float = 1e-3, integrator: str = "semi_implicit_euler") -> str:
    """Return the MJCF XML of ``arm``.

    Parameters
    ----------
    arm : ArmParams
        Any n-link arm.
    dt : float
        Time step [s].
    integrator : {"semi_implicit_euler", "rk4"}
        Mapped to MuJoCo's ``Euler`` and ``RK4``.

    Raises
    ------
    ParameterError
        Where MuJoCo cannot represent the arm: a segment with zero inertia
        (MuJoCo requires positive inertia of moving bodies).
    """
    if not isinstance(arm, ArmParams):
        raise v.ParameterError(f"arm must be an ArmParams, got {type(arm).__name__}")
    dt = v.real("dt [s]", dt, positive=True)
    integ = INTEGRATORS[v.choice("integrator", integrator, tuple(INTEGRATORS))]
    n = arm.n_joints
    lines = [
        '<mujoco model="tacitarm">',
        '  <compiler angle="radian" inertiafromgeom="false"/>',
        f'  <option timestep="{_g(dt)}" integrator="{integ}" gravity="0 {_g(-arm.gravity)} 0">',
        '    <flag contact="disable" frictionloss="disable" limit="disable"/>',
        "  </option>",
        '  <default><joint type="hinge" axis="0 0 1" damping="0" armature="0"/>',
        '    <geom type="capsule" contype="0" conaffinity="0" size="0.01"/></default>',
        '  <visual><global offwidth="1280" offheight="960"/></visual>',
        "  <worldbody>",
        '    <light pos="0 0 2" dir="0 0 -1"/>',
        f'    <camera name="side" pos="0 {_g(-0.55 * arm.reach)} {_g(2.2 * arm.reach)}" '
        'xyaxes="1 0 0 0 1 0"/>',
    ]
    indent = "    "
    for i, seg in enumerate(arm.segments):
        mass, com, inertia = _merged_last(arm) if i == n - 1 else (seg.mass, seg.com, seg.inertia)
        if inertia <= 0.0:
            raise v.ParameterError(
                f"segment {i} ({seg.name or arm.joint_names[i]}) inertia [kg m^2] must be > 0 "
                f"for MuJoCo, which requires positive inertia of moving bodies; got {inertia!r}"
            )
        pos = "0 0 0" if i == 0 else f"0 {_g(-arm.segments[i - 1].length)} 0"
        name = quoteattr(arm.joint_names[i])
        lines += [
            f'{indent}<body name={quoteattr("seg" + str(i))} pos="{pos}">',
            f'{indent}  <joint name={name} damping="{_g(arm.damping[i])}" '
            f'armature="{_g(arm.armature[i])}"/>',
            f'{indent}  <inertial pos="0 {_g(-com)} 0" mass="{_g(mass)}" '
            f'diaginertia="{_g(inertia)} {_g(inertia)} {_g(inertia)}"/>',
            f'{indent}  <geom fromto="0 0 0 0 {_g(-seg.length)} 0"/>',
        ]
        indent += "  "
    lines.append(f'{indent}<site name="endpoint" pos="0 {_g(-arm.segments[-1].length)} 0"/>')
    for _ in range(n):
        indent = indent[:-2]
        lines.append(f"{indent}</body>")
    lines.append("  </worldbody>")
    lines.append("  <actuator>")
    for name in arm.joint_names:
        lines.append(f'    <motor joint={quoteattr(name)} gear="1" ctrllimited="false"/>')
    lines += ["  </actuator>", "</mujoco>", ""]
    return "\n".join(lines)
