<!-- expect: joint 'shoulder': limit velocity: expected a value >= 0, got -2.0 -->
<robot name="arm">
  <link name="base"/>
  <link name="upper"><inertial><mass value="1.0"/><origin xyz="0.1 0 0"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/><origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="-2"/></joint>
</robot>
