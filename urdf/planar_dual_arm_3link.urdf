<?xml version='1.0' encoding='utf-8'?>
<robot name="planar_dual_arm_3link">
  <link name="world">
    <visual name="arm1_base">
      <geometry>
        <box size="0.2 0.2 0.04"/>
      </geometry>
      <origin xyz="0.6 0.0 -0.06" rpy="0.0 0.0 0.0"/>
      <material name="base_color"/>
    </visual>
    <visual name="arm2_base">
      <geometry>
        <box size="0.2 0.2 0.04"/>
      </geometry>
      <origin xyz="-0.6 0.0 -0.06" rpy="0.0 0.0 0.0"/>
      <material name="base_color"/>
    </visual>
  </link>
  <link name="arm1_link1">
    <inertial>
      <origin xyz="0.4 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0.0" ixz="0.0" iyy="0.053333333333333344" iyz="0.0" izz="0.053333333333333344"/>
    </inertial>
    <visual name="arm1_link1_rod">
      <geometry>
        <cylinder radius="0.03" length="0.8"/>
      </geometry>
      <origin xyz="0.4 0.0 0.0" rpy="-0.0 1.5707963267948966 0.0"/>
      <material name="arm1_color"/>
    </visual>
    <visual name="arm1_link1_joint">
      <geometry>
        <cylinder radius="0.048" length="0.12"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <material name="base_color"/>
    </visual>
  </link>
  <link name="arm1_link2">
    <inertial>
      <origin xyz="0.4 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0.0" ixz="0.0" iyy="0.053333333333333344" iyz="0.0" izz="0.053333333333333344"/>
    </inertial>
    <visual name="arm1_link2_rod">
      <geometry>
        <cylinder radius="0.03" length="0.8"/>
      </geometry>
      <origin xyz="0.4 0.0 0.0" rpy="-0.0 1.5707963267948966 0.0"/>
      <material name="arm1_color"/>
    </visual>
    <visual name="arm1_link2_joint">
      <geometry>
        <cylinder radius="0.048" length="0.12"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <material name="base_color"/>
    </visual>
  </link>
  <link name="arm1_link3">
    <inertial>
      <origin xyz="0.4 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0.0" ixz="0.0" iyy="0.053333333333333344" iyz="0.0" izz="0.053333333333333344"/>
    </inertial>
    <visual name="arm1_link3_rod">
      <geometry>
        <cylinder radius="0.03" length="0.8"/>
      </geometry>
      <origin xyz="0.4 0.0 0.0" rpy="-0.0 1.5707963267948966 0.0"/>
      <material name="arm1_color"/>
    </visual>
    <visual name="arm1_link3_joint">
      <geometry>
        <cylinder radius="0.048" length="0.12"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <material name="base_color"/>
    </visual>
  </link>
  <link name="arm1_tip">
    <visual name="arm1_tip_ball">
      <geometry>
        <sphere radius="0.045"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <material name="tip_color"/>
    </visual>
  </link>
  <link name="arm2_link1">
    <inertial>
      <origin xyz="0.4 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0.0" ixz="0.0" iyy="0.053333333333333344" iyz="0.0" izz="0.053333333333333344"/>
    </inertial>
    <visual name="arm2_link1_rod">
      <geometry>
        <cylinder radius="0.03" length="0.8"/>
      </geometry>
      <origin xyz="0.4 0.0 0.0" rpy="-0.0 1.5707963267948966 0.0"/>
      <material name="arm2_color"/>
    </visual>
    <visual name="arm2_link1_joint">
      <geometry>
        <cylinder radius="0.048" length="0.12"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <material name="base_color"/>
    </visual>
  </link>
  <link name="arm2_link2">
    <inertial>
      <origin xyz="0.4 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0.0" ixz="0.0" iyy="0.053333333333333344" iyz="0.0" izz="0.053333333333333344"/>
    </inertial>
    <visual name="arm2_link2_rod">
      <geometry>
        <cylinder radius="0.03" length="0.8"/>
      </geometry>
      <origin xyz="0.4 0.0 0.0" rpy="-0.0 1.5707963267948966 0.0"/>
      <material name="arm2_color"/>
    </visual>
    <visual name="arm2_link2_joint">
      <geometry>
        <cylinder radius="0.048" length="0.12"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <material name="base_color"/>
    </visual>
  </link>
  <link name="arm2_link3">
    <inertial>
      <origin xyz="0.4 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0.0" ixz="0.0" iyy="0.053333333333333344" iyz="0.0" izz="0.053333333333333344"/>
    </inertial>
    <visual name="arm2_link3_rod">
      <geometry>
        <cylinder radius="0.03" length="0.8"/>
      </geometry>
      <origin xyz="0.4 0.0 0.0" rpy="-0.0 1.5707963267948966 0.0"/>
      <material name="arm2_color"/>
    </visual>
    <visual name="arm2_link3_joint">
      <geometry>
        <cylinder radius="0.048" length="0.12"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <material name="base_color"/>
    </visual>
  </link>
  <link name="arm2_tip">
    <visual name="arm2_tip_ball">
      <geometry>
        <sphere radius="0.045"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <material name="tip_color"/>
    </visual>
  </link>
  <joint name="arm1_joint1" type="revolute">
    <parent link="world"/>
    <child link="arm1_link1"/>
    <origin xyz="0.6 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="2000.0" velocity="20.0" lower="-3.141592653589793" upper="3.141592653589793"/>
    <dynamics damping="110.0" friction="0.0"/>
  </joint>
  <joint name="arm1_joint2" type="revolute">
    <parent link="arm1_link1"/>
    <child link="arm1_link2"/>
    <origin xyz="0.8 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="2000.0" velocity="20.0" lower="-3.141592653589793" upper="3.141592653589793"/>
    <dynamics damping="110.0" friction="0.0"/>
  </joint>
  <joint name="arm1_joint3" type="revolute">
    <parent link="arm1_link2"/>
    <child link="arm1_link3"/>
    <origin xyz="0.8 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="2000.0" velocity="20.0" lower="-3.141592653589793" upper="3.141592653589793"/>
    <dynamics damping="110.0" friction="0.0"/>
  </joint>
  <joint name="arm1_tip_joint" type="fixed">
    <parent link="arm1_link3"/>
    <child link="arm1_tip"/>
    <origin xyz="0.8 0.0 0.0" rpy="0.0 0.0 0.0"/>
  </joint>
  <joint name="arm2_joint1" type="revolute">
    <parent link="world"/>
    <child link="arm2_link1"/>
    <origin xyz="-0.6 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="2000.0" velocity="20.0" lower="0.0" upper="6.283185307179586"/>
    <dynamics damping="110.0" friction="0.0"/>
  </joint>
  <joint name="arm2_joint2" type="revolute">
    <parent link="arm2_link1"/>
    <child link="arm2_link2"/>
    <origin xyz="0.8 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="2000.0" velocity="20.0" lower="-3.141592653589793" upper="3.141592653589793"/>
    <dynamics damping="110.0" friction="0.0"/>
  </joint>
  <joint name="arm2_joint3" type="revolute">
    <parent link="arm2_link2"/>
    <child link="arm2_link3"/>
    <origin xyz="0.8 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="2000.0" velocity="20.0" lower="-3.141592653589793" upper="3.141592653589793"/>
    <dynamics damping="110.0" friction="0.0"/>
  </joint>
  <joint name="arm2_tip_joint" type="fixed">
    <parent link="arm2_link3"/>
    <child link="arm2_tip"/>
    <origin xyz="0.8 0.0 0.0" rpy="0.0 0.0 0.0"/>
  </joint>
  <material name="arm1_color">
    <color rgba="0.85 0.33 0.1 1.0"/>
  </material>
  <material name="arm2_color">
    <color rgba="0.0 0.45 0.74 1.0"/>
  </material>
  <material name="base_color">
    <color rgba="0.3 0.3 0.3 1.0"/>
  </material>
  <material name="tip_color">
    <color rgba="0.1 0.1 0.1 1.0"/>
  </material>
</robot>
