<?xml version="1.0"?>
<robot name="three_finger">
  <link name="palm"/>
  <link name="index_link1"/>
  <joint name="index_abd" type="revolute">
    <parent link="palm"/><child link="index_link1"/>
    <origin xyz="0 0.11 -0.06" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="5" velocity="5"/>
  </joint>
  <link name="index_link2"/>
  <joint name="index_mcp" type="revolute">
    <parent link="index_link1"/><child link="index_link2"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="-1 0 0"/>
    <limit lower="-3" upper="3" effort="5" velocity="5"/>
  </joint>
  <link name="index_link3"/>
  <joint name="index_pip" type="revolute">
    <parent link="index_link2"/><child link="index_link3"/>
    <origin xyz="0 -0.04 0.04" rpy="0 0 0"/><axis xyz="-1 0 0"/>
    <limit lower="-3" upper="3" effort="5" velocity="5"/>
  </joint>
  <link name="middle_link1"/>
  <joint name="middle_abd" type="revolute">
    <parent link="palm"/><child link="middle_link1"/>
    <origin xyz="-0.095262794416 -0.055 -0.06" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="5" velocity="5"/>
  </joint>
  <link name="middle_link2"/>
  <joint name="middle_mcp" type="revolute">
    <parent link="middle_link1"/><child link="middle_link2"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0.5 -0.866025403784 0"/>
    <limit lower="-3" upper="3" effort="5" velocity="5"/>
  </joint>
  <link name="middle_link3"/>
  <joint name="middle_pip" type="revolute">
    <parent link="middle_link2"/><child link="middle_link3"/>
    <origin xyz="0.034641016151 0.02 0.04" rpy="0 0 0"/><axis xyz="0.5 -0.866025403784 0"/>
    <limit lower="-3" upper="3" effort="5" velocity="5"/>
  </joint>
  <link name="thumb_link1"/>
  <joint name="thumb_abd" type="revolute">
    <parent link="palm"/><child link="thumb_link1"/>
    <origin xyz="0.095262794416 -0.055 -0.06" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="5" velocity="5"/>
  </joint>
  <link name="thumb_link2"/>
  <joint name="thumb_mcp" type="revolute">
    <parent link="thumb_link1"/><child link="thumb_link2"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0.5 0.866025403784 0"/>
    <limit lower="-3" upper="3" effort="5" velocity="5"/>
  </joint>
  <link name="thumb_link3"/>
  <joint name="thumb_pip" type="revolute">
    <parent link="thumb_link2"/><child link="thumb_link3"/>
    <origin xyz="-0.034641016151 0.02 0.04" rpy="0 0 0"/><axis xyz="0.5 0.866025403784 0"/>
    <limit lower="-3" upper="3" effort="5" velocity="5"/>
  </joint>
</robot>
