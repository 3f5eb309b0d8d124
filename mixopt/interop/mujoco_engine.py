"""Load an :class:`~mixopt.spec.arm.ArmSpec` into MuJoCo through its URDF export.

MuJoCo is an independent multibody engine (Todorov et al., 2012): loading *our* URDF into
*its* compiler and comparing its ``mj_inverse`` / ``mj_fullM`` / ``qfrc_bias`` with our
CasADi model checks both the derivation and the export. To make the models the same, the
compiler keeps every body (``fusestatic="false"``), does not touch the inertias
(``balanceinertia="false"``, and no geoms, so none are inferred from geometry), joint
armature and damping stay zero, and constraints and contacts are disabled so that joint
limits add no forces.
"""

from __future__ import annotations

import numpy as np

MUJOCO_BLOCK = ('<mujoco><compiler discardvisual="true" fusestatic="false" balanceinertia="false"/>'
                '</mujoco>')


def mujoco_model(arm, *, armature=None, damping=None, frictionloss=None):
    """``(model, data)`` of ``arm`` in MuJoCo, ideal by default.

    ``armature``, ``damping`` and ``frictionloss`` (per joint, SI units) add the effects our
    design model leaves out, for the higher-fidelity validation runs. MuJoCo's dry friction is
    a constraint, so ``frictionloss`` switches constraints back on (joint limits stay off).
    """
    import mujoco

    urdf = arm.to_urdf()
    head, rest = urdf.split("<link ", 1)
    m = mujoco.MjModel.from_xml_string(f"{head}{MUJOCO_BLOCK}\n  <link {rest}")
    m.opt.gravity[:] = arm.gravity_m_per_s2
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT) | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    for name, value in (("dof_armature", armature), ("dof_damping", damping), ("dof_frictionloss", frictionloss)):
        getattr(m, name)[:] = 0.0 if value is None else np.broadcast_to(value, (m.nv,))
    if frictionloss is not None:  # dry friction is a constraint in MuJoCo: enable them, without joint limits
        m.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
        m.jnt_limited[:] = 0
    return m, mujoco.MjData(m)


def inverse_dynamics_loop(model, data, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    """MuJoCo's ``mj_inverse`` called from a Python loop over the columns of ``(n, N)`` inputs."""
    import mujoco

    out = np.empty_like(q)
    for k in range(q.shape[1]):
        data.qpos[:] = q[:, k]
        data.qvel[:] = qd[:, k]
        data.qacc[:] = qdd[:, k]
        mujoco.mj_inverse(model, data)
        out[:, k] = data.qfrc_inverse
    return out
