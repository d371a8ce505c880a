"""
The two ways a controller swap treats a new controller it cannot activate (ros2_control's names).

``strict`` refuses the swap; ``best_effort`` deactivates the old controller
and runs on with zero effort.  A module of its own so that the
``switch_controller`` command can name them without loading the models.
"""

STRICT, BEST_EFFORT = 'strict', 'best_effort'
