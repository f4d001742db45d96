"""The one place where request JSON becomes numpy (and solver results become JSON-ready values)."""

from __future__ import annotations

import numpy as np

from solver.contacts import ContactModel, make_contact, validate_parameters
from solver.errors import InvalidGraspError
from solver.grasp import Grasp
from solver.hand_jacobian import Finger, make_joint

from .requests import GraspRequest


def contact_names(request: GraspRequest) -> list[str]:
    return [c.name if c.name is not None else f"c{i}" for i, c in enumerate(request.contacts)]


def to_grasp(request: GraspRequest) -> Grasp:
    """Build the solver's :class:`Grasp` from a validated request; geometric errors name their field."""
    names = contact_names(request)
    if len(set(names)) != len(names):
        raise InvalidGraspError("contact names must be unique (defaults are 'c<index>')", field="contacts")
    if request.matrices is not None:
        return _grasp_from_matrices(request, names)
    fingers: list[Finger] = []
    for i, f in enumerate(request.hand.fingers):
        joints = tuple(make_joint(j.name, j.type, j.axis, j.point, field=f"hand.fingers[{i}].joints[{k}]")
                       for k, j in enumerate(f.joints))
        fingers.append(Finger(name=f.name, joints=joints))
    finger_index = {f.name: i for i, f in enumerate(fingers)}
    contacts = []
    for i, c in enumerate(request.contacts):
        field = f"contacts[{i}]"
        if c.position is None or c.normal is None:
            raise InvalidGraspError("a geometric contact needs 'position' and 'normal' (or give 'matrices')", field=field)
        if c.model in ("line", "plane") and c.direction is None:
            raise InvalidGraspError(f"is required for a {c.model} contact", field=f"{field}.direction")
        finger = None
        link = 0
        if c.finger is not None:
            if c.finger not in finger_index:
                raise InvalidGraspError(f"names no finger of the hand ({', '.join(finger_index) or 'none'})",
                                        field=f"{field}.finger")
            finger = finger_index[c.finger]
            count = len(fingers[finger].joints)
            if count == 0:
                raise InvalidGraspError("that finger has no joints: put the contact on the palm (finger null)",
                                        field=f"{field}.finger")
            link = count if c.link is None else c.link
            if link > count:
                raise InvalidGraspError(f"must be between 1 and {count} (the joints of finger {c.finger!r})",
                                        field=f"{field}.link")
        elif c.link is not None:
            raise InvalidGraspError("a palm contact (no finger) has no link", field=f"{field}.link")
        contacts.append(make_contact(names[i], c.model, c.position, c.normal, c.direction, mu=c.mu, torsion=c.torsion,
                                     length=c.length, half_extents=c.half_extents, finger=finger, link=link,
                                     field=field))
    return Grasp.from_geometry(contacts, fingers, np.asarray(request.object.origin, dtype=float))


def _grasp_from_matrices(request: GraspRequest, names: list[str]) -> Grasp:
    models = []
    for i, c in enumerate(request.contacts):
        field = f"contacts[{i}]"
        if c.position is not None or c.normal is not None or c.finger is not None:
            raise InvalidGraspError("with 'matrices', contacts give only 'model' and its parameters", field=field)
        model = ContactModel(c.model)
        mu, torsion, length, extents = validate_parameters(model, c.mu, c.torsion, c.length,
                                                           None if c.half_extents is None else tuple(c.half_extents),
                                                           field=field)
        models.append((names[i], model, mu, torsion, length, extents))
    W = np.asarray(request.matrices.W, dtype=float)
    J = np.asarray(request.matrices.J, dtype=float).reshape(W.shape[1], -1)
    return Grasp.from_matrices(W, J, models)
