"""
The transforms of a robot's links, from its description: what TF carries.

For every joint of a URDF (movable or fixed), the transform from its parent
link's frame to its child link's frame, as robot_state_publisher gives them:
movable joints at each state (``/tf``), fixed joints once (``/tf_static``).
Pinocchio's forward kinematics places every link frame; each transform is
the parent's placement inverted times the child's, so a chain of URDF links
joined by fixed joints comes out right too.
"""

from typing import List, Sequence, Tuple
import xml.etree.ElementTree as ElementTree

import numpy as np

#: (parent link, child link, translation xyz, rotation quaternion xyzw)
Transform = Tuple[str, str, np.ndarray, np.ndarray]


class LinkFrames:
    """The link frames of one description, at any joint positions."""

    def __init__(self, urdf_text: str, joint_names: Sequence[str]):
        """Build the Pinocchio model of ``urdf_text``; ``joint_names`` order the positions."""
        import pinocchio
        self._pinocchio = pinocchio
        self.model = pinocchio.buildModelFromXML(urdf_text)
        self.data = self.model.createData()
        names = list(self.model.names)[1:]
        self.order = [list(joint_names).index(name) for name in names]
        robot = ElementTree.fromstring(urdf_text)
        self.moving, self.fixed = [], []
        placements = self.data.oMf  # each element, held, follows the placements as they move
        for joint in robot.findall('joint'):
            pair = (joint.find('parent').get('link'), joint.find('child').get('link'))
            frames = tuple(placements[self.model.getFrameId(link)] for link in pair)
            (self.fixed if joint.get('type') == 'fixed' else self.moving).append((pair, frames))

    @property
    def pairs(self) -> List[Tuple[str, str]]:
        """Return (parent, child) of each movable joint, in the order of :meth:`transforms`."""
        return [pair for pair, _ in self.moving]

    @property
    def static_pairs(self) -> List[Tuple[str, str]]:
        """Return (parent, child) of each fixed joint, in the order of :meth:`static`."""
        return [pair for pair, _ in self.fixed]

    def place(self, position) -> None:
        """Place every link (and joint) frame at ``position`` (the caller's joint order)."""
        q = np.asarray(position, dtype=float)[self.order]
        self._pinocchio.framesForwardKinematics(self.model, self.data, q)

    def _relative(self, joints) -> List[List[float]]:
        """Return translation and quaternion (7 numbers) of each joint's child in its parent."""
        as_numbers = self._pinocchio.SE3ToXYZQUAT  # x, y, z; quaternion x, y, z, w
        return [as_numbers(parent.actInv(child)).tolist() for _, (parent, child) in joints]

    def transforms(self, position) -> List[List[float]]:
        """Return each movable joint's transform at ``position`` (the caller's joint order)."""
        self.place(position)
        return self._relative(self.moving)

    def static(self) -> List[List[float]]:
        """Return each fixed joint's transform (they do not depend on the joint positions)."""
        self.place(np.zeros(self.model.nq))
        return self._relative(self.fixed)
