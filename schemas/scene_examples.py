"""Example MuJoCo scenes, written for graspforce: each holds a hand, an object with a free joint and what else the
object touches. Used as OpenAPI and viewer examples and by the tests (MuJoCo's own physics holds the object with
the torques graspforce returns).

    jaw_box            a parallel-jaw gripper (two slide joints) holding a box by its sides (condim 3)
    three_finger_ball  a three-finger hinge hand holding a ball by soft fingertips (condim 4)
    finger_on_table    a box lying on a table, pressed by one sliding finger (the table contact is palm-like)
    rolling_pad        a ball on a table pressed by a pad, condim 6 (soft_rolling) contacts

Every contact starts with the geoms 0.1 mm into each other, so MuJoCo reports it at the model's reference
configuration; contacts are soft (solref 0.005 s), the friction cones elliptic as graspforce's exact cones, and
joints carry a rotor inertia (armature 0.001), without which light fingers under constant torques oscillate off the
object in MuJoCo's soft contacts.
"""

from __future__ import annotations

import math
from typing import Any

#: Penetration of every example contact at the reference configuration [m].
DEPTH = 1e-4

_HEADER = """<mujoco model="{name}">
  <option cone="elliptic" timestep="0.002"/>
  <default><joint armature="0.001"/><geom solref="0.005 1" friction="{friction}" condim="{condim}"/></default>
  <worldbody>"""
_FOOTER = """  </worldbody>
</mujoco>"""


def jaw_box_mjcf() -> str:
    """Pads 1 cm thick, 3 cm square, on slide joints along +x and -x; a 6 x 4 x 4 cm box of 0.1 kg between them."""
    half = 0.03 - DEPTH  # pad faces 0.1 mm inside the box's x faces
    return "\n".join([_HEADER.format(name="jaw_box", friction="0.8 0.005 0.0001", condim=3), f"""
    <body name="base" pos="0 0 0.1">
      <geom name="base" type="box" size="0.06 0.01 0.01" pos="0 0 0.05" mass="0.5"/>
      <body name="left" pos="{-half:.6f} 0 0">
        <joint name="left_slide" type="slide" axis="1 0 0" range="-0.05 0.05"/>
        <geom name="left_pad" type="box" size="0.005 0.015 0.015" pos="-0.005 0 0" mass="0.05"/>
      </body>
      <body name="right" pos="{half:.6f} 0 0">
        <joint name="right_slide" type="slide" axis="-1 0 0" range="-0.05 0.05"/>
        <geom name="right_pad" type="box" size="0.005 0.015 0.015" pos="0.005 0 0" mass="0.05"/>
      </body>
    </body>
    <body name="box" pos="0 0 0.1">
      <freejoint name="box_free"/>
      <geom name="box" type="box" size="0.03 0.02 0.02" mass="0.1"/>
    </body>""", _FOOTER])


def three_finger_ball_mjcf() -> str:
    """A 3 cm ball of 0.05 kg; three fingers at 120 degrees, each a hinge about its tangent 6 cm below the ball's
    equator and a link up to a 1 cm fingertip sphere touching the equator: the fingertips close radially."""
    ball, tip, height = 0.03, 0.01, 0.06
    fingers = []
    fmt = lambda v: " ".join(f"{x:.6f}" for x in v)  # noqa: E731
    for i, angle in enumerate((90.0, 210.0, 330.0)):
        a = math.radians(angle)
        reach = ball + tip - DEPTH
        base = (reach * math.cos(a), reach * math.sin(a), -height)
        axis = (-math.sin(a), math.cos(a), 0.0)
        fingers.append(f"""
      <body name="f{i}" pos="{fmt(base)}">
        <joint name="f{i}_hinge" type="hinge" axis="{fmt(axis)}" range="-0.5 0.5"/>
        <geom name="f{i}_link" type="capsule" size="0.004" fromto="0 0 0 0 0 {height - 1.5 * tip:.6f}" mass="0.02"/>
        <geom name="f{i}_tip" type="sphere" size="{tip}" pos="0 0 {height:.6f}" mass="0.005"/>
      </body>""")
    return "\n".join([_HEADER.format(name="three_finger_ball", friction="0.9 0.005 0.0001", condim=4),
                      '    <body name="palm" pos="0 0 0">' + "".join(fingers) + "\n    </body>", f"""
    <body name="ball" pos="0 0 0">
      <freejoint name="ball_free"/>
      <geom name="ball" type="sphere" size="{ball}" mass="0.05"/>
    </body>""", _FOOTER])


def _pressed_on_table(name: str, friction: str, condim: int, thing: str, thing_geom: str, height: float,
                      presser: str, presser_geom: str) -> str:
    """A body ``thing`` (``height`` [m] tall, a free joint) on a table top at z = 0, and ``presser`` on a vertical
    slide joint resting on it from above, each 0.1 mm into what it touches."""
    return "\n".join([_HEADER.format(name=name, friction=friction, condim=condim), f"""
    <geom name="table" type="box" size="0.3 0.3 0.02" pos="0 0 -0.02"/>
    <body name="{thing}" pos="0 0 {height / 2 - DEPTH:.6f}">
      <freejoint name="{thing}_free"/>
      {thing_geom}
    </body>
    <body name="{presser}" pos="0 0 {height - 2 * DEPTH:.6f}">
      <joint name="press" type="slide" axis="0 0 -1" range="-0.05 0.05"/>
      {presser_geom}
    </body>""", _FOOTER])


def finger_on_table_mjcf() -> str:
    """A 4 cm cube of 0.2 kg on a table top at z = 0, pressed from above by a finger on a vertical slide joint."""
    return _pressed_on_table("finger_on_table", "0.7 0.005 0.0001", 3, "box",
                             '<geom name="box" type="box" size="0.02 0.02 0.02" mass="0.2"/>', 0.04, "finger",
                             '<geom name="fingertip" type="sphere" size="0.008" pos="0 0 0.008" mass="0.02"/>')


def rolling_pad_mjcf() -> str:
    """A 2.5 cm ball of 0.05 kg on a table, pressed from above by a flat pad on a vertical slide joint; condim 6."""
    return _pressed_on_table("rolling_pad", "0.8 0.01 0.002", 6, "ball",
                             '<geom name="ball" type="sphere" size="0.025" mass="0.05"/>', 0.05, "pad",
                             '<geom name="pad" type="box" size="0.02 0.02 0.003" pos="0 0 0.003" mass="0.02"/>')


def _scene_request(mjcf: str, body: str, options: dict[str, Any]) -> dict[str, Any]:
    return {"scene": {"mjcf": mjcf, "object": body}, "options": options}


def jaw_box() -> dict[str, Any]:
    """A parallel-jaw gripper holding a box (MuJoCo scene, condim 3)."""
    return _scene_request(jaw_box_mjcf(), "box", {"objective": "min_force", "min_friction_margin": 0.1})


def three_finger_ball() -> dict[str, Any]:
    """A three-finger hinge hand holding a ball (MuJoCo scene, condim 4)."""
    return _scene_request(three_finger_ball_mjcf(), "ball", {"objective": "min_torque", "min_friction_margin": 0.05})


def finger_on_table() -> dict[str, Any]:
    """A box on a table pressed by one finger (MuJoCo scene; the table is palm-like)."""
    return _scene_request(finger_on_table_mjcf(), "box", {"objective": "min_force", "min_normal_force": 0.5})


def rolling_pad() -> dict[str, Any]:
    """A ball under a pad, condim 6 contacts (MuJoCo scene, soft_rolling)."""
    return _scene_request(rolling_pad_mjcf(), "ball", {"objective": "min_force", "min_normal_force": 0.5})


SCENE_EXAMPLES = {"jaw_box": jaw_box, "three_finger_ball": three_finger_ball, "finger_on_table": finger_on_table,
                  "rolling_pad": rolling_pad}
