"""The structure of a grasp: what its arrays depend on besides the geometry, built once per structure.

A planner asks about many candidate grasps of one hand: the contacts move, but their models, friction
parameters and names, and which finger link each touches, stay the same. Everything that follows from those
alone (the contacts' column slices of f, the component layout of W, the moment mask, the index arrays of every
friction cone, which joints move which contact) is computed here once and shared, read-only, by every grasp of
that structure. The per-grasp work is then only the geometry: frames, W, J and their decompositions.

Caches are bounded (``STRUCTURE_CACHE_SIZE`` structures); the cached arrays are read-only, so no request can
change what the next one sees.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from .contacts import ConeKind, ContactModel, FrictionSet, friction_set
from .lazy import cached_property

#: Structures kept (an entry is a few kB for a 50-contact hand).
STRUCTURE_CACHE_SIZE = 1024

# (frame axis 0 = n / 1 = t1 / 2 = t2, is_moment) of each component of each model, normal first
COMPONENT_TEMPLATES: dict[ContactModel, tuple[tuple[int, bool], ...]] = {
    ContactModel.POINT_FRICTIONLESS: ((0, False),),
    ContactModel.POINT_FRICTION: ((0, False), (1, False), (2, False)),
    ContactModel.SOFT_FINGER: ((0, False), (1, False), (2, False), (0, True)),
    ContactModel.LINE: ((0, False), (1, False), (2, False), (0, True), (2, True)),
    ContactModel.PLANE: ((0, False), (1, False), (2, False), (0, True), (1, True), (2, True)),
    ContactModel.SOFT_ROLLING: ((0, False), (1, False), (2, False), (0, True), (1, True), (2, True)),
}

#: (name, model, mu, torsion, length, half_extents) of one contact: the key of its part of the structure.
ContactKey = tuple[str, ContactModel, float, float, float, tuple[float, float]]


@dataclass(frozen=True)
class ContactSlice:
    """Where one contact's components sit in f: f[start:start + size]."""

    name: str
    model: ContactModel
    start: int
    size: int
    friction: FrictionSet = field(repr=False, compare=False)

    @property
    def stop(self) -> int:
        return self.start + self.size


@dataclass(frozen=True)
class FrictionLayout:
    """Index arrays over f for every elementary cone of a grasp, computed once per structure.

    soc_rows: (k,) components of the non-lifted second-order contacts (hard, soft), contact by contact;
    soc_scale: (k,) their SOC row scaling (mu, 1, 1[, mu/gamma]); soc_starts: (c,) start of each cone within
    soc_rows; soc_dims; soc_margin_scale: (c,) sqrt(1 + mu^2); frictionless_rows: normal components of the
    frictionless contacts; lifted: slices of line/plane contacts; normal_rows: every contact's fn.
    """

    soc_rows: np.ndarray
    soc_scale: np.ndarray
    soc_starts: np.ndarray
    soc_dims: tuple[int, ...]
    soc_margin_scale: np.ndarray
    soc_contacts: np.ndarray  # contact index of each SOC cone
    frictionless_rows: np.ndarray
    frictionless_contacts: np.ndarray
    lifted: tuple[int, ...]  # contact indices of line/plane contacts
    normal_rows: np.ndarray
    # the corner cones of the lifted contacts, in the order of their lifted variables g (one block of rows):
    lifted_soc_scale: np.ndarray  # (sum of their dims,) the SOC row scaling of each corner cone, cone after cone
    lifted_cone_starts: np.ndarray  # (cones,) first row of each corner cone in that block
    lifted_cone_dims: tuple[int, ...]
    lifted_margin_scale: np.ndarray  # (cones,)
    lifted_cone_contacts: np.ndarray  # (cones,) contact index of each corner cone
    # every contact's elementary cones over the cone variables g (f_c itself, or a line's or plane's corner forces),
    # contact after contact, as conic.add_cone_rows states them: g_soc_* the second-order cones (rows of g, scaling,
    # starts within g_soc_rows, dims, margin scale, contact), g_nonneg_* the one-row (frictionless) cones
    g_soc_rows: np.ndarray
    g_soc_scale: np.ndarray
    g_soc_starts: np.ndarray
    g_soc_dims: tuple[int, ...]
    g_soc_margin_scale: np.ndarray
    g_soc_contacts: np.ndarray
    g_nonneg_rows: np.ndarray
    g_nonneg_contacts: np.ndarray


@dataclass(frozen=True)
class ContactStructure:
    """The contact side of a structure: slices, W's component layout, moments and friction cones.

    component_contact, component_axis: (n,) the contact and frame axis of each component; moment_mask: (n,) True for
    moment components [N·m]; force_columns / moment_columns: their indices; starts: (k,) the first component of each
    contact (for per-contact sums with np.add.reduceat).
    """

    slices: tuple[ContactSlice, ...]
    component_contact: np.ndarray
    component_axis: np.ndarray
    moment_mask: np.ndarray
    force_columns: np.ndarray
    moment_columns: np.ndarray
    starts: np.ndarray
    friction: FrictionLayout
    #: (name, model name, start, stop, size) per contact as Python values, for the answer documents
    contact_rows: tuple[tuple[str, str, int, int, int], ...]

    @property
    def n(self) -> int:
        return int(self.moment_mask.size)

    @property
    def has_moments(self) -> bool:
        return bool(self.moment_columns.size)

    @cached_property
    def lifting(self) -> np.ndarray:
        """L (n, sum of the contacts' cone dims), f = L g: every contact's lifting on its rows and its cone variables'
        columns, contact after contact (read-only, formed once per structure)."""
        sizes = [s.friction.lifted_dim for s in self.slices]
        L = np.zeros((self.n, sum(sizes)))
        column = 0
        for s, size in zip(self.slices, sizes):
            L[s.start:s.stop, column:column + size] = s.friction.lifting
            column += size
        L.setflags(write=False)
        return L


@lru_cache(maxsize=STRUCTURE_CACHE_SIZE)
def contact_structure(contacts: tuple[ContactKey, ...]) -> ContactStructure:
    """The :class:`ContactStructure` of contacts given as (name, model, mu, torsion, length, half_extents)."""
    slices, start = [], 0
    for name, model, mu, torsion, length, extents in contacts:
        fs = friction_set(model, mu, torsion, length, extents)
        slices.append(ContactSlice(name=name, model=model, start=start, size=model.size, friction=fs))
        start += model.size
    slices = tuple(slices)
    contact, axis, moment = [], [], []
    for index, s in enumerate(slices):
        for frame_axis, is_moment in COMPONENT_TEMPLATES[s.model]:
            contact.append(index)
            axis.append(frame_axis)
            moment.append(is_moment)
    moment_mask = np.array(moment, dtype=bool)
    out = ContactStructure(
        slices=slices, component_contact=np.array(contact, dtype=np.intp), component_axis=np.array(axis, dtype=np.intp),
        moment_mask=moment_mask, force_columns=np.flatnonzero(~moment_mask), moment_columns=np.flatnonzero(moment_mask),
        starts=np.array([s.start for s in slices], dtype=np.intp), friction=friction_layout(slices),
        contact_rows=tuple((s.name, s.model.value, s.start, s.stop, s.size) for s in slices))
    _freeze(out.component_contact, out.component_axis, out.moment_mask, out.force_columns, out.moment_columns,
            out.starts, *(v for v in vars(out.friction).values() if isinstance(v, np.ndarray)))
    return out


def friction_layout(slices: Sequence[ContactSlice]) -> FrictionLayout:
    rows, scale, starts, dims, margin_scale, soc_contacts = [], [], [], [], [], []
    frictionless, frictionless_contacts, lifted = [], [], []
    corner_scale, corner_starts, corner_dims, corner_margin, corner_contacts = [], [], [], [], []
    g_rows, g_scale, g_starts, g_dims, g_margin, g_contacts, g_nonneg, g_nonneg_contacts = ([] for _ in range(8))
    g = 0
    for index, s in enumerate(slices):
        fs = s.friction
        for cone in fs.cones:  # over the cone variables g, every contact
            if cone.kind is ConeKind.NONNEGATIVE:
                g_nonneg.append(g)
                g_nonneg_contacts.append(index)
            else:
                g_starts.append(len(g_rows))
                g_rows.extend(range(g, g + cone.dim))
                g_scale.extend(cone.soc_scale())
                g_dims.append(cone.dim)
                g_margin.append(cone.margin_scale())
                g_contacts.append(index)
            g += cone.dim
        if fs.is_lifted:
            lifted.append(index)
            for cone in fs.cones:
                corner_starts.append(len(corner_scale))
                corner_scale.extend(cone.soc_scale())
                corner_dims.append(cone.dim)
                corner_margin.append(cone.margin_scale())
                corner_contacts.append(index)
            continue
        cone = fs.cones[0]
        if cone.dim == 1:
            frictionless.append(s.start)
            frictionless_contacts.append(index)
            continue
        starts.append(len(rows))
        rows.extend(range(s.start, s.stop))
        scale.extend(cone.soc_scale())
        dims.append(cone.dim)
        margin_scale.append(cone.margin_scale())
        soc_contacts.append(index)
    return FrictionLayout(
        soc_rows=np.array(rows, dtype=np.intp), soc_scale=np.array(scale, dtype=float),
        soc_starts=np.array(starts, dtype=np.intp), soc_dims=tuple(dims), soc_margin_scale=np.array(margin_scale),
        soc_contacts=np.array(soc_contacts, dtype=np.intp), frictionless_rows=np.array(frictionless, dtype=np.intp),
        frictionless_contacts=np.array(frictionless_contacts, dtype=np.intp), lifted=tuple(lifted),
        normal_rows=np.array([s.start for s in slices], dtype=np.intp),
        lifted_soc_scale=np.array(corner_scale, dtype=float), lifted_cone_starts=np.array(corner_starts, dtype=np.intp),
        lifted_cone_dims=tuple(corner_dims), lifted_margin_scale=np.array(corner_margin, dtype=float),
        lifted_cone_contacts=np.array(corner_contacts, dtype=np.intp),
        g_soc_rows=np.array(g_rows, dtype=np.intp), g_soc_scale=np.array(g_scale, dtype=float),
        g_soc_starts=np.array(g_starts, dtype=np.intp), g_soc_dims=tuple(g_dims),
        g_soc_margin_scale=np.array(g_margin, dtype=float), g_soc_contacts=np.array(g_contacts, dtype=np.intp),
        g_nonneg_rows=np.array(g_nonneg, dtype=np.intp), g_nonneg_contacts=np.array(g_nonneg_contacts, dtype=np.intp))


@lru_cache(maxsize=STRUCTURE_CACHE_SIZE)
def chain_moves(finger_sizes: tuple[int, ...], contact_finger: tuple[int, ...],
                contact_link: tuple[int, ...]) -> np.ndarray:
    """moves (k, m) as 0/1 floats: contact c's link is moved by joint j (joints 1..link of its finger; none for a
    palm contact, finger -1). Read-only: shared by every grasp of the structure."""
    m = int(sum(finger_sizes))
    offsets = [0]
    for size in finger_sizes:
        offsets.append(offsets[-1] + size)
    moves = np.zeros((len(contact_finger), m))
    for c, (finger, link) in enumerate(zip(contact_finger, contact_link)):
        if finger >= 0:
            moves[c, offsets[finger]:offsets[finger] + link] = 1.0
    _freeze(moves)
    return moves


def _freeze(*arrays: np.ndarray) -> None:
    for a in arrays:
        a.setflags(write=False)
