"""The settle check: load an exported MJCF in MuJoCo, simulate, measure how far objects moved.

A ground-truth scene must stay put: every free body moves less than MAX_TRANSLATION_MM and
turns less than MAX_ROTATION_DEG over DURATION_S (the issue's tolerances).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lvs6d.optional import optional_import

DURATION_S = 2.0
MAX_TRANSLATION_MM = 5.0   # mm, per object, body origin (the model frame origin)
MAX_ROTATION_DEG = 2.0     # degrees, per object, angle of R_start^T R_end


@dataclass(frozen=True)
class BodyMotion:
    """Motion of one free body: translation_mm (mm, world), rotation_deg (degrees)."""

    name: str
    translation_mm: float
    rotation_deg: float


@dataclass(frozen=True)
class SettleReport:
    """Per-body motions and the verdict against the tolerances."""

    bodies: tuple[BodyMotion, ...]
    duration_s: float
    max_translation_mm: float
    max_rotation_deg: float

    @property
    def ok(self) -> bool:
        return all(b.translation_mm < self.max_translation_mm and b.rotation_deg < self.max_rotation_deg
                   for b in self.bodies)


def _import_mujoco():
    return optional_import("mujoco", purpose="the settle check", package="MuJoCo", extra="sim", pip="mujoco")


def load_model(xml_path: str | Path):
    """A mujoco.MjModel from an MJCF file (mesh paths relative to its folder)."""
    mujoco = _import_mujoco()
    return mujoco.MjModel.from_xml_path(str(xml_path))


def _free_bodies(mujoco, model) -> list[tuple[str, int]]:
    """(name, qpos address) of every body with a free joint."""
    out = []
    for j in range(model.njnt):
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            out.append((mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, model.jnt_bodyid[j]),
                        int(model.jnt_qposadr[j])))
    return out


def _angle_deg(q0: np.ndarray, q1: np.ndarray) -> float:
    """Angle (degrees) between two unit quaternions (w, x, y, z)."""
    d = abs(float(np.dot(q0 / np.linalg.norm(q0), q1 / np.linalg.norm(q1))))
    return float(np.rad2deg(2.0 * np.arccos(min(1.0, d))))


def settle(xml_path: str | Path, duration_s: float = DURATION_S, max_translation_mm: float = MAX_TRANSLATION_MM,
           max_rotation_deg: float = MAX_ROTATION_DEG) -> SettleReport:
    """Simulate ``duration_s`` seconds from rest and report each free body's motion."""
    mujoco = _import_mujoco()
    model = load_model(xml_path)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    bodies = _free_bodies(mujoco, model)
    q0 = {n: data.qpos[a:a + 7].copy() for n, a in bodies}   # (7,) pos metres, quat wxyz
    for _ in range(int(round(duration_s / model.opt.timestep))):
        mujoco.mj_step(model, data)
    motions = []
    for n, a in bodies:
        q1 = data.qpos[a:a + 7]
        motions.append(BodyMotion(name=n, translation_mm=float(np.linalg.norm(q1[:3] - q0[n][:3]) * 1000.0),
                                  rotation_deg=_angle_deg(q0[n][3:], q1[3:])))
    return SettleReport(bodies=tuple(motions), duration_s=duration_s, max_translation_mm=max_translation_mm,
                        max_rotation_deg=max_rotation_deg)
