<?xml version="1.0"?>
<!-- One joint's drive: the ROS transmission (gear ratio) and the ptpopt
     extension element (motor data), as in robots/planar_2r.urdf. -->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro" xmlns:ptpopt="urn:ptpopt:drive">
  <xacro:macro name="drive" params="joint reduction">
    <transmission name="${joint}_transmission">
      <type>transmission_interface/SimpleTransmission</type>
      <joint name="${joint}"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
      <actuator name="${joint}_motor"><mechanicalReduction>${reduction}</mechanicalReduction></actuator>
    </transmission>
    <ptpopt:drive joint="${joint}" rotor_inertia="6e-7" torque_constant="1.5"
                  back_emf_constant="1.5" resistance="1.5" inductance="0"
                  efficiency="1" motor_speed_limit="418.87902047863906"/>
  </xacro:macro>
</robot>
