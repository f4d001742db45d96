<mujoco model="three_finger">
  <worldbody>
    <body name="palm">
      <body name="index_link1" pos="0 0.11 -0.06">
        <joint name="index_abd" type="hinge" axis="0 0 1" pos="0 0 0"/>
        <body name="index_link2" pos="0 0 0">
          <joint name="index_mcp" type="hinge" axis="-1 0 0" pos="0 0 0"/>
          <body name="index_link3" pos="0 -0.04 0.04">
            <joint name="index_pip" type="hinge" axis="-1 0 0" pos="0 0 0"/>
          </body>
        </body>
      </body>
      <body name="middle_link1" pos="-0.095262794416 -0.055 -0.06">
        <joint name="middle_abd" type="hinge" axis="0 0 1" pos="0 0 0"/>
        <body name="middle_link2" pos="0 0 0">
          <joint name="middle_mcp" type="hinge" axis="0.5 -0.866025403784 0" pos="0 0 0"/>
          <body name="middle_link3" pos="0.034641016151 0.02 0.04">
            <joint name="middle_pip" type="hinge" axis="0.5 -0.866025403784 0" pos="0 0 0"/>
          </body>
        </body>
      </body>
      <body name="thumb_link1" pos="0.095262794416 -0.055 -0.06">
        <joint name="thumb_abd" type="hinge" axis="0 0 1" pos="0 0 0"/>
        <body name="thumb_link2" pos="0 0 0">
          <joint name="thumb_mcp" type="hinge" axis="0.5 0.866025403784 0" pos="0 0 0"/>
          <body name="thumb_link3" pos="-0.034641016151 0.02 0.04">
            <joint name="thumb_pip" type="hinge" axis="0.5 0.866025403784 0" pos="0 0 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
