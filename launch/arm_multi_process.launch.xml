<!--
  The multi-process layout: the plant alone (plant_only), the reference node and
  each arm controller in a process of its own, and, with record:=true, the
  recorder (in lockstep the plant then waits for it, so that it keeps every
  message). Swap controllers with: ros2 param set /arm_sim controller rbf_smc
  ros2 launch smc_control arm_multi_process.launch.xml duration:=5.0 record:=true bag:=runs/multi
-->
<launch>
  <arg name="params_file" default="$(find-pkg-share smc_control)/config/arm.yaml"
       description="params file of every node"/>
  <arg name="controller" default="smc" description="the controller in the loop at start"/>
  <arg name="mode" default="lockstep" description="lockstep or realtime"/>
  <arg name="real_time_factor" default="0.0"
       description="sim seconds per wall second (lockstep: 0 is as fast as possible)"/>
  <arg name="duration" default="10.0" description="simulated seconds (0: until stopped)"/>
  <arg name="record" default="false" description="start the recorder too"/>
  <arg name="bag" default="runs/multi" description="the recorder's new bag directory"/>
  <node pkg="smc_control" exec="arm_sim" name="arm_sim" output="screen" on_exit="shutdown">
    <param from="$(var params_file)"/>
    <param name="plant_only" value="true"/>
    <param name="controller" value="$(var controller)"/>
    <param name="mode" value="$(var mode)"/>
    <param name="real_time_factor" value="$(var real_time_factor)"/>
    <param name="duration" value="$(var duration)"/>
    <param name="wait_for_recorder" value="$(var record)"/>
  </node>
  <node pkg="smc_control" exec="reference" name="reference" output="screen">
    <param from="$(var params_file)"/>
    <param name="system" value="arm"/>
  </node>
  <node pkg="smc_control" exec="controller" name="smc" output="screen">
    <param from="$(var params_file)"/>
    <param name="system" value="arm"/>
    <param name="type" value="smc"/>
  </node>
  <node pkg="smc_control" exec="controller" name="rbf_smc" output="screen">
    <param from="$(var params_file)"/>
    <param name="system" value="arm"/>
    <param name="type" value="rbf_smc"/>
  </node>
  <node pkg="smc_control" exec="controller" name="computed_torque" output="screen">
    <param from="$(var params_file)"/>
    <param name="system" value="arm"/>
    <param name="type" value="computed_torque"/>
  </node>
  <node pkg="smc_control" exec="controller" name="backstepping" output="screen">
    <param from="$(var params_file)"/>
    <param name="system" value="arm"/>
    <param name="type" value="backstepping"/>
  </node>
  <node pkg="smc_control" exec="recorder" name="recorder" output="screen" if="$(var record)">
    <param name="bag" value="$(var bag)"/>
  </node>
</launch>
