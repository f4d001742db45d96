"""Grasps straight from a MuJoCo scene: the contacts of MuJoCo's own collision detection, the hand's joints and the
object's mass, at one configuration.

    scene = load_scene(mjcf, assets)                                   # compiled once per content hash
    grasp = scene.evaluate("box", qpos=None, keyframe=None, joint_positions={}, margin=0.0, locked_joints=())

The scene is compiled (under bounds: solver.hand_models.compile) and set to the configuration (qpos or a keyframe,
then the named hand joints); ``mj_forward`` runs MuJoCo's collision detection as the model says (contype,
conaffinity, exclude, pair). The grasp's contacts are MuJoCo's contacts between a geom of the object's subtree and
any other geom, with ``dist <= margin`` (MuJoCo reports contacts within the geoms' own ``margin`` attributes):

- position ``contact.pos``; normal ``contact.frame[0:3]`` turned **into the object** (MuJoCo's points from geom1 to
  geom2: it is negated when the object's geom is geom1); t1 ``contact.frame[3:6]`` and t2 = n x t1 (right-handed);
- the model from ``condim``: 1 point_frictionless, 3 point_friction (mu = friction[0]), 4 soft_finger
  (torsion = friction[2]), 6 soft_rolling (torsion = friction[2], rolling = friction[3]);
- the link is the other geom's body: moved by hand joints it gives J rows (the twists of the joints on its path to the
  world, as for hand.mjcf); the world or a body no hand joint moves is palm-like (zero J rows);
- the name ``<object geom>|<other geom>`` (``geom<id>`` for unnamed geoms), made unique with a suffix.

Hand joints are the hinge and slide joints outside the object's subtree, in model order, less ``locked_joints``;
free and ball joints outside the object (a floating hand base) are held fixed, with a warning. Joint equality and
connect constraints among hand joints become couplings, as for hand.mjcf. The object's origin defaults to its
subtree's centre of mass and its load to its weight (its subtree mass times ``opt.gravity``).
"""

from __future__ import annotations

import hashlib
import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..contacts import ContactModel
from ..couplings import Couplings, from_constraints
from ..errors import InvalidGraspError
from ..scene_limits import SceneLimits
from . import ContentCache, joint_limit_warnings
from .compile import CompileLimits, compile_mjcf
from .mjcf import (
    ancestor_sets, column_name, equality_rows, geom_name, joint_description, joint_equality_followers, joint_twists_at,
)
from .xml import parse_checked

#: condim -> contact model.
CONDIM_MODELS = {1: ContactModel.POINT_FRICTIONLESS, 3: ContactModel.POINT_FRICTION, 4: ContactModel.SOFT_FINGER,
                 6: ContactModel.SOFT_ROLLING}
#: Attributes that move where MuJoCo looks for a file: dropped, so an asset is found by the name the model gives.
DIRECTORY_ATTRIBUTES = ("meshdir", "texturedir", "assetdir")
#: Compiled scenes kept in memory, by content hash.
SCENE_CACHE_SIZE = 8


@dataclass(frozen=True)
class SceneContact:
    """One contact of the grasp as MuJoCo found it, in graspforce's terms (world frame)."""

    name: str
    geoms: tuple[str, str]  # (object geom, other geom)
    body: str  # the other geom's body: the contact's link
    body_id: int  # its MuJoCo id (unnamed bodies have no name to look up)
    dist: float  # [m] MuJoCo's signed distance (negative: penetration)
    condim: int
    model: ContactModel
    position: np.ndarray  # (3,) [m]
    normal: np.ndarray  # (3,) unit, into the object
    t1: np.ndarray  # (3,) unit
    mu: float
    torsion: float  # [m]
    rolling: float  # [m]

    def request_contact(self) -> dict:
        """The contact as a request would give it (hand.mjcf form): read, edit and resend it without the scene."""
        out = {"name": self.name, "model": self.model.value, "position": self.position.tolist(),
               "normal": self.normal.tolist(), "direction": self.t1.tolist(), "link": self.body}
        if self.model is not ContactModel.POINT_FRICTIONLESS:
            out["mu"] = self.mu
        if self.model in (ContactModel.SOFT_FINGER, ContactModel.SOFT_ROLLING):
            out["torsion"] = self.torsion
        if self.model is ContactModel.SOFT_ROLLING:
            out["rolling"] = self.rolling
        return out


@dataclass(frozen=True)
class SceneGrasp:
    """A scene at one configuration: its contacts; the hand joints' twists (6, m) referred to ``origin`` and which
    joints move each contact's body (k, m); the object's mass [kg], origin (3,) [m], weight (6,) [N, N·m] about the
    origin; warnings (dicts)."""

    object: str
    contacts: tuple[SceneContact, ...]
    twists: np.ndarray
    moves: np.ndarray
    joint_names: tuple[str, ...]
    prismatic: np.ndarray
    locked_joints: tuple[str, ...]
    couplings: Couplings | None
    mass: float
    origin: np.ndarray
    weight: np.ndarray
    warnings: tuple[dict, ...] = field(default=())

    def report(self) -> dict:
        """The answer's ``scene`` document (contacts in the order of the grasp's contact slices)."""
        return {"object": self.object, "mass": self.mass, "origin": self.origin.tolist(),
                "hand_joints": list(self.joint_names), "locked_joints": list(self.locked_joints),
                "contacts": [{"name": c.name, "geoms": list(c.geoms), "body": c.body, "dist": c.dist,
                              "condim": c.condim, "contact": c.request_contact()} for c in self.contacts]}


class Scene:
    """A compiled scene and its tables. Thread-safe: MjData is created per call."""

    def __init__(self, model) -> None:
        import mujoco

        self._mujoco = mujoco
        self.model = model
        self.parents = np.asarray(model.body_parentid)
        self.ancestors = ancestor_sets(model)
        self.body_names = {model.body(b).name: b for b in range(model.nbody) if model.body(b).name}
        self.hinge_slide = {int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)}
        self.slide = int(mujoco.mjtJoint.mjJNT_SLIDE)
        self.names = tuple(column_name(model, j) for j in range(model.njnt))
        limited = np.asarray(model.jnt_limited, dtype=bool)
        ranges = np.asarray(model.jnt_range, dtype=float).reshape(-1, 2)
        self.lower = np.where(limited, ranges[:, 0], math.nan)
        self.upper = np.where(limited, ranges[:, 1], math.nan)

    def subtree(self, body: int) -> set[int]:
        """The bodies of ``body``'s subtree, ``body`` included."""
        inside = {body}
        for b in range(body + 1, self.model.nbody):  # MuJoCo numbers bodies parents first
            if int(self.parents[b]) in inside:
                inside.add(b)
        return inside

    def evaluate(self, object_name: str, *, qpos: Sequence[float] | None, keyframe: str | None,
                 joint_positions: Mapping[str, float] | None, margin: float, locked_joints: Sequence[str],
                 origin: np.ndarray | None, max_contacts: int) -> SceneGrasp:
        mujoco, model = self._mujoco, self.model
        body = self.body_names.get(object_name)
        if body is None or body == 0:
            known = sorted(n for n, b in self.body_names.items() if b != 0)
            raise InvalidGraspError(f"the scene has no body {object_name!r} (bodies: {', '.join(known[:12])}"
                                    f"{', ...' if len(known) > 12 else ''})", field="scene.object")
        inside = self.subtree(body)
        data = mujoco.MjData(model)
        self._configure(data, qpos, keyframe)
        # hand joints: hinge and slide joints outside the object; free and ball joints outside it are held fixed
        hand, fixed = [], []
        for j in range(model.njnt):
            if int(model.jnt_bodyid[j]) in inside:
                continue
            (hand if int(model.jnt_type[j]) in self.hinge_slide else fixed).append(j)
        index = {self.names[j]: j for j in hand}
        locked = []
        for name in locked_joints:
            if name not in index:
                raise InvalidGraspError(f"names no hinge or slide joint of the hand (joints: "
                                        f"{', '.join(list(index)[:12]) or 'none'})", field=f"locked_joints.{name}")
            locked.append(index[name])
        adr = model.jnt_qposadr
        for name, value in (joint_positions or {}).items():
            if name not in index:
                raise InvalidGraspError(f"names no hinge or slide joint of the hand (joints: "
                                        f"{', '.join(list(index)[:12]) or 'none'})", field=f"joint_positions.{name}")
            data.qpos[adr[index[name]]] = value
        columns = [j for j in hand if j not in set(locked)]
        mujoco.mj_forward(model, data)
        com = np.array(data.subtree_com[body], dtype=float)
        mass = float(model.body_subtreemass[body])
        if not (math.isfinite(mass) and np.isfinite(com).all() and np.isfinite(data.xpos).all()):
            raise InvalidGraspError(f"the scene is not finite at this configuration (body {object_name!r}: mass "
                                    f"{mass:g} kg, centre {com.tolist()}); check its masses, sizes and qpos",
                                    field="scene.mjcf")
        origin = com if origin is None else np.asarray(origin, dtype=float)
        force = mass * np.asarray(model.opt.gravity, dtype=float)
        weight = np.concatenate((force, np.cross(com - origin, force)))
        contacts = self._contacts(data, inside, margin, max_contacts, object_name)
        # twists of the hand columns, and which of them move each contact's body
        prismatic = np.array([int(model.jnt_type[j]) == self.slide for j in columns], dtype=bool)
        twists = joint_twists_at(data, columns, prismatic, origin)
        joint_body = [int(model.jnt_bodyid[j]) for j in columns]
        moves = np.array([[b in self.ancestors[c.body_id] for b in joint_body] for c in contacts],
                         dtype=bool).reshape(len(contacts), len(columns))
        warnings = []
        if fixed:
            listed = ", ".join(joint_description(model, j) for j in fixed[:6])
            warnings.append({"code": "joints_held_fixed", "message": f"{listed} (free or ball, outside the object) "
                             f"{'is' if len(fixed) == 1 else 'are'} held fixed at the configuration: a floating hand "
                             "base carries no grasp load here"})
        values = np.array([data.qpos[adr[j]] for j in columns], dtype=float)
        warnings += joint_limit_warnings([self.names[j] for j in columns], values, self.lower[columns],
                                         self.upper[columns])
        couplings = self._couplings(data, columns)
        return SceneGrasp(object=object_name, contacts=tuple(contacts), twists=twists, moves=moves,
                          joint_names=tuple(self.names[j] for j in columns), prismatic=prismatic,
                          locked_joints=tuple(self.names[j] for j in locked), couplings=couplings, mass=mass,
                          origin=origin, weight=weight, warnings=tuple(warnings))

    def _configure(self, data, qpos, keyframe) -> None:
        model = self.model
        if qpos is not None and keyframe is not None:
            raise InvalidGraspError("give qpos or keyframe, not both", field="scene.keyframe")
        if keyframe is not None:
            names = [model.key(k).name for k in range(model.nkey)]
            if keyframe not in names:
                raise InvalidGraspError(f"the scene has no keyframe {keyframe!r} (keyframes: "
                                        f"{', '.join(n for n in names if n) or 'none'})", field="scene.keyframe")
            data.qpos[:] = model.key_qpos[names.index(keyframe)]
        elif qpos is not None:
            if len(qpos) != model.nq:
                raise InvalidGraspError(f"must have model.nq = {model.nq} values (the whole configuration in MuJoCo's "
                                        f"order), not {len(qpos)}", field="scene.qpos")
            data.qpos[:] = np.asarray(qpos, dtype=float)
        else:
            data.qpos[:] = model.qpos0

    def _contacts(self, data, inside: set[int], margin: float, max_contacts: int, object_name: str):
        model = self.model
        geom_body = np.asarray(model.geom_bodyid)
        found, used = [], set()
        for i in range(int(data.ncon)):
            contact = data.contact[i]
            g1, g2 = int(contact.geom1), int(contact.geom2)
            first, second = int(geom_body[g1]) in inside, int(geom_body[g2]) in inside
            if first == second or not float(contact.dist) <= margin:
                continue
            own, other = (g1, g2) if first else (g2, g1)
            frame = np.asarray(contact.frame, dtype=float).reshape(3, 3)
            normal = -frame[0] if first else frame[0].copy()  # MuJoCo's normal points from geom1 to geom2
            t1 = frame[1].copy()
            condim = int(contact.dim)
            if condim not in CONDIM_MODELS:
                raise InvalidGraspError(f"contact {geom_name(model, own)}|{geom_name(model, other)} has condim "
                                        f"{condim}; MuJoCo's are 1, 3, 4 and 6", field="scene.mjcf")
            friction = np.asarray(contact.friction, dtype=float)
            if not (np.isfinite(contact.pos).all() and np.isfinite(frame).all() and np.isfinite(friction).all()):
                raise InvalidGraspError(f"MuJoCo's contact {geom_name(model, own)}|{geom_name(model, other)} is not "
                                        "finite (position, frame or friction)", field="scene.mjcf")
            name = f"{geom_name(model, own)}|{geom_name(model, other)}"
            unique, k = name, 1
            while unique in used:
                unique, k = f"{name}#{k}", k + 1
            used.add(unique)
            body = int(geom_body[other])
            found.append(SceneContact(
                name=unique, geoms=(geom_name(model, own), geom_name(model, other)),
                body=model.body(body).name or ("world" if body == 0 else f"body{body}"), body_id=body,
                dist=float(contact.dist),
                condim=condim, model=CONDIM_MODELS[condim], position=np.array(contact.pos, dtype=float),
                normal=normal, t1=t1, mu=float(friction[0]), torsion=float(friction[2]), rolling=float(friction[3])))
            if len(found) > max_contacts:
                raise InvalidGraspError(f"the object has more than {max_contacts} contacts (GRASPFORCE_MAX_CONTACTS)",
                                        field="scene")
        if not found:
            raise InvalidGraspError(self._nothing_touches(data, inside, object_name), field="scene.object")
        return found

    def _nothing_touches(self, data, inside: set[int], object_name: str) -> str:
        """The refusal of an object that touches nothing: which geoms are closest, and how far."""
        mujoco, model = self._mujoco, self.model
        geom_body = np.asarray(model.geom_bodyid)
        own = [g for g in range(model.ngeom) if int(geom_body[g]) in inside]
        others = [g for g in range(model.ngeom) if int(geom_body[g]) not in inside]
        best = None
        fromto = np.zeros(6)
        for a in own:
            for b in others:
                d = float(mujoco.mj_geomDistance(model, data, a, b, 10.0, fromto))
                if best is None or d < best[0]:
                    best = (d, a, b)
        if best is None:
            return f"body {object_name!r} has no contacts (it or the rest of the scene has no geoms)"
        d, a, b = best
        return (f"body {object_name!r} touches nothing at this configuration: the closest geoms are "
                f"{geom_name(model, a)!r} and {geom_name(model, b)!r}, {d:.4g} m apart (scene.margin takes contacts "
                "up to a distance, within the geoms' own margin)")

    def _couplings(self, data, columns: list[int]) -> Couplings | None:
        """S from the equality constraints among hand joints (None without them), as for hand.mjcf."""
        model = self.model
        found = equality_rows(model, data) if columns else None
        if found is None:
            return None
        J_eq = found[0][:, np.asarray(model.jnt_dofadr)[columns]]
        J_eq = J_eq[np.abs(J_eq).max(axis=1) > 0] if J_eq.size else J_eq  # rows among held or object joints only
        if J_eq.shape[0] == 0:
            return None
        names = [self.names[j] for j in columns]
        return from_constraints(J_eq, names, joint_equality_followers(model, {j: self.names[j] for j in columns}))


_cache = ContentCache(SCENE_CACHE_SIZE)


def scene_xml(text: str, assets: Mapping[str, bytes]) -> str:
    """The scene's XML, checked (no DOCTYPE, entities or includes) with directory attributes dropped; every file the
    model names must be in ``assets``."""
    root = parse_checked("mjcf", text, field="scene.mjcf")
    for element in root.iter():
        if element.tag in ("attach", "model"):
            raise InvalidGraspError(f"<{element.tag}> refers to another model file; send one self-contained scene",
                                    field="scene.mjcf")
        for attribute in DIRECTORY_ATTRIBUTES:
            element.attrib.pop(attribute, None)
        name = element.get("file")
        if name is not None and name not in assets:
            raise InvalidGraspError(f"<{element.tag} file={name!r}> names a file that scene.assets does not hold "
                                    f"(assets: {', '.join(sorted(assets)) or 'none'})", field="scene.assets")
    return ET.tostring(root, encoding="unicode")


def load_scene(text: str, assets: Mapping[str, bytes], limits: SceneLimits | None = None,
               compile_limits: CompileLimits | None = None) -> Scene:
    """The compiled scene of an MJCF string and its assets (cached by content hash)."""
    limits = limits or SceneLimits()
    size = sum(len(v) for v in assets.values())
    if size > limits.max_asset_bytes:
        raise InvalidGraspError(f"the assets hold {size} bytes; at most {limits.max_asset_bytes} "
                                "(GRASPFORCE_MAX_ASSET_BYTES)", field="scene.assets")
    digest = hashlib.sha256(text.encode())
    for name in sorted(assets):
        digest.update(b"\0" + name.encode() + b"\0" + hashlib.sha256(assets[name]).digest())
    key = digest.hexdigest()
    cached = _cache.get(key)
    if cached is not None:
        return cached
    xml = scene_xml(text, assets)
    model = compile_mjcf(xml, dict(assets), limits=compile_limits, field="scene.mjcf")
    if model.nbody > limits.max_bodies or model.ngeom > limits.max_geoms:
        raise InvalidGraspError(f"the scene has {model.nbody} bodies and {model.ngeom} geoms; at most "
                                f"{limits.max_bodies} and {limits.max_geoms} (GRASPFORCE_MAX_SCENE_BODIES, "
                                "GRASPFORCE_MAX_SCENE_GEOMS)", field="scene.mjcf")
    scene = Scene(model)
    _cache.put(key, scene)
    return scene
