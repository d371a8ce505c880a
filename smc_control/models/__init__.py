"""Plant models in plain numpy: the two-link arm, the inverted pendulum and the cart-pole."""

from .cartpole import CartPole
from .pendulum import InvertedPendulum
from .two_link_arm import TwoLinkArm

__all__ = ['CartPole', 'InvertedPendulum', 'TwoLinkArm']
