"""Joint-chain grasps of one structure assembled together: the frames, twists, W (6, n) and J (n, m) of a stack of
grasps in a few passes over (B, ...) arrays, where one grasp at a time pays some thirty small calls.

Grasps share a structure when they agree in everything but their numbers: contact names, models and parameters,
which finger and link each contact touches, the fingers' joint counts and which joints are prismatic (a dataset's
grasps of one hand). Each stacked grasp is the grasp :meth:`Grasp.from_arrays` builds for it alone, to the last bit:
the frames, axes, twists and W come from the compiled loops a grasp alone takes (solver._grasp_kernels), J from the
same products (elementwise, and one matmul per grasp inside numpy's stacked matmul), and the lengths the same
reductions per row (tests/solver/test_stacks.py compares every array). A stack with anything wrong in it (a zero
normal, an overflow) is built again grasp by grasp, so each grasp gets its own error, naming its own field (the
grouping, the checks and that fallback are grasp_spec.build_grasps').

    template = ChainGeometry(origin=..., names=..., ...)   # one grasp as Grasp.from_arrays takes it, validated
    grasps = assemble_stack(template, ChainArrays(...))   # B grasps of its structure: a Grasp, or None (built alone)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from . import _grasp_kernels
from .contacts import ContactModel, contact_frames
from .grasp import Grasp, _sums_finite, _unit_axes
from .structure import chain_moves, contact_structure

#: Below this, a sum of W's or J's entries cannot overflow in any order (the overflow threshold is ~1.8e308).
SURELY_FINITE_SUM = 1e300
#: The stacked RMS distance differs from the single grasp's in its last bits only; this margin makes it a bound.
FALLBACK_ESTIMATE_RTOL = 1e-9

#: Grasps assembled in one stack at most (a chunk's grasps of one structure are cut into stacks of this size).
ASSEMBLY_STACK_SIZE = 256


@dataclass(frozen=True)
class ChainGeometry:
    """One joint-chain grasp as arrays, validated: the keyword arguments of :meth:`Grasp.from_arrays`.

    positions, normals, directions: (k, 3) world frame [m, -, -]; has_direction (k,) bool; parameters (mu, torsion
    [m], length [m], half_extents [m]) per contact; contact_finger: finger index or -1 (palm); contact_link: joints
    1..link of its finger move it; joint_axes (m, 3) any non-zero length, joint_points (m, 3) [m]; prismatic (m,)."""

    origin: np.ndarray
    names: Sequence[str]
    models: Sequence[ContactModel]
    positions: np.ndarray
    normals: np.ndarray
    directions: np.ndarray
    has_direction: np.ndarray
    parameters: Sequence[tuple]
    contact_finger: Sequence[int]
    contact_link: Sequence[int]
    joint_axes: np.ndarray
    joint_points: np.ndarray
    prismatic: np.ndarray
    joint_names: Sequence[str]
    finger_sizes: Sequence[int]

    def grasp(self) -> Grasp:
        """The grasp built alone (Grasp.from_arrays)."""
        return Grasp.from_arrays(**{name: getattr(self, name) for name in self.__dataclass_fields__})


class ChainArrays(NamedTuple):
    """The numbers of B joint-chain grasps of one structure (k contacts, m joints), world frame: origins (B, 3) [m],
    positions, normals and directions (B, k, 3) [m, -, -] (directions where the structure gives them), joint_axes
    (B, m, 3) any non-zero length, joint_points (B, m, 3) [m]."""

    origins: np.ndarray
    positions: np.ndarray
    normals: np.ndarray
    directions: np.ndarray
    joint_axes: np.ndarray
    joint_points: np.ndarray

    def fits(self, template: ChainGeometry) -> bool:
        """Every array of the shape the template's structure gives."""
        B, k, m = len(self.origins), len(template.names), len(template.joint_names)
        return (self.origins.shape == (B, 3) and self.positions.shape == self.normals.shape == self.directions.shape
                == (B, k, 3) and self.joint_axes.shape == self.joint_points.shape == (B, m, 3))


def assemble_stack(template: ChainGeometry, arrays: ChainArrays) -> list[Grasp | None]:
    """Grasp.from_arrays of B grasps of the template's structure (its names, models, parameters, fingers, links and
    joints; ``arrays`` their numbers) at once; None where a grasp's W or J does not sum to a finite number (it is
    built alone, and raises its own error). Raises on a bad frame or axis anywhere in the stack, or on arrays of
    another shape (then every grasp is built alone)."""
    if not arrays.fits(template):
        raise ValueError("arrays of another shape than the template's structure")
    return _stacked(template, arrays)


def _stacked(first: ChainGeometry, arrays: ChainArrays) -> list[Grasp | None]:
    B, k, m = len(arrays.origins), len(first.names), len(first.joint_names)
    Grasp._check_chain_links(first.contact_finger, first.contact_link, first.finger_sizes)
    has_direction = np.tile(np.asarray(first.has_direction, dtype=bool), B)  # which contacts give one: structural
    frames = contact_frames(arrays.normals.reshape(B * k, 3), arrays.directions.reshape(B * k, 3),
                            has_direction).reshape(B, k, 3, 3)
    units, bad = _unit_axes(arrays.joint_axes.reshape(B * m, 3))
    if bad is not None:
        raise ValueError("a zero or non-finite joint axis")  # built alone: it names the joint
    axes = units.reshape(B, m, 3)
    points = np.ascontiguousarray(arrays.joint_points, dtype=float)
    origins = np.ascontiguousarray(arrays.origins, dtype=float)
    positions = np.ascontiguousarray(arrays.positions, dtype=float)
    prismatic = np.asarray(first.prismatic, dtype=bool)
    twists = np.empty((B, 6, m))  # [a x (o - q); a] revolute, [a; 0] prismatic
    _grasp_kernels.joint_twists_stack(axes, points, prismatic.view(np.uint8), origins, twists)

    parameters = tuple(first.parameters)
    structure = contact_structure(tuple((name, model, *p) for name, model, p in zip(first.names, first.models,
                                                                                    parameters)))
    contact = structure.component_contact
    W = np.empty((B, 6, structure.n))  # [d; (p - o) x d] for a force, [0; e] for a moment
    _grasp_kernels.grasp_matrix_stack(origins, positions, frames, contact, structure.component_axis,
                                      structure.moment_mask.view(np.uint8), W)
    moves = chain_moves(tuple(first.finger_sizes), tuple(int(f) for f in first.contact_finger),
                        tuple(int(c) for c in first.contact_link))
    J = np.matmul(W.transpose(0, 2, 1), twists) * moves[contact]
    for array in (W, J, frames):
        array.flags.writeable = False

    block = W[:, 3:, structure.force_columns]  # characteristic_length, per row of the stack
    squares = np.add.reduce(block * block, axis=1)  # (B, F): three terms each, summed in order either way
    # _sums_finite's verdict without its sums where no order of summation can overflow: every entry finite and
    # their count times the largest below the overflow threshold (the others are summed as alone)
    with np.errstate(over="ignore", invalid="ignore"):  # overflowing grasps take the single checks below
        # J's entries bounded by its factors' (each a sum of six products, 1% for rounding) instead of a pass over J
        W_peaks = np.abs(W.reshape(B, -1)).max(axis=1) if W[0].size else np.zeros(B)
        J_peaks = 6.06 * W_peaks * (np.abs(twists.reshape(B, -1)).max(axis=1) if m else 0.0)
        peaks = np.maximum(W_peaks * W[0].size, J_peaks * max(J[0].size, 1))
        surely_finite = (peaks < SURELY_FINITE_SUM).tolist()
        # the RMS distance to the origin, the length's fallback when W's lever arms vanish: a stacked estimate
        # decides whether it is needed, and a grasp that needs it computes it as alone
        offsets = positions - origins[:, None, :]
        distance_bounds = (np.sqrt(np.einsum("bij,bij->b", offsets, offsets) / k)
                           * (1.0 + FALLBACK_ESTIMATE_RTOL)).tolist()
    fingers = tuple(None if f < 0 else int(f) for f in first.contact_finger)
    links = tuple(int(c) for c in first.contact_link)
    out: list[Grasp | None] = []
    joint_names = tuple(first.joint_names)
    for b in range(B):
        if not surely_finite[b] and not _sums_finite(W[b], J[b]):
            out.append(None)
            continue
        rms = math.sqrt(float(np.add.reduce(squares[b], axis=None)) / squares.shape[-1]) if squares.shape[-1] else 0.0
        # (each row's sum on its own: numpy sums a row of a stack in another order than the row alone)
        if rms > 1e-12 * max(distance_bounds[b], 1.0, 1e-300):
            length = rms  # above the threshold whatever the exact fallback (at most the bound, or 1.0)
        else:
            rms_distance = math.sqrt(float(np.einsum("ij,ij->", offsets[b], offsets[b])) / k)
            fallback = rms_distance if rms_distance > 0.0 else 1.0
            length = rms if rms > 1e-12 * max(fallback, 1e-300) and rms > 0.0 else fallback
        out.append(Grasp(W=W[b], J=J[b], structure=structure, joint_names=joint_names,
                         prismatic=prismatic, length_scale=length, positions=positions[b], frames=frames[b],
                         contact_parameters=parameters, contact_fingers=fingers, contact_links=links,
                         origin=origins[b]))
    return out
