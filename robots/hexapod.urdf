<?xml version="1.0"?>
<!-- A six-legged robot made for wbc (no real robot): TITAN-VIII-like legs on a longer body.
     Sprawling legs (hip yaw about the vertical, then two pitch joints lifting the leg sideways),
     6 legs x 3 DOF, total mass 24 kg (body 18 kg, legs 1 kg each). Dimensions are ours, chosen to be plausible; see robots/README.md. -->
<robot name="hexapod">
  <material name="body"><color rgba="0.85 0.55 0.15 1"/></material>
  <material name="leg"><color rgba="0.25 0.25 0.3 1"/></material>
  <material name="foot"><color rgba="0.1 0.1 0.1 1"/></material>
  <link name="base_link">
    <inertial><origin xyz="0 0 0"/><mass value="18.0"/><inertia ixx="0.15" ixy="0" ixz="0" iyy="0.75" iyz="0" izz="0.87"/></inertial>
    <visual><geometry><box size="0.70 0.30 0.10"/></geometry><material name="body"/></visual>
    <collision><geometry><box size="0.70 0.30 0.10"/></geometry></collision>
  </link>
  <link name="LF_coxa">
    <inertial><origin xyz="0 0.0250 0"/><mass value="0.4"/><inertia ixx="0.000173" ixy="0" ixz="0" iyy="0.000180" iyz="0" izz="0.000173"/></inertial>
    <visual><origin xyz="0 0.0250 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.03" length="0.05"/></geometry><material name="leg"/></visual>
    <collision><origin xyz="0 0.0250 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.03" length="0.05"/></geometry></collision>
  </link>
  <link name="LF_thigh">
    <inertial><origin xyz="0 0.1000 0"/><mass value="0.4"/><inertia ixx="0.001373" ixy="0" ixz="0" iyy="0.000080" iyz="0" izz="0.001373"/></inertial>
    <visual><origin xyz="0 0.1000 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.02" length="0.2"/></geometry><material name="leg"/></visual>
    <collision><origin xyz="0 0.1000 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.02" length="0.2"/></geometry></collision>
  </link>
  <link name="LF_shank">
    <inertial><origin xyz="0 0.1250 0"/><mass value="0.2"/><inertia ixx="0.001053" ixy="0" ixz="0" iyy="0.000023" iyz="0" izz="0.001053"/></inertial>
    <visual><origin xyz="0 0.1250 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.015" length="0.25"/></geometry><material name="leg"/></visual>
    <collision><origin xyz="0 0.1250 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.015" length="0.25"/></geometry></collision>
  </link>
  <link name="LF_foot">
    <inertial><mass value="0.0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual><geometry><sphere radius="0.02"/></geometry><material name="foot"/></visual>
  </link>
  <joint name="LF_hip_yaw" type="revolute"><parent link="base_link"/><child link="LF_coxa"/>
    <origin xyz="0.25 0.15 0"/><axis xyz="0 0 1"/><limit lower="-0.8" upper="0.8" effort="20" velocity="2.0"/></joint>
  <joint name="LF_hip_pitch" type="revolute"><parent link="LF_coxa"/><child link="LF_thigh"/>
    <origin xyz="0 0.05 0"/><axis xyz="1 0 0"/><limit lower="-1.2" upper="1.5" effort="20" velocity="2.0"/></joint>
  <joint name="LF_knee" type="revolute"><parent link="LF_thigh"/><child link="LF_shank"/>
    <origin xyz="0 0.2 0"/><axis xyz="1 0 0"/><limit lower="-2.8" upper="0.0" effort="20" velocity="2.0"/></joint>
  <joint name="LF_foot_fixed" type="fixed"><parent link="LF_shank"/><child link="LF_foot"/>
    <origin xyz="0 0.25 0"/></joint>
  <link name="RF_coxa">
    <inertial><origin xyz="0 -0.0250 0"/><mass value="0.4"/><inertia ixx="0.000173" ixy="0" ixz="0" iyy="0.000180" iyz="0" izz="0.000173"/></inertial>
    <visual><origin xyz="0 -0.0250 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.03" length="0.05"/></geometry><material name="leg"/></visual>
    <collision><origin xyz="0 -0.0250 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.03" length="0.05"/></geometry></collision>
  </link>
  <link name="RF_thigh">
    <inertial><origin xyz="0 -0.1000 0"/><mass value="0.4"/><inertia ixx="0.001373" ixy="0" ixz="0" iyy="0.000080" iyz="0" izz="0.001373"/></inertial>
    <visual><origin xyz="0 -0.1000 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.02" length="0.2"/></geometry><material name="leg"/></visual>
    <collision><origin xyz="0 -0.1000 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.02" length="0.2"/></geometry></collision>
  </link>
  <link name="RF_shank">
    <inertial><origin xyz="0 -0.1250 0"/><mass value="0.2"/><inertia ixx="0.001053" ixy="0" ixz="0" iyy="0.000023" iyz="0" izz="0.001053"/></inertial>
    <visual><origin xyz="0 -0.1250 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.015" length="0.25"/></geometry><material name="leg"/></visual>
    <collision><origin xyz="0 -0.1250 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.015" length="0.25"/></geometry></collision>
  </link>
  <link name="RF_foot">
    <inertial><mass value="0.0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual><geometry><sphere radius="0.02"/></geometry><material name="foot"/></visual>
  </link>
  <joint name="RF_hip_yaw" type="revolute"><parent link="base_link"/><child link="RF_coxa"/>
    <origin xyz="0.25 -0.15 0"/><axis xyz="0 0 1"/><limit lower="-0.8" upper="0.8" effort="20" velocity="2.0"/></joint>
  <joint name="RF_hip_pitch" type="revolute"><parent link="RF_coxa"/><child link="RF_thigh"/>
    <origin xyz="0 -0.05 0"/><axis xyz="-1 0 0"/><limit lower="-1.2" upper="1.5" effort="20" velocity="2.0"/></joint>
  <joint name="RF_knee" type="revolute"><parent link="RF_thigh"/><child link="RF_shank"/>
    <origin xyz="0 -0.2 0"/><axis xyz="-1 0 0"/><limit lower="-2.8" upper="0.0" effort="20" velocity="2.0"/></joint>
  <joint name="RF_foot_fixed" type="fixed"><parent link="RF_shank"/><child link="RF_foot"/>
    <origin xyz="0 -0.25 0"/></joint>
  <link name="LM_coxa">
    <inertial><origin xyz="0 0.0250 0"/><mass value="0.4"/><inertia ixx="0.000173" ixy="0" ixz="0" iyy="0.000180" iyz="0" izz="0.000173"/></inertial>
    <visual><origin xyz="0 0.0250 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.03" length="0.05"/></geometry><material name="leg"/></visual>
    <collision><origin xyz="0 0.0250 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.03" length="0.05"/></geometry></collision>
  </link>
  <link name="LM_thigh">
    <inertial><origin xyz="0 0.1000 0"/><mass value="0.4"/><inertia ixx="0.001373" ixy="0" ixz="0" iyy="0.000080" iyz="0" izz="0.001373"/></inertial>
    <visual><origin xyz="0 0.1000 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.02" length="0.2"/></geometry><material name="leg"/></visual>
    <collision><origin xyz="0 0.1000 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.02" length="0.2"/></geometry></collision>
  </link>
  <link name="LM_shank">
    <inertial><origin xyz="0 0.1250 0"/><mass value="0.2"/><inertia ixx="0.001053" ixy="0" ixz="0" iyy="0.000023" iyz="0" izz="0.001053"/></inertial>
    <visual><origin xyz="0 0.1250 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.015" length="0.25"/></geometry><material name="leg"/></visual>
    <collision><origin xyz="0 0.1250 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.015" length="0.25"/></geometry></collision>
  </link>
  <link name="LM_foot">
    <inertial><mass value="0.0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual><geometry><sphere radius="0.02"/></geometry><material name="foot"/></visual>
  </link>
  <joint name="LM_hip_yaw" type="revolute"><parent link="base_link"/><child link="LM_coxa"/>
    <origin xyz="0.0 0.15 0"/><axis xyz="0 0 1"/><limit lower="-0.8" upper="0.8" effort="20" velocity="2.0"/></joint>
  <joint name="LM_hip_pitch" type="revolute"><parent link="LM_coxa"/><child link="LM_thigh"/>
    <origin xyz="0 0.05 0"/><axis xyz="1 0 0"/><limit lower="-1.2" upper="1.5" effort="20" velocity="2.0"/></joint>
  <joint name="LM_knee" type="revolute"><parent link="LM_thigh"/><child link="LM_shank"/>
    <origin xyz="0 0.2 0"/><axis xyz="1 0 0"/><limit lower="-2.8" upper="0.0" effort="20" velocity="2.0"/></joint>
  <joint name="LM_foot_fixed" type="fixed"><parent link="LM_shank"/><child link="LM_foot"/>
    <origin xyz="0 0.25 0"/></joint>
  <link name="RM_coxa">
    <inertial><origin xyz="0 -0.0250 0"/><mass value="0.4"/><inertia ixx="0.000173" ixy="0" ixz="0" iyy="0.000180" iyz="0" izz="0.000173"/></inertial>
    <visual><origin xyz="0 -0.0250 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.03" length="0.05"/></geometry><material name="leg"/></visual>
    <collision><origin xyz="0 -0.0250 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.03" length="0.05"/></geometry></collision>
  </link>
  <link name="RM_thigh">
    <inertial><origin xyz="0 -0.1000 0"/><mass value="0.4"/><inertia ixx="0.001373" ixy="0" ixz="0" iyy="0.000080" iyz="0" izz="0.001373"/></inertial>
    <visual><origin xyz="0 -0.1000 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.02" length="0.2"/></geometry><material name="leg"/></visual>
    <collision><origin xyz="0 -0.1000 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.02" length="0.2"/></geometry></collision>
  </link>
  <link name="RM_shank">
    <inertial><origin xyz="0 -0.1250 0"/><mass value="0.2"/><inertia ixx="0.001053" ixy="0" ixz="0" iyy="0.000023" iyz="0" izz="0.001053"/></inertial>
    <visual><origin xyz="0 -0.1250 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.015" length="0.25"/></geometry><material name="leg"/></visual>
    <collision><origin xyz="0 -0.1250 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.015" length="0.25"/></geometry></collision>
  </link>
  <link name="RM_foot">
    <inertial><mass value="0.0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual><geometry><sphere radius="0.02"/></geometry><material name="foot"/></visual>
  </link>
  <joint name="RM_hip_yaw" type="revolute"><parent link="base_link"/><child link="RM_coxa"/>
    <origin xyz="0.0 -0.15 0"/><axis xyz="0 0 1"/><limit lower="-0.8" upper="0.8" effort="20" velocity="2.0"/></joint>
  <joint name="RM_hip_pitch" type="revolute"><parent link="RM_coxa"/><child link="RM_thigh"/>
    <origin xyz="0 -0.05 0"/><axis xyz="-1 0 0"/><limit lower="-1.2" upper="1.5" effort="20" velocity="2.0"/></joint>
  <joint name="RM_knee" type="revolute"><parent link="RM_thigh"/><child link="RM_shank"/>
    <origin xyz="0 -0.2 0"/><axis xyz="-1 0 0"/><limit lower="-2.8" upper="0.0" effort="20" velocity="2.0"/></joint>
  <joint name="RM_foot_fixed" type="fixed"><parent link="RM_shank"/><child link="RM_foot"/>
    <origin xyz="0 -0.25 0"/></joint>
  <link name="LH_coxa">
    <inertial><origin xyz="0 0.0250 0"/><mass value="0.4"/><inertia ixx="0.000173" ixy="0" ixz="0" iyy="0.000180" iyz="0" izz="0.000173"/></inertial>
    <visual><origin xyz="0 0.0250 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.03" length="0.05"/></geometry><material name="leg"/></visual>
    <collision><origin xyz="0 0.0250 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.03" length="0.05"/></geometry></collision>
  </link>
  <link name="LH_thigh">
    <inertial><origin xyz="0 0.1000 0"/><mass value="0.4"/><inertia ixx="0.001373" ixy="0" ixz="0" iyy="0.000080" iyz="0" izz="0.001373"/></inertial>
    <visual><origin xyz="0 0.1000 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.02" length="0.2"/></geometry><material name="leg"/></visual>
    <collision><origin xyz="0 0.1000 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.02" length="0.2"/></geometry></collision>
  </link>
  <link name="LH_shank">
    <inertial><origin xyz="0 0.1250 0"/><mass value="0.2"/><inertia ixx="0.001053" ixy="0" ixz="0" iyy="0.000023" iyz="0" izz="0.001053"/></inertial>
    <visual><origin xyz="0 0.1250 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.015" length="0.25"/></geometry><material name="leg"/></visual>
    <collision><origin xyz="0 0.1250 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.015" length="0.25"/></geometry></collision>
  </link>
  <link name="LH_foot">
    <inertial><mass value="0.0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual><geometry><sphere radius="0.02"/></geometry><material name="foot"/></visual>
  </link>
  <joint name="LH_hip_yaw" type="revolute"><parent link="base_link"/><child link="LH_coxa"/>
    <origin xyz="-0.25 0.15 0"/><axis xyz="0 0 1"/><limit lower="-0.8" upper="0.8" effort="20" velocity="2.0"/></joint>
  <joint name="LH_hip_pitch" type="revolute"><parent link="LH_coxa"/><child link="LH_thigh"/>
    <origin xyz="0 0.05 0"/><axis xyz="1 0 0"/><limit lower="-1.2" upper="1.5" effort="20" velocity="2.0"/></joint>
  <joint name="LH_knee" type="revolute"><parent link="LH_thigh"/><child link="LH_shank"/>
    <origin xyz="0 0.2 0"/><axis xyz="1 0 0"/><limit lower="-2.8" upper="0.0" effort="20" velocity="2.0"/></joint>
  <joint name="LH_foot_fixed" type="fixed"><parent link="LH_shank"/><child link="LH_foot"/>
    <origin xyz="0 0.25 0"/></joint>
  <link name="RH_coxa">
    <inertial><origin xyz="0 -0.0250 0"/><mass value="0.4"/><inertia ixx="0.000173" ixy="0" ixz="0" iyy="0.000180" iyz="0" izz="0.000173"/></inertial>
    <visual><origin xyz="0 -0.0250 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.03" length="0.05"/></geometry><material name="leg"/></visual>
    <collision><origin xyz="0 -0.0250 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.03" length="0.05"/></geometry></collision>
  </link>
  <link name="RH_thigh">
    <inertial><origin xyz="0 -0.1000 0"/><mass value="0.4"/><inertia ixx="0.001373" ixy="0" ixz="0" iyy="0.000080" iyz="0" izz="0.001373"/></inertial>
    <visual><origin xyz="0 -0.1000 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.02" length="0.2"/></geometry><material name="leg"/></visual>
    <collision><origin xyz="0 -0.1000 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.02" length="0.2"/></geometry></collision>
  </link>
  <link name="RH_shank">
    <inertial><origin xyz="0 -0.1250 0"/><mass value="0.2"/><inertia ixx="0.001053" ixy="0" ixz="0" iyy="0.000023" iyz="0" izz="0.001053"/></inertial>
    <visual><origin xyz="0 -0.1250 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.015" length="0.25"/></geometry><material name="leg"/></visual>
    <collision><origin xyz="0 -0.1250 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.015" length="0.25"/></geometry></collision>
  </link>
  <link name="RH_foot">
    <inertial><mass value="0.0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual><geometry><sphere radius="0.02"/></geometry><material name="foot"/></visual>
  </link>
  <joint name="RH_hip_yaw" type="revolute"><parent link="base_link"/><child link="RH_coxa"/>
    <origin xyz="-0.25 -0.15 0"/><axis xyz="0 0 1"/><limit lower="-0.8" upper="0.8" effort="20" velocity="2.0"/></joint>
  <joint name="RH_hip_pitch" type="revolute"><parent link="RH_coxa"/><child link="RH_thigh"/>
    <origin xyz="0 -0.05 0"/><axis xyz="-1 0 0"/><limit lower="-1.2" upper="1.5" effort="20" velocity="2.0"/></joint>
  <joint name="RH_knee" type="revolute"><parent link="RH_thigh"/><child link="RH_shank"/>
    <origin xyz="0 -0.2 0"/><axis xyz="-1 0 0"/><limit lower="-2.8" upper="0.0" effort="20" velocity="2.0"/></joint>
  <joint name="RH_foot_fixed" type="fixed"><parent link="RH_shank"/><child link="RH_foot"/>
    <origin xyz="0 -0.25 0"/></joint>
</robot>
