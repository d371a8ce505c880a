<!--
  One process: robot_sim runs the UR5e scenario (config/ur5e.yaml: a 20 % heavier
  true arm, friction) through Pinocchio, the reference node and every controller of
  the system as separate nodes; the launch ends when the plant does (a finite run).
  Where robot_state_publisher is installed it runs beside the plant, from the same URDF,
  and gives /tf in place of the plant (robot_state_publisher:=false leaves it out).
  ros2 launch smc_control robot_sim.launch.xml duration:=5.0 bag:=runs/robot_sim
-->
<launch>
  <arg name="params_file" default="$(find-pkg-share smc_control)/config/ur5e.yaml"
       description="params file of every node"/>
  <arg name="controller" default="smc" description="the controller in the loop at start"/>
  <arg name="mode" default="lockstep" description="lockstep or realtime"/>
  <arg name="real_time_factor" default="0.0"
       description="sim seconds per wall second (lockstep: 0 is as fast as possible)"/>
  <arg name="duration" default="10.0" description="simulated seconds (0: until stopped)"/>
  <arg name="bag" default="" description="record the run to this new bag directory"/>
  <arg name="robot_state_publisher"
       default="$(eval &quot;'robot_state_publisher' in ament_index_python.get_packages_with_prefixes()&quot; ament_index_python)"
       description="start robot_state_publisher beside the plant (default: where it is installed)"/>
  <!-- no name=: launch would remap every node of the process to it -->
  <node pkg="smc_control" exec="robot_sim" output="screen" on_exit="shutdown">
    <param from="$(var params_file)"/>
    <param name="controller" value="$(var controller)"/>
    <param name="mode" value="$(var mode)"/>
    <param name="real_time_factor" value="$(var real_time_factor)"/>
    <param name="duration" value="$(var duration)"/>
    <param name="bag" value="$(var bag)"/>
    <param name="publish_tf"
           value="$(eval &quot;'$(var robot_state_publisher)'.lower() not in ('true', '1')&quot;)"/>
  </node>
  <node pkg="robot_state_publisher" exec="robot_state_publisher" output="screen"
        if="$(var robot_state_publisher)">
    <param name="robot_description" type="str"
           value="$(command 'cat $(find-pkg-share smc_control)/urdf/ur5e.urdf')"/>
  </node>
</launch>
