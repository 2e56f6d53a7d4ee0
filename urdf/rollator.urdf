<?xml version="1.0"?>
<!-- Rollator (four-wheel walker) with the phone holder used for the UNI recordings (plain URDF, no xacro).
     0.60 m wide x 0.65 m long (x -0.15 .. +0.50). base_link: on the ground, midway between the two rear wheels'
     contact points (REP-105: x forward, y left, z up). Rear wheels and swivelling front wheels (r 0.10 m), side
     frames, handles at 0.90 m, a seat panel, and the phone holder on the front cross bar, centred at x 0.42 m,
     z 0.40 m. No camera frame: scripts/camera_mount.py publishes it (for this mount: _x:=0.42 _z:=0.40).
     All joints are fixed (nothing publishes joint states). -->
<robot name="rollator">
  <material name="frame"><color rgba="0.25 0.25 0.28 1.0"/></material>
  <material name="tyre"><color rgba="0.05 0.05 0.05 1.0"/></material>
  <material name="upholstery"><color rgba="0.10 0.20 0.45 1.0"/></material>
  <material name="phone"><color rgba="0.85 0.55 0.10 1.0"/></material>
  <link name="base_link"/>

  <link name="rear_left_wheel">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.1" length="0.04"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.1" length="0.04"/></geometry>
    </collision>
  </link>
  <joint name="rear_left_wheel_joint" type="fixed">
    <parent link="base_link"/>
    <child link="rear_left_wheel"/>
    <origin xyz="0 0.28 0.10" rpy="0 0 0"/>
  </joint>
  <link name="front_left_wheel">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.1" length="0.04"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.1" length="0.04"/></geometry>
    </collision>
  </link>
  <joint name="front_left_wheel_joint" type="fixed">
    <parent link="base_link"/>
    <child link="front_left_wheel"/>
    <origin xyz="0.40 0.28 0.10" rpy="0 0 0"/>
  </joint>
  <link name="left_side_frame">
    <visual>
      <origin xyz="0 0 0" rpy="0 -0.52 0"/>
      <geometry><cylinder radius="0.013" length="0.86"/></geometry>
      <material name="frame"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 -0.52 0"/>
      <geometry><cylinder radius="0.013" length="0.86"/></geometry>
    </collision>
  </link>
  <joint name="left_side_frame_joint" type="fixed">
    <parent link="base_link"/>
    <child link="left_side_frame"/>
    <origin xyz="0.20 0.28 0.55" rpy="0 0 0"/>
  </joint>
  <link name="left_rear_leg">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.013" length="0.72"/></geometry>
      <material name="frame"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.013" length="0.72"/></geometry>
    </collision>
  </link>
  <joint name="left_rear_leg_joint" type="fixed">
    <parent link="base_link"/>
    <child link="left_rear_leg"/>
    <origin xyz="0 0.28 0.56" rpy="0 0 0"/>
  </joint>
  <link name="left_handle">
    <visual>
      <origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.018" length="0.14"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.018" length="0.14"/></geometry>
    </collision>
  </link>
  <joint name="left_handle_joint" type="fixed">
    <parent link="base_link"/>
    <child link="left_handle"/>
    <origin xyz="-0.08 0.28 0.92" rpy="0 0 0"/>
  </joint>
  <link name="rear_right_wheel">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.1" length="0.04"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.1" length="0.04"/></geometry>
    </collision>
  </link>
  <joint name="rear_right_wheel_joint" type="fixed">
    <parent link="base_link"/>
    <child link="rear_right_wheel"/>
    <origin xyz="0 -0.28 0.10" rpy="0 0 0"/>
  </joint>
  <link name="front_right_wheel">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.1" length="0.04"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.1" length="0.04"/></geometry>
    </collision>
  </link>
  <joint name="front_right_wheel_joint" type="fixed">
    <parent link="base_link"/>
    <child link="front_right_wheel"/>
    <origin xyz="0.40 -0.28 0.10" rpy="0 0 0"/>
  </joint>
  <link name="right_side_frame">
    <visual>
      <origin xyz="0 0 0" rpy="0 -0.52 0"/>
      <geometry><cylinder radius="0.013" length="0.86"/></geometry>
      <material name="frame"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 -0.52 0"/>
      <geometry><cylinder radius="0.013" length="0.86"/></geometry>
    </collision>
  </link>
  <joint name="right_side_frame_joint" type="fixed">
    <parent link="base_link"/>
    <child link="right_side_frame"/>
    <origin xyz="0.20 -0.28 0.55" rpy="0 0 0"/>
  </joint>
  <link name="right_rear_leg">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.013" length="0.72"/></geometry>
      <material name="frame"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.013" length="0.72"/></geometry>
    </collision>
  </link>
  <joint name="right_rear_leg_joint" type="fixed">
    <parent link="base_link"/>
    <child link="right_rear_leg"/>
    <origin xyz="0 -0.28 0.56" rpy="0 0 0"/>
  </joint>
  <link name="right_handle">
    <visual>
      <origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.018" length="0.14"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.018" length="0.14"/></geometry>
    </collision>
  </link>
  <joint name="right_handle_joint" type="fixed">
    <parent link="base_link"/>
    <child link="right_handle"/>
    <origin xyz="-0.08 -0.28 0.92" rpy="0 0 0"/>
  </joint>
  <link name="seat_panel">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.3 0.52 0.02"/></geometry>
      <material name="upholstery"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.3 0.52 0.02"/></geometry>
    </collision>
  </link>
  <joint name="seat_panel_joint" type="fixed">
    <parent link="base_link"/>
    <child link="seat_panel"/>
    <origin xyz="0.12 0 0.55" rpy="0 0 0"/>
  </joint>
  <link name="front_cross_bar">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.012" length="0.56"/></geometry>
      <material name="frame"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.012" length="0.56"/></geometry>
    </collision>
  </link>
  <joint name="front_cross_bar_joint" type="fixed">
    <parent link="base_link"/>
    <child link="front_cross_bar"/>
    <origin xyz="0.38 0 0.35" rpy="0 0 0"/>
  </joint>
  <link name="phone_holder">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.015 0.085 0.165"/></geometry>
      <material name="phone"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.015 0.085 0.165"/></geometry>
    </collision>
  </link>
  <joint name="phone_holder_joint" type="fixed">
    <parent link="front_cross_bar"/>
    <child link="phone_holder"/>
    <origin xyz="0.04 0 0.05" rpy="0 0 0"/>
  </joint>
</robot>
