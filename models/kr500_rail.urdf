<?xml version="1.0"?>
<!-- KUKA KR 500 on a linear rail with a powered cabin axis (8 axes), in the layout of MPI's
     CyberMotion simulator. The arm is models/kr500.urdf; the numbers of the two added axes
     are assumed (not a manufacturer's data sheet):
       rail      prismatic along the base y axis, 10 m of travel (-5 … +5 m), 1.5 m/s,
                 1.2 m/s² (side file); the arm's base (A1) sits on the carriage at z = 0.
       cabin     revolute about the flange z axis (the cabin's vertical at the level pose),
                 -90 … +90°, 60°/s, 100°/s² (side file), between the flange and the cabin.
     Angles in rad, lengths in m. The cabin point and the envelope are in the side file
     kr500_rail.regler.toml. -->
<robot name="kuka_kr500_rail_cabin_axis">
  <link name="base_link"/>
  <link name="carriage"/>
  <link name="cabin"/>
  <joint name="rail" type="prismatic">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="carriage"/>
    <axis xyz="0 1 0"/>
    <limit lower="-5" upper="5" effort="0" velocity="1.5"/>
  </joint>
  <link name="link_1"/>
  <link name="link_2"/>
  <link name="link_3"/>
  <link name="link_4"/>
  <link name="link_5"/>
  <link name="link_6"/>
  <link name="flange"/>
  <joint name="A1" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="carriage"/>
    <child link="link_1"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-2.321287905152458" upper="2.321287905152458" effort="0" velocity="1.0471975511965976"/>
  </joint>
  <joint name="A2" type="revolute">
    <origin xyz="0.5 0 1.045" rpy="0 0 0"/>
    <parent link="link_1"/>
    <child link="link_2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.234021442552742" upper="-0.7330382858376184" effort="0" velocity="0.8726646259971648"/>
  </joint>
  <joint name="A3" type="revolute">
    <origin xyz="1.3 0 0" rpy="0 0 0"/>
    <parent link="link_2"/>
    <child link="link_3"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5235987755982988" upper="1.361356816555577" effort="0" velocity="0.8726646259971648"/>
  </joint>
  <joint name="A4" type="revolute">
    <origin xyz="0 0 0.055" rpy="0 0 0"/>
    <parent link="link_3"/>
    <child link="link_4"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-6.1086523819801535" upper="6.1086523819801535" effort="0" velocity="1.2217304763960306"/>
  </joint>
  <joint name="A5" type="revolute">
    <origin xyz="1.025 0 0" rpy="0 0 0"/>
    <parent link="link_4"/>
    <child link="link_5"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.0122909661567112" upper="1.0122909661567112" effort="0" velocity="1.2217304763960306"/>
  </joint>
  <joint name="A6" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="link_5"/>
    <child link="link_6"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-6.1086523819801535" upper="6.1086523819801535" effort="0" velocity="1.7453292519943295"/>
  </joint>
  <joint name="flange_joint" type="fixed">
    <origin xyz="0.29 0 0" rpy="0 0 0"/>
    <parent link="link_6"/>
    <child link="flange"/>
  </joint>
  <joint name="C" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="flange"/>
    <child link="cabin"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="0" velocity="1.0471975511965976"/>
  </joint>
</robot>
