"""A validated request handed to the solver: the grasp as a plain :class:`GraspSpec` and the solver's options.

This is where a request document crosses into the solver, once: plain values (names, numbers, lists) copied from
the pydantic models; every check beyond the JSON types, and every array, is the solver's
(:func:`graspforce.solver.grasp_spec.build_grasp`).
"""

from __future__ import annotations

import base64
import binascii
from typing import TYPE_CHECKING

from graspforce.solver.errors import InvalidGraspError
from graspforce.solver.grasp import Grasp
from graspforce.solver.grasp_spec import (
    BasePoseSpec, ContactSpec, CouplingsSpec, FingerSpec, GraspSpec, HandSpec, JointSpec, MatricesSpec, SceneSpec,
    build_grasp, metric_of,
)
from graspforce.solver.metric import Metric
from graspforce.solver.optimize import FrictionCone, Objective, OptimizeOptions
from graspforce.solver.quality import QualityOptions

if TYPE_CHECKING:  # the request models (and pydantic) load only where a request model reads a request
    from .request_reader import GraspRead
    from .requests import GraspRequest, SceneRequest


def grasp_spec(request: GraspRequest | GraspRead) -> GraspSpec:
    """The grasp of a validated request, as the solver's plain spec."""
    hand = request.hand
    couplings = hand.couplings
    pose = request.base_pose
    # the named tuples made from their fields in order (a request has dozens, and keywords cost three times as
    # much; tests/api/test_to_solver.py checks every field's place)
    return GraspSpec(
        contacts=tuple([_new(ContactSpec, (c.model, c.position, c.normal, c.direction, c.mu, c.torsion, c.length,
                                           c.half_extents, c.finger, c.link, c.stiffness, c.name, c.rolling))
                        for c in request.contacts]),
        hand=HandSpec(fingers=tuple([_new(FingerSpec, (f.name, tuple([_new(JointSpec, (j.name, j.type, j.axis, j.point))
                                                                       for j in f.joints]))) for f in hand.fingers]),
                      urdf=hand.urdf, mjcf=hand.mjcf,
                      couplings=None if couplings is None else CouplingsSpec(couplings.S, couplings.actuators,
                                                                             couplings.stiffness)),
        origin=request.object.origin if "object" in request.model_fields_set else None,
        joint_positions=request.joint_positions,
        base_pose=None if pose is None else BasePoseSpec(pose.position, pose.quaternion, pose.rotation),
        matrices=None if request.matrices is None else MatricesSpec(request.matrices.W, request.matrices.J),
        couplings_mode=request.options.couplings,
        joint_stiffness=request.joint_stiffness,
        locked_joints=tuple(request.locked_joints or ()),
        scene=None if request.scene is None else scene_spec(request.scene),
    )


_new = tuple.__new__


def scene_spec(scene: SceneRequest) -> SceneSpec:
    """The scene of a request, its assets decoded from base64."""
    assets = {}
    for name, text in (scene.assets or {}).items():
        try:
            assets[name] = base64.b64decode(text, validate=True)
        except (binascii.Error, ValueError) as exc:
            raise InvalidGraspError(f"is not base64 ({exc})", field=f"scene.assets.{name}") from exc
    return SceneSpec(mjcf=scene.mjcf, object=scene.object, assets=assets, qpos=scene.qpos, keyframe=scene.keyframe,
                     margin=scene.margin)


def to_options(request: GraspRequest, time_limit: float):
    """The solver's OptimizeOptions from a request's options."""
    o = request.options
    return OptimizeOptions(
        objective=Objective(o.objective), friction_cone=FrictionCone(o.friction_cone), pyramid_edges=o.pyramid_edges,
        min_normal_force=o.min_normal_force, max_normal_force=o.max_normal_force,
        min_friction_margin=o.min_friction_margin,
        torque_limits=None if o.torque_limits is None else tuple(o.torque_limits),
        uncontrollable_internal=None if o.uncontrollable_internal is None else tuple(o.uncontrollable_internal),
        solver=o.solver, time_limit=time_limit)


def to_quality_options(request: GraspRequest, time_limit: float):
    """The solver's QualityOptions from options.quality (and the request's torque limits and fh2 nominal)."""
    o = request.options
    q = o.quality
    return QualityOptions(
        torque_scale=None if q is None else q.torque_scale, cone_edges=8 if q is None else q.cone_edges,
        max_normal_force=1.0 if q is None else q.max_normal_force,
        task_wrenches=() if q is None else tuple(tuple(w) for w in q.task_wrenches),
        torque_limits=None if o.torque_limits is None else tuple(o.torque_limits),
        uncontrollable_internal=None if o.uncontrollable_internal is None else tuple(o.uncontrollable_internal),
        time_limit=time_limit)


def to_grasp(request: GraspRequest) -> Grasp:
    """The validated :class:`Grasp` of a request (``build_grasp(grasp_spec(request))``)."""
    return build_grasp(grasp_spec(request))


def to_metric(request: GraspRequest) -> Metric:
    """The metric of a request's analysis (``metric_of(grasp_spec(request))``)."""
    return metric_of(grasp_spec(request))
