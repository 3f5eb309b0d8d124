"""Export an :class:`~mixopt.spec.arm.ArmSpec` as URDF (ROS, Pinocchio, MuJoCo).

URDF has no D-H rows, so each standard D-H transform
``A_i = Rz(q_i + theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)`` is split at the joint: joint ``i``
rotates about its frame's z axis; its origin in the parent URDF link is the fixed rest of the
previous row, ``Tz(d_{i-1}) Tx(a_{i-1}) Rx(alpha_{i-1})``, followed by ``Rz(theta_i)``. The URDF
link of joint ``i`` is therefore D-H frame ``i`` rotated back by ``Tz(d_i) Tx(a_i) Rx(alpha_i)``,
and its inertial block is written in that frame (origin ``Tz(d) Tx(a)`` applied to the COM,
``rpy = (alpha, 0, 0)``, the tensor in D-H link axes). A massless ``tool`` link on a fixed
joint marks the tool frame (tool offset and tool rotation). The arm's base placement is the
origin of the first joint in the ``base`` link, so ``base`` is the world frame.

What URDF cannot hold is said, in a comment at the top of the file and by
:func:`urdf_omissions`: the gear ratio and rotor inertia (URDF has no armature; MuJoCo takes
it as ``dof_armature``, Pinocchio as ``model.armature``) and gravity. Joint friction goes into
``<dynamics damping friction>``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np


def _rpy(R: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw (R = Rz(yaw) Ry(pitch) Rx(roll))."""
    h = math.hypot(R[0, 0], R[1, 0])  # = |cos(pitch)|; atan2 stays accurate near +-90 deg
    pitch = math.atan2(-R[2, 0], h)
    if h > 1e-12:
        roll = math.atan2(R[2, 1], R[2, 2])
        yaw = math.atan2(R[1, 0], R[0, 0])
    else:  # gimbal lock: put everything in yaw
        roll = 0.0
        yaw = math.atan2(-R[0, 1], R[1, 1])
    return roll, pitch, yaw


def _rest_of_row(link: Any) -> np.ndarray:  # a Link; see arm_to_urdf for why not named
    """Tz(d) Tx(a) Rx(alpha) as a 4x4 matrix."""
    ca, sa = math.cos(link.alpha_rad), math.sin(link.alpha_rad)
    return np.array([[1, 0, 0, link.a_m], [0, ca, -sa, 0], [0, sa, ca, link.d_m], [0, 0, 0, 1.0]])


def _rz(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _origin(T: np.ndarray) -> str:
    xyz = " ".join(f"{v:.17g}" for v in T[:3, 3])
    rpy = " ".join(f"{v:.17g}" for v in _rpy(T[:3, :3]))
    return f'<origin xyz="{xyz}" rpy="{rpy}"/>'


# ``arm`` is an ArmSpec, left as Any: arm.py imports this module, and naming the class here would close a
# circle (tests/test_architecture.py counts type-only imports too)
def urdf_omissions(arm: Any) -> list[str]:
    """What the URDF of ``arm`` does not carry (empty when nothing is lost but gravity)."""
    out = ["gravity (URDF has none; set it in the engine)"]
    arm_kg_m2 = [l.drive.armature_kg_m2 for l in arm.links]
    if any(arm_kg_m2):
        out.append("drive armature J_m G^2 per joint (kg m^2), set it in the engine: "
                   + ", ".join(f"{l.name}={a:.17g}" for l, a in zip(arm.links, arm_kg_m2)))
    return out


# ``arm``: an ArmSpec, Any for the reason given above urdf_omissions
def arm_to_urdf(arm: Any, path: str | Path | None = None, *, continuous: bool = False) -> str:
    """Write the URDF of ``arm`` to ``path`` (if given) and return it as a string.

    ``continuous=True`` writes joints without limits (useful for engines that would add
    limit constraint forces).
    """
    name = "".join(c if c.isalnum() or c in "_-" else "_" for c in arm.name) or "arm"
    dropped = "; ".join(urdf_omissions(arm)).replace("--", "- -")
    out = ['<?xml version="1.0"?>', f"<!-- not in this URDF: {dropped} -->", f"<robot name={quoteattr(name)}>",
           '  <link name="base"/>']
    parent, prev_rest = '"base"', arm.base_transform
    for i, link in enumerate(arm.links):
        lname = quoteattr(f"link{i + 1}_{link.name}")
        origin = prev_rest @ _rz(link.theta_offset_rad)
        jtype = "continuous" if continuous else "revolute"
        limit = "" if continuous else (
            f'\n    <limit lower="{link.q_min_rad:.17g}" upper="{link.q_max_rad:.17g}" effort="1e9" velocity="1e9"/>')
        dr = link.drive
        dynamics = "" if dr.viscous_friction_nm_s_per_rad == 0 and dr.coulomb_friction_nm == 0 else (
            f'\n    <dynamics damping="{dr.viscous_friction_nm_s_per_rad:.17g}" friction="{dr.coulomb_friction_nm:.17g}"/>')
        out.append(f'  <joint name={quoteattr(f"joint{i + 1}_{link.name}")} type="{jtype}">\n    <parent link={parent}/>'
                   f'\n    <child link={lname}/>\n    {_origin(origin)}\n    <axis xyz="0 0 1"/>{limit}{dynamics}\n  </joint>')
        rest = _rest_of_row(link)
        com = rest[:3, :3] @ np.array(link.inertial.com_m) + rest[:3, 3]
        T_in = np.eye(4)
        T_in[:3, :3], T_in[:3, 3] = rest[:3, :3], com
        I = np.array(link.inertial.inertia_kg_m2)
        inertia = (f'<inertia ixx="{I[0, 0]:.17g}" ixy="{I[0, 1]:.17g}" ixz="{I[0, 2]:.17g}" '
                   f'iyy="{I[1, 1]:.17g}" iyz="{I[1, 2]:.17g}" izz="{I[2, 2]:.17g}"/>')
        out.append(f'  <link name={lname}>\n    <inertial>\n      {_origin(T_in)}\n'
                   f'      <mass value="{link.inertial.mass_kg:.17g}"/>\n      {inertia}\n    </inertial>\n  </link>')
        parent, prev_rest = lname, rest
    tool = prev_rest.copy()
    tool[:3, 3] = prev_rest[:3, :3] @ np.array(arm.tool_offset_m) + prev_rest[:3, 3]
    tool[:3, :3] = prev_rest[:3, :3] @ np.array(arm.tool_rotation)
    out.append(f'  <joint name="tool_joint" type="fixed">\n    <parent link={parent}/>\n    <child link="tool"/>'
               f'\n    {_origin(tool)}\n  </joint>\n  <link name="tool"/>')
    out.append("</robot>\n")
    text = "\n".join(out)
    if path is not None:
        Path(path).write_text(text)
    return text
