"""Couplings and synergies: joints driven together by fewer actuators (mimic joints, linkages, synergies).

The hand's joint rates are qdot = S zdot with S (m x z): z actuators (or synergies) drive m joints. This is
SynGrasp's synergy matrix; a URDF mimic joint (q_mimic = multiplier q_master + offset), an MJCF joint equality
or a closed linkage (connect constraints, linearized at the configuration) all give an S. The analysis then runs
on the actuated Jacobian J_S = J S (n x z): m is replaced by z in every rank and dimension, the actuator forces
are sigma = S^T tau = J_S^T f, and torque limits bound sigma.

Synergy stiffness Kz (z,) adds S Kz^-1 S^T to the joint compliance of the compliance model.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .errors import InvalidGraspError

#: Rank decisions on a linearized constraint Jacobian (relative to its largest singular value).
CONSTRAINT_RANK_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Couplings:
    """qdot = S zdot: S (m, z) [rad/rad, m/rad, ... per actuator unit], actuator names (z,), synergy stiffness Kz (z,)
    [N·m/rad per unit of the actuator coordinate] or None (rigid synergies). ``source``: where S came from."""

    S: np.ndarray
    actuator_names: tuple[str, ...]
    stiffness: np.ndarray | None = None
    source: str = "request"

    def __post_init__(self) -> None:
        if self.S.ndim != 2 or self.S.shape[1] != len(self.actuator_names):
            raise InvalidGraspError("S must have one column per actuator", field="hand.couplings.S")

    @property
    def z(self) -> int:
        return int(self.S.shape[1])

    def synergy_compliance(self) -> np.ndarray | None:
        """S Kz^-1 S^T (m, m), or None without synergy stiffness."""
        if self.stiffness is None:
            return None
        return (self.S / self.stiffness[None, :]) @ self.S.T


def from_matrix(S, actuator_names: Sequence[str], m: int, stiffness=None, *, field: str = "hand.couplings") -> Couplings:
    """Validate a user-given synergy matrix: S (m, z) finite, z names, optional stiffness (z,) > 0."""
    S = np.asarray(S, dtype=float)
    z = len(actuator_names)
    if S.ndim != 2 or S.shape != (m, z):
        raise InvalidGraspError(f"must be an m x z matrix: {m} rows (one per joint, in joint_names order) of {z} "
                                "values (one per actuator)", field=f"{field}.S")
    if not math.isfinite(float(np.abs(S).sum())):
        raise InvalidGraspError("entries must be finite", field=f"{field}.S")
    if z and np.any(np.all(S == 0.0, axis=0)):
        bad = int(np.flatnonzero(np.all(S == 0.0, axis=0))[0])
        raise InvalidGraspError(f"actuator {actuator_names[bad]!r} moves no joint (its column of S is zero)",
                                field=f"{field}.S")
    k = None
    if stiffness is not None:
        k = np.asarray(stiffness, dtype=float)
        if k.shape != (z,):
            raise InvalidGraspError(f"must have z = {z} values (one per actuator)", field=f"{field}.stiffness")
    return Couplings(S=S, actuator_names=tuple(actuator_names), stiffness=k)


def from_mimic(joint_names: Sequence[str], mimic: Mapping[str, tuple[str, float]], *, field: str = "hand.urdf") -> Couplings | None:
    """S for mimic joints: ``mimic`` maps a joint to (master, multiplier); chains of mimics are followed.
    The actuators are the joints that mimic no other, in joint order; None when nothing is coupled."""
    if not mimic:
        return None
    index = {name: j for j, name in enumerate(joint_names)}
    for joint, (master, _) in mimic.items():
        if joint not in index or master not in index:
            missing = joint if joint not in index else master
            raise InvalidGraspError(f"mimic joint refers to {missing!r}, which is no movable joint of the model",
                                    field=field)
    free = [name for name in joint_names if name not in mimic]
    S = np.zeros((len(joint_names), len(free)))
    column = {name: c for c, name in enumerate(free)}

    def resolve(name: str, depth: int = 0) -> tuple[str, float]:
        if depth > len(joint_names):
            raise InvalidGraspError(f"mimic joints form a cycle through {name!r}", field=field)
        if name not in mimic:
            return name, 1.0
        master, multiplier = mimic[name]
        root, factor = resolve(master, depth + 1)
        return root, multiplier * factor

    for name in joint_names:
        root, factor = resolve(name)
        S[index[name], column[root]] = factor
    return Couplings(S=S, actuator_names=tuple(free), source="urdf mimic")


def from_constraints(J_eq: np.ndarray, joint_names: Sequence[str], prefer_dependent: Sequence[str] = (),
                     *, source: str = "mjcf equality") -> Couplings | None:
    """S from linearized constraints J_eq qdot = 0 (rows: constraint equations, columns: the m joints).

    S spans N(J_eq). It is written in independent joints: r = rank J_eq dependent joints are chosen greedily, those
    named in ``prefer_dependent`` (the followers of joint equalities) first, then from the last joint backwards;
    the other joints are the actuators (S has an identity block on them) and the dependent rates follow from
    J_dep qdot_dep = -J_ind qdot_ind. None when there is no effective constraint.
    """
    m = len(joint_names)
    if J_eq.size == 0:
        return None
    scale = float(np.abs(J_eq).max())
    if scale == 0.0:
        return None
    s = np.linalg.svd(J_eq, compute_uv=False)
    r = int(np.count_nonzero(s > CONSTRAINT_RANK_TOLERANCE * s[0]))
    if r == 0:
        return None
    preferred = [joint_names.index(name) for name in prefer_dependent if name in joint_names]
    order = preferred + [j for j in range(m - 1, -1, -1) if j not in preferred]
    dependent: list[int] = []
    for j in order:
        trial = dependent + [j]
        sv = np.linalg.svd(J_eq[:, trial], compute_uv=False)
        if np.count_nonzero(sv > CONSTRAINT_RANK_TOLERANCE * s[0]) == len(trial):
            dependent = trial
            if len(dependent) == r:
                break
    dependent.sort()
    independent = [j for j in range(m) if j not in dependent]
    S = np.zeros((m, len(independent)))
    S[independent, np.arange(len(independent))] = 1.0
    if dependent:
        solution, *_ = np.linalg.lstsq(J_eq[:, dependent], -J_eq[:, independent], rcond=None)
        S[dependent, :] = solution
    S[np.abs(S) < 1e-14] = 0.0
    return Couplings(S=S, actuator_names=tuple(joint_names[j] for j in independent), source=source)
