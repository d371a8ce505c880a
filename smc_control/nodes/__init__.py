"""
ROS 2 nodes: thin adapters from topics and parameters to the numpy core.

``plant_node`` simulates a system and owns time (/clock); ``reference_node``
publishes the desired trajectory; ``controller_node`` wraps one controller;
``recorder_node`` writes any run to a bag; ``launch`` brings a whole loop up in
one process (``arm_sim``, ``pendulum_sim``, ``cartpole_sim``); ``switch``
changes the active controller from a shell without ros2cli.
"""
