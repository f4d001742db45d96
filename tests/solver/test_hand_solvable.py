"""Grasps whose subspaces can be worked out by hand."""

import numpy as np
import pytest

from graspforce.solver.errors import InvalidGraspError
from tests.helpers import analysis_of, assert_close


def _three_joint_finger(name, base, u):
    """A spatial 3R finger standing off the object along unit u (first joint about z)."""
    u = np.asarray(u, dtype=float)
    t = np.cross([0.0, 0.0, 1.0], u)
    base = np.asarray(base, dtype=float)
    return {"name": name, "joints": [
        {"name": f"{name}1", "type": "revolute", "axis": [0, 0, 1], "point": list(base)},
        {"name": f"{name}2", "type": "revolute", "axis": list(t), "point": list(base)},
        {"name": f"{name}3", "type": "revolute", "axis": list(t), "point": list(base - 0.04 * u + [0, 0, 0.04])},
    ]}


def test_two_antipodal_hard_fingers():
    """Squeezing along the line through both contacts is the one internal force; spin about it is free."""
    r = 0.05
    doc = {"hand": {"fingers": [_three_joint_finger("a", [0.13, 0, -0.06], [1, 0, 0]),
                                _three_joint_finger("b", [-0.13, 0, -0.06], [-1, 0, 0])]},
           "contacts": [
               {"name": "a", "model": "point_friction", "position": [r, 0, 0], "normal": [-1, 0, 0], "direction": [0, 1, 0], "mu": 0.5, "finger": "a"},
               {"name": "b", "model": "point_friction", "position": [-r, 0, 0], "normal": [1, 0, 0], "direction": [0, 1, 0], "mu": 0.5, "finger": "b"}]}
    a = analysis_of(doc)
    assert (a.rank_W, a.indeterminacy) == (5, 1)
    assert a.classes["indeterminate"] and a.classes["graspable"]
    internal = np.hstack((a.bases["controllable_internal"], a.bases["uncontrollable_internal"]))
    assert internal.shape == (6, 1)
    squeeze = np.array([1, 0, 0, 1, 0, 0]) / np.sqrt(2)
    assert_close(abs(float(internal[:, 0] @ squeeze)), 1.0, what="internal force is the squeeze")
    assert a.dims["controllable_internal"] == 1  # both fingers can push: the squeeze is controllable


def test_single_frictionless_palm_contact():
    """One frictionless contact on the palm: its one force is passive; nothing is controllable."""
    doc = {"contacts": [{"model": "point_frictionless", "position": [0, 0, -0.02], "normal": [0, 0, 1]}]}
    a = analysis_of(doc)
    assert (a.n, a.m, a.rank_W, a.rank_J, a.rank_A) == (1, 0, 1, 0, 1)
    assert a.dims == {"active": 0, "passive": 1, "controllable_internal": 0, "uncontrollable_internal": 0}
    assert a.connectivity == 5 and a.grasp_type.value == "intermediate"
    assert_close(abs(a.bases["passive"][0, 0]), 1.0)
    assert a.classes == {"redundant": False, "indeterminate": True, "graspable": False, "defective": True}


def test_single_frictionless_contact_pushed_by_a_prismatic_joint():
    """A prismatic joint along the normal makes the one force active (Nc = 6)."""
    doc = {"hand": {"fingers": [{"name": "f", "joints": [{"name": "slide", "type": "prismatic", "axis": [0, 0, 2]}]}]},
           "contacts": [{"model": "point_frictionless", "position": [0, 0, -0.02], "normal": [0, 0, 1], "finger": "f"}]}
    a = analysis_of(doc)
    assert a.dims["active"] == 1 and a.connectivity == 6
    assert_close(a.grasp.J, [[1.0]])


def test_three_collinear_contacts_leave_rotation_about_their_line_free():
    """Hard fingers on the x axis: every force line meets the x axis, so mx is never produced."""
    contacts = [{"model": "point_friction", "position": [x, 0, 0], "normal": [0, 0, 1], "direction": [1, 0, 0], "mu": 0.4}
                for x in (-0.05, 0.0, 0.05)]
    a = analysis_of({"contacts": contacts})
    assert a.rank_W == 5 and a.indeterminacy == 1
    assert np.linalg.norm(a.grasp.W[3]) < 1e-15  # the mx row is zero
    # palm-only: nothing is controllable, everything passive or uncontrollable internal
    assert a.dims == {"active": 0, "passive": 5, "controllable_internal": 0, "uncontrollable_internal": 4}
    assert a.grasp_type.value == "intermediate" and a.connectivity == 1


def test_planar_finger_redundant_under_line_contact():
    """A planar 3R finger (axes along z) under a line contact along z: only the two in-plane velocities of
    the contact are constrained, so one joint motion is redundant (Nr = 1)."""
    joints = [{"name": f"q{k}", "type": "revolute", "axis": [0, 0, 1], "point": [0.1 - 0.03 * k, -0.05, 0]} for k in range(3)]
    doc = {"hand": {"fingers": [{"name": "f", "joints": joints}]},
           "contacts": [{"model": "line", "position": [0.0, -0.02, 0], "normal": [0, 1, 0], "direction": [0, 0, 1],
                         "length": 0.02, "mu": 0.5, "finger": "f"}]}
    a = analysis_of(doc)
    assert (a.rank_J, a.redundancy) == (2, 1)
    assert a.classes["redundant"]
    J = a.grasp.J
    # rows ft1 (along z), mn (about n, in plane), mb (about t2, in plane) are zero for planar motion
    assert np.linalg.norm(J[[1, 3, 4]]) < 1e-15
    # the self-motion: the cross product of the two non-zero rows is in N(J)
    self_motion = np.cross(J[0], J[2])
    assert np.linalg.norm(J @ self_motion) < 1e-12 * np.linalg.norm(self_motion)


def test_palm_only_full_rank_is_power():
    """Four hard fingers on the palm: nothing moves, so the grasp is power with every force passive or
    uncontrollable internal."""
    pts = [[0.03, 0.03, 0], [-0.03, 0.03, 0], [0.03, -0.03, 0], [-0.03, -0.03, 0.01]]
    contacts = [{"model": "point_friction", "position": p, "normal": [0, 0, 1], "mu": 0.5} for p in pts]
    a = analysis_of({"contacts": contacts})
    assert a.rank_W == 6 and a.grasp_type.value == "power" and a.connectivity == 0
    assert a.dims == {"active": 0, "passive": 6, "controllable_internal": 0, "uncontrollable_internal": 6}


def test_soft_finger_moment_column_and_torsion():
    """A soft finger adds a moment about the normal: W column [0; n], J row n . omega."""
    doc = {"hand": {"fingers": [{"name": "f", "joints": [{"name": "spin", "type": "revolute", "axis": [0, 0, 1], "point": [0, 0, -1]}]}]},
           "contacts": [{"model": "soft_finger", "position": [0, 0, -0.02], "normal": [0, 0, 1], "mu": 0.5, "torsion": 0.005, "finger": "f"}]}
    a = analysis_of(doc)
    assert_close(a.grasp.W[:, 3], [0, 0, 0, 0, 0, 1])
    assert_close(a.grasp.J[:, 0], [0, 0, 0, 1])  # spinning about the normal: only the torsion row sees it


def test_bad_geometry_names_the_field():
    with pytest.raises(InvalidGraspError) as e:
        analysis_of({"contacts": [{"model": "point_friction", "position": [0, 0, 0], "normal": [0, 0, 1],
                                   "direction": [0, 0, 3], "mu": 0.5}]})
    assert e.value.field == "contacts[0].direction"
    with pytest.raises(InvalidGraspError) as e:
        analysis_of({"hand": {"fingers": [{"name": "f", "joints": [{"name": "j", "type": "prismatic", "axis": [1, 0, 0]}]}]},
                     "contacts": [{"model": "point_frictionless", "position": [0, 0, 0], "normal": [0, 0, 1], "finger": "f", "link": 2}]})
    assert e.value.field == "contacts[0].link"
