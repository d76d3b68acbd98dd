"""Small inline URDFs the tests share (importable as ``urdfs``: tests/ is on the path)."""

PLANAR_2LINK_URDF = """<?xml version="1.0"?>
<robot name="planar_2link">
  <link name="base"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.25 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.045" iyz="0" izz="0.045"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.2 0 0.01"/>
      <mass value="1.2"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.018" iyz="0" izz="0.018"/>
    </inertial>
  </link>
  <link name="tool"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0.5"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="100" velocity="5"/>
    <dynamics damping="0.7"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.5 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="50" velocity="5"/>
    <dynamics damping="0.3"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="0.4 0 0"/>
  </joint>
</robot>
"""


SPATIAL_3DOF_URDF = """<?xml version="1.0"?>
<robot name="spatial_3dof">
  <link name="base">
    <inertial>
      <mass value="3.0"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.03"/>
    </inertial>
  </link>
  <link name="turret">
    <inertial>
      <origin xyz="0.02 -0.01 0.1" rpy="0.1 0 0.2"/>
      <mass value="1.5"/>
      <inertia ixx="0.012" ixy="0.001" ixz="-0.0008" iyy="0.010" iyz="0.0005" izz="0.008"/>
    </inertial>
  </link>
  <link name="upper">
    <inertial>
      <origin xyz="0.2 0.01 0.0"/>
      <mass value="1.0"/>
      <inertia ixx="0.002" ixy="0.0003" ixz="0.0001" iyy="0.015" iyz="-0.0002" izz="0.014"/>
    </inertial>
  </link>
  <link name="fore">
    <inertial>
      <origin xyz="0.15 0 -0.02" rpy="0 0.3 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.001" ixy="0" ixz="0.0001" iyy="0.006" iyz="0" izz="0.0055"/>
    </inertial>
  </link>
  <link name="flange"/>
  <joint name="yaw" type="continuous">
    <parent link="base"/>
    <child link="turret"/>
    <origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="0.2"/>
  </joint>
  <joint name="pitch" type="revolute">
    <parent link="turret"/>
    <child link="upper"/>
    <origin xyz="0.05 0 0.2" rpy="0 0 0.3"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="40" velocity="4"/>
    <dynamics damping="0.1"/>
  </joint>
  <joint name="roll" type="revolute">
    <parent link="upper"/>
    <child link="fore"/>
    <origin xyz="0.4 0 0.02" rpy="0.2 -0.1 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.0" upper="3.0" effort="10" velocity="6"/>
  </joint>
  <joint name="flange_joint" type="fixed">
    <parent link="fore"/>
    <child link="flange"/>
    <origin xyz="0.3 0.02 0" rpy="0 1.5707963 0"/>
  </joint>
</robot>
"""


MASSLESS_LINK_URDF = """<?xml version="1.0"?>
<robot name="massless_link">
  <link name="base"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>
    </inertial>
  </link>
  <link name="link2"/>
  <joint name="j1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="10"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="10"/>
  </joint>
</robot>
"""


#: A 3-DOF arm whose joints and links share names, as real URDFs do (the
#: SO-100's link and jaw joint "gripper", the Z1's fixed joint and link
#: "gripperStator"): the link "gripper" hangs from the joint "wrist" while the
#: joint "gripper" moves the link "jaw"; the fixed joint "stator" carries the
#: link "stator" 5 cm ahead of the gripper.
SHARED_NAMES_URDF = """<?xml version="1.0"?>
<robot name="shared_names">
  <link name="base"/>
  <link name="upper">
    <inertial>
      <origin xyz="0.15 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.008" iyz="0" izz="0.008"/>
    </inertial>
  </link>
  <link name="gripper">
    <inertial>
      <origin xyz="0.04 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0006" iyz="0" izz="0.0006"/>
    </inertial>
  </link>
  <link name="jaw">
    <inertial>
      <origin xyz="0.03 0.01 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/>
    </inertial>
  </link>
  <link name="stator"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="upper"/>
    <origin xyz="0 0 0.3"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="40" velocity="5"/>
  </joint>
  <joint name="wrist" type="revolute">
    <parent link="upper"/>
    <child link="gripper"/>
    <origin xyz="0.3 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="20" velocity="5"/>
  </joint>
  <joint name="gripper" type="revolute">
    <parent link="gripper"/>
    <child link="jaw"/>
    <origin xyz="0.08 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="5" velocity="5"/>
  </joint>
  <joint name="stator" type="fixed">
    <parent link="gripper"/>
    <child link="stator"/>
    <origin xyz="0.05 0 0"/>
  </joint>
</robot>
"""
