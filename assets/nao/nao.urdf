<?xml version="1.0"?>
<robot name="nao">
  <material name="accent"><color rgba="0.15 0.35 0.85 1"/></material>
  <material name="body"><color rgba="0.92 0.92 0.9 1"/></material>
  <link name="torso">
    <inertial><origin xyz="-0.00413 0 0.04342" rpy="0 0 0"/><mass value="1.04956"/><inertia ixx="0.00546646" ixy="0" ixz="0" iyy="0.00437317" iyz="0" izz="0.00284256"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/torso.stl"/></geometry><material name="accent"/></visual>
  </link>
  <link name="Neck">
    <inertial><origin xyz="0 0 -0.02742" rpy="0 0 0"/><mass value="0.07842"/><inertia ixx="2.2219e-05" ixy="0" ixz="0" iyy="2.2219e-05" iyz="0" izz="1.1763e-05"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/Neck.stl"/></geometry><material name="body"/></visual>
  </link>
  <link name="Head">
    <inertial><origin xyz="-0.00112 0 0.05258" rpy="0 0 0"/><mass value="0.60533"/><inertia ixx="0.0015789" ixy="0" ixz="0" iyy="0.00133677" iyz="0" izz="0.00146288"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/Head.stl"/></geometry><material name="accent"/></visual>
  </link>
  <link name="LShoulder">
    <inertial><origin xyz="-0.00165 -0.02663 0.00014" rpy="0 0 0"/><mass value="0.09304"/><inertia ixx="3.17887e-05" ixy="0" ixz="0" iyy="2.48107e-05" iyz="0" izz="3.17887e-05"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/LShoulder.stl"/></geometry><material name="body"/></visual>
  </link>
  <link name="LBicep">
    <inertial><origin xyz="0.02455 0.00563 0.0033" rpy="0 0 0"/><mass value="0.15777"/><inertia ixx="6.57375e-05" ixy="0" ixz="0" iyy="0.000191954" iyz="0" izz="0.000191954"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/LBicep.stl"/></geometry><material name="accent"/></visual>
  </link>
  <link name="LElbow">
    <inertial><origin xyz="-0.02744 0 -0.00014" rpy="0 0 0"/><mass value="0.06483"/><inertia ixx="1.7288e-05" ixy="0" ixz="0" iyy="2.21503e-05" iyz="0" izz="2.21503e-05"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/LElbow.stl"/></geometry><material name="body"/></visual>
  </link>
  <link name="LForeArm">
    <inertial><origin xyz="0.02556 0.00281 0.00076" rpy="0 0 0"/><mass value="0.07761"/><inertia ixx="2.0696e-05" ixy="0" ixz="0" iyy="3.3631e-05" iyz="0" izz="3.3631e-05"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/LForeArm.stl"/></geometry><material name="accent"/></visual>
  </link>
  <link name="l_wrist">
    <inertial><origin xyz="0.03434 -0.00088 0.00308" rpy="0 0 0"/><mass value="0.18533"/><inertia ixx="6.33211e-05" ixy="0" ixz="0" iyy="0.000137453" iyz="0" izz="0.000123553"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/l_wrist.stl"/></geometry><material name="body"/></visual>
  </link>
  <link name="l_fingers">
  </link>
  <link name="l_hand">
  </link>
  <link name="RShoulder">
    <inertial><origin xyz="-0.00165 0.02663 0.00014" rpy="0 0 0"/><mass value="0.09304"/><inertia ixx="3.17887e-05" ixy="0" ixz="0" iyy="2.48107e-05" iyz="0" izz="3.17887e-05"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/RShoulder.stl"/></geometry><material name="body"/></visual>
  </link>
  <link name="RBicep">
    <inertial><origin xyz="0.02455 -0.00563 0.0033" rpy="0 0 0"/><mass value="0.15777"/><inertia ixx="6.57375e-05" ixy="0" ixz="0" iyy="0.000191954" iyz="0" izz="0.000191954"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/RBicep.stl"/></geometry><material name="accent"/></visual>
  </link>
  <link name="RElbow">
    <inertial><origin xyz="-0.02744 -0 -0.00014" rpy="0 0 0"/><mass value="0.06483"/><inertia ixx="1.7288e-05" ixy="0" ixz="0" iyy="2.21503e-05" iyz="0" izz="2.21503e-05"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/RElbow.stl"/></geometry><material name="body"/></visual>
  </link>
  <link name="RForeArm">
    <inertial><origin xyz="0.02556 -0.00281 0.00076" rpy="0 0 0"/><mass value="0.07761"/><inertia ixx="2.0696e-05" ixy="0" ixz="0" iyy="3.3631e-05" iyz="0" izz="3.3631e-05"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/RForeArm.stl"/></geometry><material name="accent"/></visual>
  </link>
  <link name="r_wrist">
    <inertial><origin xyz="0.03434 0.00088 0.00308" rpy="0 0 0"/><mass value="0.18533"/><inertia ixx="6.33211e-05" ixy="0" ixz="0" iyy="0.000137453" iyz="0" izz="0.000123553"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/r_wrist.stl"/></geometry><material name="body"/></visual>
  </link>
  <link name="r_fingers">
  </link>
  <link name="r_hand">
  </link>
  <link name="LPelvis">
    <inertial><origin xyz="-0.00781 -0.01114 0.02661" rpy="0 0 0"/><mass value="0.06981"/><inertia ixx="2.90875e-05" ixy="0" ixz="0" iyy="2.90875e-05" iyz="0" izz="2.90875e-05"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/LPelvis.stl"/></geometry><material name="body"/></visual>
  </link>
  <link name="LHip">
    <inertial><origin xyz="-0.01549 0.00029 -0.00515" rpy="0 0 0"/><mass value="0.14053"/><inertia ixx="5.85542e-05" ixy="0" ixz="0" iyy="7.14361e-05" iyz="0" izz="7.14361e-05"/></inertial>
  </link>
  <link name="LThigh">
    <inertial><origin xyz="0.00138 0.00221 -0.05373" rpy="0 0 0"/><mass value="0.38968"/><inertia ixx="0.000626735" ixy="0" ixz="0" iyy="0.000626735" iyz="0" izz="0.000318239"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/LThigh.stl"/></geometry><material name="accent"/></visual>
  </link>
  <link name="LTibia">
    <inertial><origin xyz="0.00453 0.00225 -0.04936" rpy="0 0 0"/><mass value="0.30142"/><inertia ixx="0.000394358" ixy="0" ixz="0" iyy="0.000394358" iyz="0" izz="0.000180852"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/LTibia.stl"/></geometry><material name="accent"/></visual>
  </link>
  <link name="LAnklePitch">
    <inertial><origin xyz="0.00045 0.00029 0.00685" rpy="0 0 0"/><mass value="0.13416"/><inertia ixx="5.59e-05" ixy="0" ixz="0" iyy="5.59e-05" iyz="0" izz="5.59e-05"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/LAnklePitch.stl"/></geometry><material name="body"/></visual>
  </link>
  <link name="l_ankle">
    <inertial><origin xyz="0.02542 0.0033 -0.03239" rpy="0 0 0"/><mass value="0.17184"/><inertia ixx="0.000146694" ixy="0" ixz="0" iyy="0.000388774" iyz="0" izz="0.000463868"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/l_ankle.stl"/></geometry><material name="accent"/></visual>
  </link>
  <link name="l_sole">
  </link>
  <link name="RPelvis">
    <inertial><origin xyz="-0.00781 0.01114 0.02661" rpy="0 0 0"/><mass value="0.06981"/><inertia ixx="2.90875e-05" ixy="0" ixz="0" iyy="2.90875e-05" iyz="0" izz="2.90875e-05"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/RPelvis.stl"/></geometry><material name="body"/></visual>
  </link>
  <link name="RHip">
    <inertial><origin xyz="-0.01549 -0.00029 -0.00515" rpy="0 0 0"/><mass value="0.14053"/><inertia ixx="5.85542e-05" ixy="0" ixz="0" iyy="7.14361e-05" iyz="0" izz="7.14361e-05"/></inertial>
  </link>
  <link name="RThigh">
    <inertial><origin xyz="0.00138 -0.00221 -0.05373" rpy="0 0 0"/><mass value="0.38968"/><inertia ixx="0.000626735" ixy="0" ixz="0" iyy="0.000626735" iyz="0" izz="0.000318239"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/RThigh.stl"/></geometry><material name="accent"/></visual>
  </link>
  <link name="RTibia">
    <inertial><origin xyz="0.00453 -0.00225 -0.04936" rpy="0 0 0"/><mass value="0.30142"/><inertia ixx="0.000394358" ixy="0" ixz="0" iyy="0.000394358" iyz="0" izz="0.000180852"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/RTibia.stl"/></geometry><material name="accent"/></visual>
  </link>
  <link name="RAnklePitch">
    <inertial><origin xyz="0.00045 -0.00029 0.00685" rpy="0 0 0"/><mass value="0.13416"/><inertia ixx="5.59e-05" ixy="0" ixz="0" iyy="5.59e-05" iyz="0" izz="5.59e-05"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/RAnklePitch.stl"/></geometry><material name="body"/></visual>
  </link>
  <link name="r_ankle">
    <inertial><origin xyz="0.02542 -0.0033 -0.03239" rpy="0 0 0"/><mass value="0.17184"/><inertia ixx="0.000146694" ixy="0" ixz="0" iyy="0.000388774" iyz="0" izz="0.000463868"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/r_ankle.stl"/></geometry><material name="accent"/></visual>
  </link>
  <link name="r_sole">
  </link>
  <joint name="HeadYaw" type="revolute"><parent link="torso"/><child link="Neck"/><origin xyz="0 0 0.1265" rpy="0 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-2.08567" upper="2.08567" velocity="8.27" effort="1.5"/>
  </joint>
  <joint name="HeadPitch" type="revolute"><parent link="Neck"/><child link="Head"/><origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-0.67195" upper="0.51487" velocity="7.19" effort="1.5"/>
  </joint>
  <joint name="LShoulderPitch" type="revolute"><parent link="torso"/><child link="LShoulder"/><origin xyz="0 0.098 0.1" rpy="0 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-2.08567" upper="2.08567" velocity="8.27" effort="1.5"/>
  </joint>
  <joint name="LShoulderRoll" type="revolute"><parent link="LShoulder"/><child link="LBicep"/><origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-0.31416" upper="1.32645" velocity="7.19" effort="1.5"/>
  </joint>
  <joint name="LElbowYaw" type="revolute"><parent link="LBicep"/><child link="LElbow"/><origin xyz="0.105 0.015 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/><limit lower="-2.08567" upper="2.08567" velocity="8.27" effort="1.5"/>
  </joint>
  <joint name="LElbowRoll" type="revolute"><parent link="LElbow"/><child link="LForeArm"/><origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-1.54462" upper="-0.03491" velocity="7.19" effort="1.5"/>
  </joint>
  <joint name="LWristYaw" type="revolute"><parent link="LForeArm"/><child link="l_wrist"/><origin xyz="0.05595 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/><limit lower="-1.82387" upper="1.82387" velocity="24.6" effort="1.5"/>
  </joint>
  <joint name="LHand" type="revolute"><parent link="l_wrist"/><child link="l_fingers"/><origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/><limit lower="0.0" upper="1.0" velocity="8.33" effort="1.5"/>
  </joint>
  <joint name="l_hand_fixed" type="fixed"><parent link="l_wrist"/><child link="l_hand"/><origin xyz="0.05775 0 -0.01231" rpy="0 0 0"/>
  </joint>
  <joint name="RShoulderPitch" type="revolute"><parent link="torso"/><child link="RShoulder"/><origin xyz="0 -0.098 0.1" rpy="0 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-2.08567" upper="2.08567" velocity="8.27" effort="1.5"/>
  </joint>
  <joint name="RShoulderRoll" type="revolute"><parent link="RShoulder"/><child link="RBicep"/><origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-1.32645" upper="0.31416" velocity="7.19" effort="1.5"/>
  </joint>
  <joint name="RElbowYaw" type="revolute"><parent link="RBicep"/><child link="RElbow"/><origin xyz="0.105 -0.015 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/><limit lower="-2.08567" upper="2.08567" velocity="8.27" effort="1.5"/>
  </joint>
  <joint name="RElbowRoll" type="revolute"><parent link="RElbow"/><child link="RForeArm"/><origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/><limit lower="0.03491" upper="1.54462" velocity="7.19" effort="1.5"/>
  </joint>
  <joint name="RWristYaw" type="revolute"><parent link="RForeArm"/><child link="r_wrist"/><origin xyz="0.05595 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/><limit lower="-1.82387" upper="1.82387" velocity="24.6" effort="1.5"/>
  </joint>
  <joint name="RHand" type="revolute"><parent link="r_wrist"/><child link="r_fingers"/><origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/><limit lower="0.0" upper="1.0" velocity="8.33" effort="1.5"/>
  </joint>
  <joint name="r_hand_fixed" type="fixed"><parent link="r_wrist"/><child link="r_hand"/><origin xyz="0.05775 0 -0.01231" rpy="0 0 0"/>
  </joint>
  <joint name="LHipYawPitch" type="revolute"><parent link="torso"/><child link="LPelvis"/><origin xyz="0 0.05 -0.085" rpy="0 0 0"/>
    <axis xyz="0 0.707107 -0.707107"/><limit lower="-1.14529" upper="0.74072" velocity="4.16" effort="1.5"/>
  </joint>
  <joint name="LHipRoll" type="revolute"><parent link="LPelvis"/><child link="LHip"/><origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/><limit lower="-0.37944" upper="0.79046" velocity="4.16" effort="1.5"/>
  </joint>
  <joint name="LHipPitch" type="revolute"><parent link="LHip"/><child link="LThigh"/><origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-1.53589" upper="0.48398" velocity="6.4" effort="1.5"/>
  </joint>
  <joint name="LKneePitch" type="revolute"><parent link="LThigh"/><child link="LTibia"/><origin xyz="0 0 -0.1" rpy="0 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-0.09233" upper="2.11255" velocity="6.4" effort="1.5"/>
  </joint>
  <joint name="LAnklePitch" type="revolute"><parent link="LTibia"/><child link="LAnklePitch"/><origin xyz="0 0 -0.1029" rpy="0 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-1.18944" upper="0.92258" velocity="6.4" effort="1.5"/>
  </joint>
  <joint name="LAnkleRoll" type="revolute"><parent link="LAnklePitch"/><child link="l_ankle"/><origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/><limit lower="-0.39776" upper="0.76899" velocity="4.16" effort="1.5"/>
  </joint>
  <joint name="l_sole_fixed" type="fixed"><parent link="l_ankle"/><child link="l_sole"/><origin xyz="0 0 -0.04519" rpy="0 0 0"/>
  </joint>
  <joint name="RHipYawPitch" type="revolute"><parent link="torso"/><child link="RPelvis"/><origin xyz="0 -0.05 -0.085" rpy="0 0 0"/>
    <axis xyz="0 0.707107 0.707107"/><limit lower="-1.14529" upper="0.74072" velocity="4.16" effort="1.5"/>
    <mimic joint="LHipYawPitch" multiplier="1" offset="0"/>
  </joint>
  <joint name="RHipRoll" type="revolute"><parent link="RPelvis"/><child link="RHip"/><origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/><limit lower="-0.79046" upper="0.37944" velocity="4.16" effort="1.5"/>
  </joint>
  <joint name="RHipPitch" type="revolute"><parent link="RHip"/><child link="RThigh"/><origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-1.53589" upper="0.48398" velocity="6.4" effort="1.5"/>
  </joint>
  <joint name="RKneePitch" type="revolute"><parent link="RThigh"/><child link="RTibia"/><origin xyz="0 0 -0.1" rpy="0 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-0.09233" upper="2.11255" velocity="6.4" effort="1.5"/>
  </joint>
  <joint name="RAnklePitch" type="revolute"><parent link="RTibia"/><child link="RAnklePitch"/><origin xyz="0 0 -0.1029" rpy="0 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-1.1863" upper="0.93201" velocity="6.4" effort="1.5"/>
  </joint>
  <joint name="RAnkleRoll" type="revolute"><parent link="RAnklePitch"/><child link="r_ankle"/><origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/><limit lower="-0.76899" upper="0.39776" velocity="4.16" effort="1.5"/>
  </joint>
  <joint name="r_sole_fixed" type="fixed"><parent link="r_ankle"/><child link="r_sole"/><origin xyz="0 0 -0.04519" rpy="0 0 0"/>
  </joint>
</robot>
