"""The compliance model (contact and joint stiffness) against independent statements of it.

- a finite-difference quasi-static model: the object moved by an exact small rigid motion, contact deformations
  read off the geometry, joint deflections solved from the torque balance;
- an independent cvxpy solve of the least-elastic-energy force response;
- SynGrasp's SGgraspStiffness formula on a world-frame, SynGrasp-style three-finger hand written here;
- the sign rule: an object pushed into a finger raises that finger's normal force.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

from graspforce.schemas.examples import PAPER_GRASPS, fingertip_grasp
from graspforce.solver import analyze
from graspforce.solver.compliance import solve_compliance
from graspforce.solver.metric import Metric
from tests.helpers import grasp_of


def _rotation(omega: np.ndarray) -> np.ndarray:
    """Rodrigues: the exact rotation by the vector omega [rad]."""
    angle = np.linalg.norm(omega)
    if angle == 0.0:
        return np.eye(3)
    k = omega / angle
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def _object_deformation(grasp, origin: np.ndarray, du: np.ndarray) -> np.ndarray:
    """Per component, the object's motion along the constraint direction (force rows: displacement of the contact
    point, moment rows: rotation), for the exact rigid motion x -> R(omega) (x - o) + o + v."""
    v, omega = du[:3], du[3:]
    R = _rotation(omega)
    out = np.zeros(grasp.n)
    for c, s in zip(grasp.contacts, grasp.contact_slices):
        p = c.position
        displacement = R @ (p - origin) + origin + v - p
        forces, moments = c.component_axes()
        k = forces.shape[0]
        out[s.start:s.start + k] = forces @ displacement
        out[s.start + k:s.stop] = moments @ omega
    return out


def _quasi_static_forces(grasp, origin, du, K, Kq):
    """Contact forces after the object moves by du with the joint references held: f = K (J dq - delta) with the
    compliant joints deflecting so that J^T f + Kq dq = 0 (rigid joints: Kq = inf, dq = 0)."""
    delta = _object_deformation(grasp, origin, du)
    J = grasp.J
    soft = np.flatnonzero(np.isfinite(Kq))
    Js = J[:, soft]
    dq = np.linalg.solve(np.diag(Kq[soft]) + Js.T @ (K[:, None] * Js), Js.T @ (K * delta)) if soft.size else np.zeros(0)
    return K * (Js @ dq - delta)


CASES = {
    "fig2_rigid": (lambda: PAPER_GRASPS["fig2_dexterous"](), False),
    "fig2_compliant_joints": (lambda: PAPER_GRASPS["fig2_dexterous"](), True),
    "fig3_lines": (lambda: PAPER_GRASPS["fig3_intermediate"](), True),
    "soft_and_plane": (lambda: fingertip_grasp(4, models=["soft_finger", "plane", "point_friction", "line"]), True),
}


def _case(name):
    make, compliant_joints = CASES[name]
    doc = make()
    grasp = grasp_of(doc)
    rng = np.random.default_rng(sum(map(ord, name)))
    K = np.empty(grasp.n)
    for s in grasp.contact_slices:  # [N/m] force rows, [N·m/rad] moment rows
        K[s.start:s.stop] = np.where(np.arange(s.size) < 3, rng.uniform(500, 5000, s.size), rng.uniform(0.05, 0.5, s.size))
    Kq = np.full(grasp.m, np.inf)
    if compliant_joints:
        Kq[::2] = rng.uniform(1.0, 20.0, Kq[::2].size)  # every other joint compliant, the rest rigid
    analysis = analyze(grasp, metric=Metric.from_stiffness(K))
    joint_compliance = np.where(np.isfinite(Kq), 1.0 / Kq, 0.0)
    return doc, grasp, analysis, K, Kq, joint_compliance


@pytest.mark.parametrize("name", sorted(CASES))
def test_grasp_stiffness_is_the_finite_difference_of_the_quasi_static_model(name):
    doc, grasp, analysis, K, Kq, cq = _case(name)
    origin = np.asarray(doc.get("object", {}).get("origin", [0, 0, 0]), dtype=float)
    solution = solve_compliance(analysis, np.zeros(6), cq)
    Kg = solution.grasp_stiffness
    np.testing.assert_allclose(Kg, Kg.T, atol=1e-12 * np.abs(Kg).max())
    assert np.linalg.eigvalsh(Kg).min() >= -1e-9 * np.abs(Kg).max()
    h = 1e-7
    fd = np.zeros((6, 6))
    for i in range(6):
        e = np.zeros(6)
        e[i] = h
        w_plus = -grasp.W @ _quasi_static_forces(grasp, origin, e, K, Kq)  # the load that holds the object there
        w_minus = -grasp.W @ _quasi_static_forces(grasp, origin, -e, K, Kq)
        fd[:, i] = (w_plus - w_minus) / (2 * h)
    np.testing.assert_allclose(Kg, fd, rtol=1e-5, atol=1e-6 * np.abs(Kg).max())


@pytest.mark.parametrize("name", sorted(CASES))
def test_load_response_balances_the_load_with_least_elastic_energy(name):
    doc, grasp, analysis, K, Kq, cq = _case(name)
    w = np.array([0.3, -1.2, -4.0, 0.02, 0.05, -0.01])
    sol = solve_compliance(analysis, w, cq)
    W = grasp.W
    du, df, Keq = sol.object_displacement, sol.load_response, sol.equivalent_stiffness
    np.testing.assert_allclose(W @ df + w, 0.0, atol=1e-9 * np.linalg.norm(w))
    np.testing.assert_allclose(df, -Keq @ (W.T @ du), atol=1e-10 * np.abs(df).max())
    np.testing.assert_allclose(sol.grasp_stiffness @ du, w, atol=1e-8 * np.linalg.norm(w))
    # independent: minimize df^T Keq^-1 df s.t. W df + w = 0, Keq^-1 = C + J Kq^-1 J^T written out here
    Keq_inv = np.diag(1.0 / K) + grasp.J @ np.diag(cq) @ grasp.J.T
    x = cp.Variable(grasp.n)
    cp.Problem(cp.Minimize(cp.quad_form(x, cp.psd_wrap(Keq_inv))), [W @ x + w == 0]).solve(solver="CLARABEL")
    np.testing.assert_allclose(df, x.value, atol=1e-6 * np.abs(df).max())
    # the split of the response sums to it
    parts = sol.load_response_components.as_dict()
    np.testing.assert_allclose(sum(parts.values()), df, atol=1e-10 * np.abs(df).max())


def test_object_pushed_into_a_finger_raises_its_normal_force():
    doc, grasp, analysis, K, Kq, cq = _case("fig2_compliant_joints")
    sol = solve_compliance(analysis, np.zeros(6), cq)
    for c, s in zip(grasp.contacts, grasp.contact_slices):
        du = np.concatenate((-1e-4 * c.normal, np.zeros(3)))  # the object moves towards this finger
        df = -sol.equivalent_stiffness @ (grasp.W.T @ du)
        assert df[s.start] > 0, c.name


def test_flat_grasp_has_no_displacement():
    """Two antipodal hard fingers: rank W = 5 (rotation about their line is free): Kg singular, du null."""
    doc = {"hand": {"fingers": [
        {"name": "a", "joints": [{"name": "a1", "type": "prismatic", "axis": [1, 0, 0]}]},
        {"name": "b", "joints": [{"name": "b1", "type": "prismatic", "axis": [-1, 0, 0]}]}]},
        "contacts": [
            {"name": "ca", "model": "point_friction", "position": [-0.05, 0, 0], "normal": [1, 0, 0], "mu": 0.5, "finger": "a"},
            {"name": "cb", "model": "point_friction", "position": [0.05, 0, 0], "normal": [-1, 0, 0], "mu": 0.5, "finger": "b"}]}
    grasp = grasp_of(doc)
    sol = solve_compliance(analyze(grasp, metric=Metric.from_stiffness(np.full(6, 1e3))), np.array([0, 0, -1.0, 0, 0, 0]))
    assert sol.object_displacement is None and sol.load_response is None and "rank W = 5" in sol.message
    assert np.linalg.matrix_rank(sol.grasp_stiffness, tol=1e-9 * np.abs(sol.grasp_stiffness).max()) == 5


def _syngrasp_hand():
    """A SynGrasp-style hand: three 3R fingers reaching a sphere, each joint a revolute axis through a point, written
    as SynGrasp writes G and J (world-frame contact forces, G_i = [I; S(c_i - o)], J_i rows = joint velocities of the
    contact point), beside the same hand as a graspforce request."""
    fingers, contacts = [], []
    world_points, world_joints = [], []
    for i, angle in enumerate((0.0, 120.0, 240.0)):
        a = np.radians(angle)
        u = np.array([np.cos(a), np.sin(a), 0.0])
        t = np.array([-np.sin(a), np.cos(a), 0.0])
        p = 0.04 * u + np.array([0.0, 0.0, 0.01 * i])
        joints = [(np.array([0, 0, 1.0]), p + 0.09 * u - [0, 0, 0.05]), (t, p + 0.09 * u - [0, 0, 0.05]), (t, p + 0.045 * u)]
        fingers.append({"name": f"F{i}", "joints": [{"name": f"F{i}_q{k}", "type": "revolute", "axis": list(ax),
                                                     "point": list(pt)} for k, (ax, pt) in enumerate(joints)]})
        contacts.append({"name": f"c{i}", "model": "point_friction", "position": list(p), "normal": list(-u), "mu": 0.7,
                         "finger": f"F{i}", "link": 3, "stiffness": [800.0 * (i + 1)] * 3})
        world_points.append(p)
        world_joints.append(joints)
    G = np.zeros((6, 9))
    Jw = np.zeros((9, 9))
    for i, (p, joints) in enumerate(zip(world_points, world_joints)):
        G[:3, 3 * i:3 * i + 3] = np.eye(3)
        G[3:, 3 * i:3 * i + 3] = np.array([[0, -p[2], p[1]], [p[2], 0, -p[0]], [-p[1], p[0], 0]])
        for k, (axis, point) in enumerate(joints):
            Jw[3 * i:3 * i + 3, 3 * i + k] = np.cross(axis, p - point)
    Kc = np.diag(np.repeat([800.0, 1600.0, 2400.0], 3))
    return {"hand": {"fingers": fingers}, "contacts": contacts}, G, Jw, Kc


def test_grasp_stiffness_matches_syngrasp_formula():
    """SGgraspStiffness: Kceq = (Kc^-1 + J Kq^-1 J^T)^-1, Kg = G Kceq G^T; isotropic contact stiffness per contact,
    so the world-frame G of SynGrasp and graspforce's contact-frame W give the same Kg."""
    doc, G, Jw, Kc = _syngrasp_hand()
    kq = np.array([2.0, 5.0, 3.0] * 3)
    doc["joint_stiffness"] = {f"F{i}_q{k}": float(kq[3 * i + k]) for i in range(3) for k in range(3)}
    Kceq = np.linalg.inv(np.linalg.inv(Kc) + Jw @ np.diag(1.0 / kq) @ Jw.T)
    Kg_syngrasp = G @ Kceq @ G.T
    from graspforce.app.config import Settings
    from graspforce.app.services import answer_request
    from graspforce.schemas.requests import AnalyzeRequest
    out = answer_request("analyze", AnalyzeRequest.model_validate(doc), Settings())
    assert out["metric"] == "compliance"
    np.testing.assert_allclose(out["compliance"]["grasp_stiffness"], Kg_syngrasp, rtol=1e-9,
                               atol=1e-9 * np.abs(Kg_syngrasp).max())
