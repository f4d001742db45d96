"""A grasp: the contacts, W (6, n), J (n, m), and the metadata every later stage needs.

Two ways to build one: :meth:`Grasp.from_geometry` (object origin, joint chains, contacts on links or on
the palm, all in the world frame at the current configuration) and :meth:`Grasp.from_matrices` (raw W and J
with the contacts' models in column order).

Sign convention: f is the force the hand applies on the object; object equilibrium W f + w = 0;
joint torques tau = J^T f.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from . import _grasp_kernels
from .contacts import Contact, ContactModel, contact_frames
from .couplings import Couplings
from .errors import InvalidGraspError
from .grasp_matrix import grasp_matrix
from .hand_jacobian import Finger, JointType, hand_jacobian, joint_twists
from .lazy import cached_property
from .structure import ContactSlice, ContactStructure, FrictionLayout, chain_moves, contact_structure


@dataclass(frozen=True)
class Grasp:
    """Contacts, grasp matrix and hand Jacobian of one grasp.

    W: (6, n) [-; m]; J: (n, m); structure: the contacts' slices of f (``contact_slices``, one per contact in column
    order), W's layout and the friction cones, shared by every grasp of that structure (solver.structure);
    joint_names: (m,);
    prismatic: (m,) bool, True for prismatic joints (their columns are [-] where revolute ones are [m]);
    length_scale: L [m], the characteristic lever arm of the rank decisions (see subspaces).
    positions: (k, 3) [m] and frames: (k, 3, 3) (rows n, t1, t2, unit) of the contacts, world frame (None for raw
    matrices); ``contacts`` gives them as :class:`Contact` objects.
    couplings: qdot = S zdot (solver.couplings), or None when every joint is driven on its own. The analysis and
    the optimization use the actuated Jacobian ``J_act`` = J S (n, z); J stays the joint Jacobian (n, m).
    warnings: things about the request a user should know (dicts with code, message and optionally contacts).
    """

    W: np.ndarray
    J: np.ndarray
    structure: ContactStructure = field(repr=False, compare=False)
    joint_names: tuple[str, ...]
    prismatic: np.ndarray
    length_scale: float
    positions: np.ndarray | None = None
    frames: np.ndarray | None = None
    contact_parameters: tuple[tuple[float, float, float, tuple[float, float]], ...] = ()  # (mu, torsion, length, extents)
    contact_fingers: tuple[int | None, ...] = ()  # finger index per contact (None: palm or a model hand)
    contact_links: tuple[int, ...] = ()
    couplings: Couplings | None = None
    warnings: tuple[dict, ...] = ()
    origin: np.ndarray | None = None  # the object origin [m] of a geometric grasp (None for raw matrices)
    scene: object | None = field(default=None, repr=False, compare=False)  # the SceneGrasp it came from, if any

    @property
    def n(self) -> int:
        return int(self.W.shape[1])

    @property
    def m(self) -> int:
        """Number of joints (columns of J)."""
        return int(self.J.shape[1])

    @cached_property
    def J_act(self) -> np.ndarray:
        """The actuated Jacobian (n, z): J S with couplings, else J itself."""
        return self.J if self.couplings is None else self.J @ self.couplings.S

    @property
    def z(self) -> int:
        """Number of independent inputs (actuators or synergies): the columns of J_act."""
        return int(self.J_act.shape[1])

    @property
    def actuator_names(self) -> tuple[str, ...]:
        return self.joint_names if self.couplings is None else self.couplings.actuator_names

    @cached_property
    def actuated_prismatic(self) -> np.ndarray:
        """(z,) True for inputs that move prismatic joints only (their columns are [-] rather than [m])."""
        if self.couplings is None:
            return self.prismatic
        moves = self.couplings.S != 0.0
        return np.array([bool(moves[:, c].any() and self.prismatic[moves[:, c]].all()) for c in range(self.z)],
                        dtype=bool)

    def with_couplings(self, couplings: Couplings | None) -> "Grasp":
        if couplings is None and self.couplings is None:
            return self
        return replace(self, couplings=couplings)

    def with_scene(self, scene) -> "Grasp":
        """The grasp with the MuJoCo scene it was read from (solver.hand_models.scene.SceneGrasp)."""
        return replace(self, scene=scene)

    def with_warnings(self, warnings) -> "Grasp":
        if not warnings:
            return self
        return replace(self, warnings=self.warnings + tuple(warnings))

    @cached_property
    def contacts(self) -> tuple[Contact, ...]:
        """The geometric contacts (empty for a raw-matrix grasp), built on first use from the arrays."""
        if self.positions is None:
            return ()
        frames = self.frames
        return tuple(
            Contact(name=s.name, model=s.model, position=self.positions[i], normal=frames[i, 0], t1=frames[i, 1],
                    t2=frames[i, 2], mu=p[0], torsion=p[1], length=p[2], half_extents=p[3],
                    finger=self.contact_fingers[i] if self.contact_fingers else None,
                    link=self.contact_links[i] if self.contact_links else 0)
            for i, (s, p) in enumerate(zip(self.contact_slices, self.contact_parameters)))

    @property
    def contact_slices(self) -> tuple[ContactSlice, ...]:
        return self.structure.slices

    @property
    def moment_mask(self) -> np.ndarray:
        """(n,) bool: True where the component is a moment [N·m] rather than a force [N]."""
        return self.structure.moment_mask

    @property
    def has_moments(self) -> bool:
        """True when some component is a moment (soft, line or plane contacts): then D_f is not the identity."""
        return self.structure.has_moments

    @cached_property
    def scalings(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(D_f (n,), D_w (6,), D_t (z,)): the length-unit scalings of f, wrenches and input columns (subspaces.py)."""
        L = self.length_scale
        moment = self.moment_mask
        force_scale = np.where(moment, 1.0 / L, 1.0)
        wrench_scale = np.array([1.0, 1.0, 1.0, 1.0 / L, 1.0 / L, 1.0 / L])
        joint_scale = np.where(self.actuated_prismatic, 1.0, 1.0 / L)
        return force_scale, wrench_scale, joint_scale

    @property
    def friction(self) -> FrictionLayout:
        """Index arrays of every elementary friction cone (built once per structure)."""
        return self.structure.friction

    @classmethod
    def from_geometry(cls, contacts: Sequence[Contact], fingers: Sequence[Finger], origin: np.ndarray | None = None) -> "Grasp":
        """Assemble W and J from world-frame geometry: :class:`Contact` and :class:`Finger` objects."""
        origin = np.zeros(3) if origin is None else np.asarray(origin, dtype=float)
        if not contacts:
            raise InvalidGraspError("a grasp needs at least one contact", field="contacts")
        finger_sizes = [len(f.joints) for f in fingers]
        joints = [j for f in fingers for j in f.joints]
        return cls._assemble_chains(
            origin=origin, names=[c.name for c in contacts], models=[c.model for c in contacts],
            positions=np.array([c.position for c in contacts], dtype=float),
            frames=np.array([[c.normal, c.t1, c.t2] for c in contacts], dtype=float),
            parameters=[(c.mu, c.torsion, c.length, c.half_extents) for c in contacts],
            contact_finger=[-1 if c.finger is None else c.finger for c in contacts],
            contact_link=[c.link for c in contacts],
            joint_axes=np.array([j.axis for j in joints], dtype=float).reshape(-1, 3),
            joint_points=np.array([j.point for j in joints], dtype=float).reshape(-1, 3),
            prismatic=np.array([j.type is JointType.PRISMATIC for j in joints], dtype=bool),
            joint_names=tuple(j.name for j in joints), finger_sizes=finger_sizes)

    @classmethod
    def from_arrays(cls, *, origin: np.ndarray, names: Sequence[str], models: Sequence[ContactModel],
                    positions: np.ndarray, normals: np.ndarray, directions: np.ndarray, has_direction: np.ndarray,
                    parameters: Sequence[tuple[float, float, float, tuple[float, float]]], contact_finger: Sequence[int],
                    contact_link: Sequence[int], joint_axes: np.ndarray, joint_points: np.ndarray, prismatic: np.ndarray,
                    joint_names: Sequence[str], finger_sizes: Sequence[int]) -> "Grasp":
        """The vectorized geometric form (what the service uses): k contacts, m joints as arrays.

        positions, normals, directions: (k, 3) world frame; parameters: (mu, torsion, length, half_extents) per
        contact, already validated for the model; contact_finger: finger index or -1 (palm); contact_link: k of
        'moved by joints 1..k'; joint_axes (m, 3) any non-zero length, joint_points (m, 3).
        """
        frames = contact_frames(normals, directions, has_direction)
        unit_axes, bad = _unit_axes(joint_axes)
        if bad is not None:
            finger, joint = _finger_joint(finger_sizes, bad)
            raise InvalidGraspError("must be a non-zero finite vector", field=f"hand.fingers[{finger}].joints[{joint}].axis")
        return cls._assemble_chains(origin=origin, names=names, models=models, positions=positions, frames=frames,
                                    parameters=parameters, contact_finger=contact_finger, contact_link=contact_link,
                                    joint_axes=unit_axes, joint_points=joint_points, prismatic=prismatic,
                                    joint_names=tuple(joint_names), finger_sizes=list(finger_sizes))

    @classmethod
    def from_kinematics(cls, *, origin: np.ndarray, names: Sequence[str], models: Sequence[ContactModel],
                        positions: np.ndarray, normals: np.ndarray, directions: np.ndarray, has_direction: np.ndarray,
                        parameters: Sequence[tuple[float, float, float, tuple[float, float]]], twists: np.ndarray,
                        moves: np.ndarray, prismatic: np.ndarray, joint_names: Sequence[str]) -> "Grasp":
        """A grasp whose hand kinematics are given directly: ``twists`` (6, m) of the joints referred to ``origin``
        (world frame, at the current configuration) and ``moves`` (k, m), which joints move each contact's link.
        This is the form of a hand model (URDF, MJCF) evaluated by a kinematics library."""
        frames = contact_frames(normals, directions, has_direction)
        return cls._assemble(origin=origin, names=names, models=models, positions=positions, frames=frames,
                             parameters=parameters, twists=twists, moves=moves, prismatic=prismatic,
                             joint_names=tuple(joint_names))

    @classmethod
    def _assemble_chains(cls, *, origin, names, models, positions, frames, parameters, contact_finger, contact_link,
                         joint_axes, joint_points, prismatic, joint_names, finger_sizes) -> "Grasp":
        fingers = tuple(int(f) for f in contact_finger)
        links = tuple(int(k) for k in contact_link)
        cls._check_chain_links(fingers, links, finger_sizes)
        moves = chain_moves(tuple(finger_sizes), fingers, links)
        return cls._assemble(origin=origin, names=names, models=models, positions=positions, frames=frames,
                             parameters=parameters, moves=moves, prismatic=prismatic,
                             twists=joint_twists(joint_axes, joint_points, prismatic, origin), joint_names=joint_names,
                             contact_fingers=tuple(None if f < 0 else f for f in fingers), contact_links=links)

    @staticmethod
    def _check_chain_links(contact_finger: Sequence[int], contact_link: Sequence[int],
                           finger_sizes: Sequence[int]) -> None:
        """Every contact on a finger of the hand, on one of its links."""
        for i, (finger, link) in enumerate(zip(contact_finger, contact_link)):
            if finger >= 0:
                if finger >= len(finger_sizes):
                    raise InvalidGraspError("names no finger of the hand", field=f"contacts[{i}].finger")
                if not 1 <= link <= finger_sizes[finger]:
                    raise InvalidGraspError(f"must be between 1 and {finger_sizes[finger]} (the finger's joints)",
                                            field=f"contacts[{i}].link")

    @classmethod
    def _assemble(cls, *, origin, names, models, positions, frames, parameters, twists, moves, prismatic, joint_names,
                  contact_fingers=(), contact_links=()) -> "Grasp":
        """W, J and the metadata, for contacts with frames (k, 3, 3) and joint twists/moves (see from_kinematics)."""
        parameters = tuple(parameters)
        structure = contact_structure(tuple((name, model, *p) for name, model, p in zip(names, models, parameters)))
        W = grasp_matrix(origin, positions, frames, structure)
        J = hand_jacobian(W, structure.component_contact, twists, moves)
        if not _sums_finite(W, J):
            raise InvalidGraspError("positions or joint points so large that W or J overflow; use a smaller length "
                                    "unit or move the origin near the object", field="contacts")
        offsets = positions - origin
        rms_distance = math.sqrt(float(np.einsum("ij,ij->", offsets, offsets)) / len(names))
        fallback = rms_distance if rms_distance > 0.0 else 1.0
        return cls(W=W, J=J, structure=structure, joint_names=joint_names,
                   prismatic=np.asarray(prismatic, dtype=bool),
                   length_scale=characteristic_length(W, structure.force_columns, fallback), positions=positions,
                   frames=frames, contact_parameters=parameters, contact_fingers=tuple(contact_fingers),
                   contact_links=tuple(contact_links), origin=np.asarray(origin, dtype=float))

    @classmethod
    def from_matrices(cls, W: np.ndarray, J: np.ndarray, models: Sequence[tuple[str, ContactModel, float, float, float, tuple[float, float]]],
                      joint_names: Sequence[str] | None = None) -> "Grasp":
        """A grasp from raw W (6, n) and J (n, m); ``models``: (name, model, mu, torsion, length, half_extents) in column order.

        Raw joints are treated as revolute when comparing columns (their scale is unknown).
        """
        W = np.asarray(W, dtype=float)
        J = np.asarray(J, dtype=float)
        if W.ndim != 2 or W.shape[0] != 6:
            raise InvalidGraspError("must be a 6 x n matrix", field="matrices.W")
        n = W.shape[1]
        if J.ndim != 2 or J.shape[0] != n:
            raise InvalidGraspError(f"must have n = {n} rows (the columns of W)", field="matrices.J")
        if not _sums_finite(W, J):
            raise InvalidGraspError("entries must be finite", field="matrices")
        structure = contact_structure(tuple((name, model, mu, tors, length, ext)
                                            for name, model, mu, tors, length, ext in models))
        total = structure.slices[-1].stop if structure.slices else 0
        if total != n:
            raise InvalidGraspError(f"contact sizes sum to {total} but W has {n} columns", field="contacts")
        m = J.shape[1]
        names = tuple(joint_names) if joint_names is not None else tuple(f"j{j}" for j in range(m))
        return cls(W=W, J=J, structure=structure, joint_names=names, prismatic=np.zeros(m, dtype=bool),
                   length_scale=characteristic_length(W, structure.force_columns, 1.0))


def _unit_axes(joint_axes: np.ndarray) -> tuple[np.ndarray, int | None]:
    """(axes / |axes| (m, 3), None), or (the axes as given, index of the first zero or non-finite axis): the
    compiled loop (solver._grasp_kernels) a stack's axes take too (solver.grasp_stack), each norm summed in the
    order numpy's einsum uses."""
    axes = np.ascontiguousarray(joint_axes, dtype=float).reshape(-1, 3)
    units = np.empty_like(axes)
    bad = _grasp_kernels.unit_axes(axes, units)
    return (joint_axes, bad) if bad >= 0 else (units, None)


def _sums_finite(*arrays: np.ndarray) -> bool:
    """True when every entry is finite, or (overflow) the arrays are absurdly large: NaN and inf propagate into a sum.
    np.add.reduce is what ndarray.sum runs, without its wrappers."""
    return all(math.isfinite(float(np.add.reduce(a, axis=None))) for a in arrays)


def characteristic_length(W: np.ndarray, force_columns: np.ndarray, fallback: float) -> float:
    """RMS lever arm [m] of the force columns (indices or a mask): sqrt(mean ||W[3:, c]||^2) = RMS of ||(p - o) x d||.

    It scales exactly with the length unit and is invariant under rigid motions of the scene, which is what
    makes the rank decisions unit-free. ``fallback`` when every force line passes through the origin.
    """
    block = W[3:, force_columns]
    if block.size == 0:
        return fallback
    squares = np.add.reduce(block * block, axis=0)  # np.sum's reduction, without its wrappers
    rms = math.sqrt(float(np.add.reduce(squares, axis=None)) / squares.size)  # = sqrt(mean(...)), bit for bit
    return rms if rms > 1e-12 * max(fallback, 1e-300) and rms > 0.0 else fallback


def _finger_joint(finger_sizes: Sequence[int], index: int) -> tuple[int, int]:
    """(finger, joint within the finger) of flat joint ``index``."""
    for finger, size in enumerate(finger_sizes):
        if index < size:
            return finger, index
        index -= size
    return len(finger_sizes), index
