"""The whole-arm reference of a run, computed once: cached in a file under the hash of its inputs.

The launcher builds the reference (piperack.core.arm_reference.plan_posture, several CPU-seconds) before
any node starts, to refuse an infeasible case at once (piperack.launch.feasibility); the arm controller
needs the same reference at its first step.  Both call :func:`arm_reference` with the run's cache file
(``RUN_DIR/world/arm_reference.npz``): the key is a SHA-256 of every input of plan_posture (the URDF
text, the rover and rack, the decoded plan's samples, theta_0, q0, the IK and avoidance parameters), so
the controller takes the file only when its own inputs are those the launcher used, and otherwise
computes the reference itself.  The file holds every array and number of the
:class:`~piperack.core.arm_reference.ArmReference` as float64: a loaded reference is bit-identical to a
computed one (docs/SYSTEM.md).

Runs that share a directory named by ``PIPERACK_REFERENCE_CACHE`` (the test suite's sessions, repeated
runs of one scenario) also keep each reference there as ``<key>.npz``: a later run with the same inputs
takes it from there instead of computing it again (and copies it into its own cache file).
"""
from __future__ import annotations

import dataclasses
import hashlib
import os
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pinocchio as pin

from piperack.core.arm_params import ArmReferenceParams
from piperack.core.arm_reference import ArmReference, plan_posture
from piperack.core.avoidance import AvoidanceParams
from piperack.core.model import RobotModel
from piperack.core.params import RackParams, RoverParams
from piperack.core.trajectory import TrajectorySample

KEY_FIELD = 'key'
SHARED_CACHE_ENV = 'PIPERACK_REFERENCE_CACHE'   # a directory shared by runs (unset or empty: none)
_POSE_FIELDS = frozenset({'rover_pose'})


class SampledPlan(Protocol):
    """A decoded plan (piperack.nodes.conversions.DecodedTrajectory): samples at times ``t`` [s]."""

    frame: str
    t: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    twist: np.ndarray
    acceleration: np.ndarray

    @property
    def duration(self) -> float:
        """Time of the last sample [s]."""

    def sample(self, t: float) -> TrajectorySample:
        """The E-E sample at time ``t`` [s]."""


def reference_key(robot_urdf: str, rover: RoverParams, rack: RackParams, plan: SampledPlan,
                  initial_theta: float, q0: np.ndarray, params: ArmReferenceParams,
                  avoidance: AvoidanceParams) -> str:
    """SHA-256 (hex) of every input of plan_posture; the parameters by their repr (exact for floats)."""
    digest = hashlib.sha256()
    for text in (robot_urdf, repr(rover), repr(rack), plan.frame, repr(float(initial_theta)), repr(params),
                 repr(avoidance)):
        digest.update(text.encode())
        digest.update(b'\0')
    for array in (plan.t, plan.position, plan.rotation, plan.twist, plan.acceleration, q0):
        digest.update(np.ascontiguousarray(array, dtype=np.float64).tobytes())
    return digest.hexdigest()


def save_reference(path: Path, key: str, reference: ArmReference) -> None:
    """Write ``reference`` under ``key`` to ``path`` (a .npz; replaced atomically)."""
    arrays: dict[str, Any] = {KEY_FIELD: np.array(key)}
    for f in dataclasses.fields(ArmReference):
        value = getattr(reference, f.name)
        arrays[f.name] = value.homogeneous if f.name in _POSE_FIELDS else np.asarray(value, dtype=np.float64)
    partial = path.with_name(f'{path.name}.{os.getpid()}.partial.npz')
    np.savez(partial, **arrays)
    partial.replace(path)


def load_reference(path: Path, key: str) -> ArmReference | None:
    """The reference cached in ``path`` under ``key``; None when there is no file or another key."""
    if not path.is_file():
        return None
    with np.load(path) as data:
        if str(data[KEY_FIELD]) != key:
            return None
        values: dict[str, Any] = {}
        for f in dataclasses.fields(ArmReference):
            array = data[f.name]
            values[f.name] = pin.SE3(array) if f.name in _POSE_FIELDS else (
                float(array) if array.ndim == 0 else array)
    return ArmReference(**values)


def arm_reference(cache: Path | None, model: RobotModel, rover: RoverParams, rack: RackParams,
                  plan: SampledPlan, initial_theta: float, q0: np.ndarray, params: ArmReferenceParams,
                  avoidance: AvoidanceParams) -> tuple[ArmReference, bool]:
    """plan_posture's reference of the plan from q0 [rad] and theta_0 [rad], and whether it came from
    ``cache`` (None: no cache) or the shared directory (``PIPERACK_REFERENCE_CACHE``); a computed one is
    written to both.  Raises ArmReferenceError when the plan cannot be followed."""
    key = reference_key(model.urdf_path.read_text(), rover, rack, plan, initial_theta, q0, params, avoidance)
    cached = load_reference(cache, key) if cache is not None else None
    if cached is not None:
        return cached, True
    shared = shared_cache_file(key)
    cached = load_reference(shared, key) if shared is not None else None
    if cached is not None:
        if cache is not None:
            save_reference(cache, key, cached)
        return cached, True
    reference = plan_posture(model, rover, rack, plan, initial_theta, q0, params, avoidance)
    for path in (cache, shared):
        if path is not None:
            save_reference(path, key, reference)
    return reference, False


def shared_cache_file(key: str) -> Path | None:
    """The file of ``key`` in the directory ``PIPERACK_REFERENCE_CACHE`` names (None when unset)."""
    directory = os.environ.get(SHARED_CACHE_ENV, '')
    if not directory:
        return None
    Path(directory).mkdir(parents=True, exist_ok=True)
    return Path(directory) / f'{key}.npz'
