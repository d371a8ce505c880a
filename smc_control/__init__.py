"""
Sliding mode and RBF neural adaptive control for a two-link arm and an inverted pendulum.

The numerical core (``models``, ``controllers``, ``trajectories``, ``simulation``)
is plain numpy and imports nothing from ROS; ``nodes`` adapts it to ROS 2 topics
and parameters; ``bag`` and ``analysis`` read and study recorded runs.
"""

__version__ = '0.1.0'
