<!--
  One process: pendulum_sim runs the inverted pendulum (thesis 4.1-4.2) and its controllers,
  the reference node and every controller of the system as separate nodes; the launch
  ends when the plant does (a finite run).
  ros2 launch smc_control pendulum_sim.launch.xml duration:=5.0 bag:=runs/pendulum_sim
-->
<launch>
  <arg name="params_file" default="$(find-pkg-share smc_control)/config/pendulum.yaml"
       description="params file of every node"/>
  <arg name="controller" default="smc" description="the controller in the loop at start"/>
  <arg name="mode" default="lockstep" description="lockstep or realtime"/>
  <arg name="real_time_factor" default="0.0"
       description="sim seconds per wall second (lockstep: 0 is as fast as possible)"/>
  <arg name="duration" default="10.0" description="simulated seconds (0: until stopped)"/>
  <arg name="bag" default="" description="record the run to this new bag directory"/>
  <!-- no name=: launch would remap every node of the process to it -->
  <node pkg="smc_control" exec="pendulum_sim" output="screen" on_exit="shutdown">
    <param from="$(var params_file)"/>
    <param name="controller" value="$(var controller)"/>
    <param name="mode" value="$(var mode)"/>
    <param name="real_time_factor" value="$(var real_time_factor)"/>
    <param name="duration" value="$(var duration)"/>
    <param name="bag" value="$(var bag)"/>
  </node>
</launch>
