"""
The control laws of the thesis, plain numpy on single and batched states.

``base`` holds what every controller shares (parameters, internals, the
per-joint gains of an n-joint arm); each other module is one law: SMC,
RBF-SMC, computed torque and backstepping on the arm, backstepping SMC and
RBF on the pendulum, SMC and RBF-SMC on the cart-pole.  A system registers
its controllers in ``systems.py``.
"""
