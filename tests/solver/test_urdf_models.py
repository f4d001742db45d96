"""URDF hands: J against an independent forward kinematics written here from the URDF specification (origin xyz/rpy,
axis, revolute/continuous/prismatic/fixed) and finite differences, on a four-finger hand with the structures public
URDF hands use: fixed mounts, a continuous joint, a prismatic thumb, a mimic coupling, joints not in name order."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from tests.helpers import grasp_of, random_rotation, rotation_log  # noqa: E402


def _hand() -> str:
    joints, links = [], ['<link name="palm"/>', '<link name="mount"/>']
    joints.append('<joint name="wrist_mount" type="fixed"><parent link="palm"/><child link="mount"/>'
                  '<origin xyz="0 0 0.02" rpy="0.1 0 -0.2"/></joint>')
    for k, (x, yaw) in enumerate(((0.045, 0.1), (0.0, 0.0), (-0.045, -0.1))):
        parent = "mount"
        for j, (name, kind, xyz, rpy, axis) in enumerate((
                (f"f{k}_spread", "revolute", f"{x} 0.095 0", f"0 0 {yaw}", "0 0 1"),
                (f"f{k}_base", "revolute", "0 0.016 0", "0 0 0", "1 0 0"),
                (f"f{k}_mid", "continuous" if k == 1 else "revolute", "0 0.054 0", "0.05 0 0", "1 0 0"),
                (f"f{k}_tip", "revolute", "0 0.038 0", "0 0 0", "1 0 0"))):
            link = f"f{k}_l{j}"
            links.append(f'<link name="{link}"/>')
            limit = '' if kind == "continuous" else '<limit lower="-0.5" upper="1.7" effort="1" velocity="1"/>'
            mimic = f'<mimic joint="f{k}_mid" multiplier="0.7" offset="0.05"/>' if j == 3 and k != 1 else ""
            joints.append(f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{link}"/>'
                          f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>{limit}{mimic}</joint>')
            parent = link
        links.append(f'<link name="f{k}_pad"/>')
        joints.append(f'<joint name="f{k}_pad_mount" type="fixed"><parent link="{parent}"/><child link="f{k}_pad"/>'
                      '<origin xyz="0 0.02 0.005" rpy="0 0.3 0"/></joint>')
    links += ['<link name="th_slider"/>', '<link name="th_tip"/>']
    joints.append('<joint name="th_slide" type="prismatic"><parent link="palm"/><child link="th_slider"/>'
                  '<origin xyz="0.06 0.01 -0.01" rpy="0 1.2 0.4"/><axis xyz="0 0.6 0.8"/>'
                  '<limit lower="0" upper="0.05" effort="1" velocity="1"/></joint>')
    joints.append('<joint name="th_flex" type="revolute"><parent link="th_slider"/><child link="th_tip"/>'
                  '<origin xyz="0 0 0.04" rpy="0.2 0 0"/><axis xyz="1 0 0"/>'
                  '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>')
    return '<?xml version="1.0"?>\n<robot name="four_finger">\n' + "\n".join(links + joints) + "\n</robot>\n"


def _rpy(r, p, y):
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _axis_angle(axis, angle):
    a = axis / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def forward_kinematics(urdf: str, q: dict[str, float]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """World placement (R, p) of every link, from the URDF's joints, independently of any robotics library."""
    root = ET.fromstring(urdf)
    children = {}
    for joint in root.iter("joint"):
        children.setdefault(joint.find("parent").get("link"), []).append(joint)
    placements = {"palm": (np.eye(3), np.zeros(3))}
    stack = ["palm"]
    while stack:
        parent = stack.pop()
        R0, p0 = placements[parent]
        for joint in children.get(parent, []):
            origin = joint.find("origin")
            xyz = np.array([float(v) for v in origin.get("xyz", "0 0 0").split()])
            rpy = [float(v) for v in origin.get("rpy", "0 0 0").split()]
            R, p = R0 @ _rpy(*rpy), p0 + R0 @ xyz
            kind = joint.get("type")
            if kind != "fixed":
                axis = np.array([float(v) for v in joint.find("axis").get("xyz").split()])
                value = q.get(joint.get("name"), 0.0)
                if kind == "prismatic":
                    p = p + R @ (axis / np.linalg.norm(axis)) * value
                else:
                    R = R @ _axis_angle(axis, value)
            child = joint.find("child").get("link")
            placements[child] = (R, p)
            stack.append(child)
    return placements



@pytest.mark.parametrize("seed", range(3))
def test_four_finger_urdf_matches_independent_kinematics(seed):
    urdf = _hand()
    rng = np.random.default_rng(seed)
    free_joints = [f"f{k}_{j}" for k in range(3) for j in ("spread", "base", "mid")] + ["f1_tip", "th_slide", "th_flex"]
    q = {name: float(rng.uniform(0.0, 0.04 if name == "th_slide" else 1.0)) for name in free_joints}
    mimic = {f"f{k}_tip": (f"f{k}_mid", 0.7, 0.05) for k in (0, 2)}
    full = dict(q, **{name: m * q[master] + off for name, (master, m, off) in mimic.items()})
    R_base, p_base = random_rotation(rng), rng.normal(0, 0.1, 3)
    links = ["f0_pad", "f1_pad", "f2_l2", "th_tip", "mount"]
    models = ["soft_finger", "point_friction", "line", "point_friction", "plane"]
    placements = forward_kinematics(urdf, full)
    contacts, local = [], []
    for link, kind in zip(links, models):
        R, p = placements[link]
        offset = rng.normal(0, 0.01, 3)
        local.append(offset)
        c = {"model": kind, "link": link, "position": list(R_base @ (p + R @ offset) + p_base), "mu": 0.6,
             "normal": list(rng.normal(size=3)), "direction": list(rng.normal(size=3))}
        c.update({"soft_finger": {"torsion": 0.004}, "line": {"length": 0.02}, "plane": {"half_extents": [0.02, 0.01]}}
                 .get(kind, {}))
        contacts.append(c)
    doc = {"hand": {"urdf": urdf}, "joint_positions": q, "contacts": contacts,
           "base_pose": {"position": list(p_base), "rotation": R_base.tolist()}, "object": {"origin": [0.01, 0.02, 0.03]}}
    grasp = grasp_of(doc)
    order = [j.get("name") for j in ET.fromstring(urdf).iter("joint") if j.get("type") != "fixed"]
    assert list(grasp.joint_names) == order
    # J by central differences of the independent forward kinematics, joint by joint (mimic joints moved alone)
    h = 1e-6
    J_fd = np.zeros((grasp.n, grasp.m))
    for col, name in enumerate(grasp.joint_names):
        plus, minus = dict(full), dict(full)
        plus[name] += h
        minus[name] -= h
        Pp, Pm = forward_kinematics(urdf, plus), forward_kinematics(urdf, minus)
        for c, s, link, offset in zip(grasp.contacts, grasp.contact_slices, links, local):
            (Rp, tp), (Rm, tm) = Pp[link], Pm[link]
            velocity = R_base @ ((tp + Rp @ offset) - (tm + Rm @ offset)) / (2 * h)
            omega = R_base @ rotation_log(Rp @ Rm.T) / (2 * h)
            forces, moments = c.component_axes()
            J_fd[s.start:s.start + len(forces), col] = forces @ velocity
            J_fd[s.start + len(forces):s.stop, col] = moments @ omega
    np.testing.assert_allclose(grasp.J, J_fd, atol=1e-8)
    f = rng.normal(size=grasp.n)
    np.testing.assert_allclose(grasp.J.T @ f, J_fd.T @ f, atol=1e-7)
    # the two mimic joints are coupled to their masters: S has 14 - 2 actuators
    S = grasp.couplings.S
    assert S.shape == (14, 12)
    for name, (master, multiplier, _) in mimic.items():
        i, k = grasp.joint_names.index(name), grasp.couplings.actuator_names.index(master)
        assert S[i, k] == pytest.approx(multiplier)
