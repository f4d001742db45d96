"""Writes three_finger.urdf and three_finger.xml (MJCF): the paper's Fig. 2 hand (schemas.examples.fig2_dexterous)
with every link frame aligned with the world at q = 0, so both models equal the joint-chain form there.

Run once: python -m tests.data.make_hand_models (the files are committed)."""

from pathlib import Path

from graspforce.schemas.examples import fig2_dexterous

HERE = Path(__file__).parent


def _v(x):
    return " ".join(f"{c:.12g}" for c in x)


def main() -> None:
    doc = fig2_dexterous()
    urdf = ['<?xml version="1.0"?>', '<robot name="three_finger">', '  <link name="palm"/>']
    mjcf = ['<mujoco model="three_finger">', "  <worldbody>", '    <body name="palm">']
    for finger in doc["hand"]["fingers"]:
        name = finger["name"]
        parent, previous_point = "palm", [0.0, 0.0, 0.0]
        depth = 3
        for k, joint in enumerate(finger["joints"], start=1):
            link = f"{name}_link{k}"
            offset = [a - b for a, b in zip(joint["point"], previous_point)]
            urdf += [f'  <link name="{link}"/>',
                     f'  <joint name="{joint["name"]}" type="revolute">',
                     f'    <parent link="{parent}"/><child link="{link}"/>',
                     f'    <origin xyz="{_v(offset)}" rpy="0 0 0"/><axis xyz="{_v(joint["axis"])}"/>',
                     '    <limit lower="-3" upper="3" effort="5" velocity="5"/>',
                     "  </joint>"]
            mjcf += ["  " * depth + f'<body name="{link}" pos="{_v(offset)}">',
                     "  " * depth + f'  <joint name="{joint["name"]}" type="hinge" axis="{_v(joint["axis"])}" pos="0 0 0"/>']
            depth += 1
            parent, previous_point = link, joint["point"]
        for _ in finger["joints"]:
            depth -= 1
            mjcf.append("  " * depth + "</body>")
    urdf.append("</robot>")
    mjcf += ["    </body>", "  </worldbody>", "</mujoco>"]
    (HERE / "three_finger.urdf").write_text("\n".join(urdf) + "\n")
    (HERE / "three_finger.xml").write_text("\n".join(mjcf) + "\n")


if __name__ == "__main__":
    main()
