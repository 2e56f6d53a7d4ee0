<?xml version="1.0"?>
<!-- Mid-wheel-drive power wheelchair (plain URDF, no xacro). Footprint 0.65 m wide x 1.10 m long (x -0.55 .. +0.55).
     base_link: on the ground, midway between the two drive wheels' contact points (REP-105: x forward, y left, z up).
     Drive wheels (r 0.17 m) at mid-length, two front and two rear casters (r 0.075 m), seat, backrest, armrests,
     footrest, and the phone mount pole; the phone holder's centre is at x 0.45 m, z 0.80 m.
     There is no camera frame here: the camera pose is a parameter of scripts/camera_mount.py (base_link -> camera ->
     camera_optical), so another mount needs no new file. All joints are fixed: nothing publishes joint states (the
     simulated chair is kinematic), and robot_state_publisher then publishes the whole model as static tf. -->
<robot name="wheelchair">
  <material name="frame"><color rgba="0.25 0.25 0.28 1.0"/></material>
  <material name="tyre"><color rgba="0.05 0.05 0.05 1.0"/></material>
  <material name="upholstery"><color rgba="0.10 0.20 0.45 1.0"/></material>
  <material name="phone"><color rgba="0.85 0.55 0.10 1.0"/></material>
  <link name="base_link"/>

  <link name="chassis">
    <visual>
      <origin xyz="0 0 0.22" rpy="0 0 0"/>
      <geometry><box size="0.8 0.46 0.16"/></geometry>
      <material name="frame"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.22" rpy="0 0 0"/>
      <geometry><box size="0.8 0.46 0.16"/></geometry>
    </collision>
  </link>
  <joint name="chassis_joint" type="fixed">
    <parent link="base_link"/>
    <child link="chassis"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="battery_box">
    <visual>
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <geometry><box size="0.4 0.36 0.14"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <geometry><box size="0.4 0.36 0.14"/></geometry>
    </collision>
  </link>
  <joint name="battery_box_joint" type="fixed">
    <parent link="chassis"/>
    <child link="battery_box"/>
    <origin xyz="-0.05 0 0.07" rpy="0 0 0"/>
  </joint>
  <link name="left_drive_wheel">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.17" length="0.07"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.17" length="0.07"/></geometry>
    </collision>
  </link>
  <joint name="left_drive_wheel_joint" type="fixed">
    <parent link="base_link"/>
    <child link="left_drive_wheel"/>
    <origin xyz="0 0.29 0.17" rpy="0 0 0"/>
  </joint>
  <link name="right_drive_wheel">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.17" length="0.07"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.17" length="0.07"/></geometry>
    </collision>
  </link>
  <joint name="right_drive_wheel_joint" type="fixed">
    <parent link="base_link"/>
    <child link="right_drive_wheel"/>
    <origin xyz="0 -0.29 0.17" rpy="0 0 0"/>
  </joint>
  <link name="front_left_caster">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.075" length="0.05"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.075" length="0.05"/></geometry>
    </collision>
  </link>
  <joint name="front_left_caster_joint" type="fixed">
    <parent link="base_link"/>
    <child link="front_left_caster"/>
    <origin xyz="0.4 0.22 0.075" rpy="0 0 0"/>
  </joint>
  <link name="front_right_caster">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.075" length="0.05"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.075" length="0.05"/></geometry>
    </collision>
  </link>
  <joint name="front_right_caster_joint" type="fixed">
    <parent link="base_link"/>
    <child link="front_right_caster"/>
    <origin xyz="0.4 -0.22 0.075" rpy="0 0 0"/>
  </joint>
  <link name="rear_left_caster">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.075" length="0.05"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.075" length="0.05"/></geometry>
    </collision>
  </link>
  <joint name="rear_left_caster_joint" type="fixed">
    <parent link="base_link"/>
    <child link="rear_left_caster"/>
    <origin xyz="-0.47 0.22 0.075" rpy="0 0 0"/>
  </joint>
  <link name="rear_right_caster">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.075" length="0.05"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.075" length="0.05"/></geometry>
    </collision>
  </link>
  <joint name="rear_right_caster_joint" type="fixed">
    <parent link="base_link"/>
    <child link="rear_right_caster"/>
    <origin xyz="-0.47 -0.22 0.075" rpy="0 0 0"/>
  </joint>
  <link name="seat">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.46 0.46 0.08"/></geometry>
      <material name="upholstery"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.46 0.46 0.08"/></geometry>
    </collision>
  </link>
  <joint name="seat_joint" type="fixed">
    <parent link="base_link"/>
    <child link="seat"/>
    <origin xyz="0.02 0 0.50" rpy="0 0 0"/>
  </joint>
  <link name="backrest">
    <visual>
      <origin xyz="0 0 0" rpy="0 -0.12 0"/>
      <geometry><box size="0.07 0.46 0.5"/></geometry>
      <material name="upholstery"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 -0.12 0"/>
      <geometry><box size="0.07 0.46 0.5"/></geometry>
    </collision>
  </link>
  <joint name="backrest_joint" type="fixed">
    <parent link="base_link"/>
    <child link="backrest"/>
    <origin xyz="-0.24 0 0.80" rpy="0 0 0"/>
  </joint>
  <link name="left_armrest">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.36 0.07 0.05"/></geometry>
      <material name="upholstery"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.36 0.07 0.05"/></geometry>
    </collision>
  </link>
  <joint name="left_armrest_joint" type="fixed">
    <parent link="base_link"/>
    <child link="left_armrest"/>
    <origin xyz="0.02 0.26 0.72" rpy="0 0 0"/>
  </joint>
  <link name="right_armrest">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.36 0.07 0.05"/></geometry>
      <material name="upholstery"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.36 0.07 0.05"/></geometry>
    </collision>
  </link>
  <joint name="right_armrest_joint" type="fixed">
    <parent link="base_link"/>
    <child link="right_armrest"/>
    <origin xyz="0.02 -0.26 0.72" rpy="0 0 0"/>
  </joint>
  <link name="footrest">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.22 0.4 0.03"/></geometry>
      <material name="frame"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.22 0.4 0.03"/></geometry>
    </collision>
  </link>
  <joint name="footrest_joint" type="fixed">
    <parent link="base_link"/>
    <child link="footrest"/>
    <origin xyz="0.44 0 0.10" rpy="0 0 0"/>
  </joint>
  <link name="footrest_hanger">
    <visual>
      <origin xyz="0 0 0" rpy="0 -0.35 0"/>
      <geometry><box size="0.03 0.3 0.36"/></geometry>
      <material name="frame"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 -0.35 0"/>
      <geometry><box size="0.03 0.3 0.36"/></geometry>
    </collision>
  </link>
  <joint name="footrest_hanger_joint" type="fixed">
    <parent link="base_link"/>
    <child link="footrest_hanger"/>
    <origin xyz="0.34 0 0.29" rpy="0 0 0"/>
  </joint>
  <link name="phone_mount_pole">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.012" length="0.36"/></geometry>
      <material name="frame"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.012" length="0.36"/></geometry>
    </collision>
  </link>
  <joint name="phone_mount_pole_joint" type="fixed">
    <parent link="base_link"/>
    <child link="phone_mount_pole"/>
    <origin xyz="0.45 0 0.54" rpy="0 0 0"/>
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
    <parent link="phone_mount_pole"/>
    <child link="phone_holder"/>
    <origin xyz="0 0 0.26" rpy="0 0 0"/>
  </joint>
</robot>
