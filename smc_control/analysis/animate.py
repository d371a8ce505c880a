"""
``smc_control animate``: the plant of a recorded run moving, drawn from its own description.

Each frame draws the robot's URDF visual primitives (cylinders as rods, boxes
by their outline, spheres as balls) where Pinocchio's forward kinematics puts
them at the bag's joint positions, seen from the side (the x-z plane: the
plane of the thesis systems, gravity down); the reference pose as a grey
ghost; the active controller and the simulated time as the caption; each
input's effort as a bar against its limit (``report.effort_limits``), red at
the limit.  A description without visual geometry is drawn through its
joints.  GIF through Pillow; MP4 through ffmpeg, only where it is installed.
"""

import os
import shutil
from typing import List, Optional, Tuple

import numpy as np

from ..bag.reader import BagError, RunData

#: the drawing, in inches at DPI
SIZE, DPI = (6.4, 5.6), 80


class Skeleton:
    """A description's visual primitives, placed for any joint positions."""

    def __init__(self, urdf_text: str, joint_names):
        """Build the link frames and the visual geometry of ``urdf_text``."""
        import pinocchio
        from ..models.link_frames import LinkFrames
        self._pinocchio = pinocchio
        self.frames = LinkFrames(urdf_text, joint_names)
        self.geometry = pinocchio.buildGeomFromUrdfString(self.frames.model, urdf_text,
                                                          pinocchio.GeometryType.VISUAL)
        self.geometry_data = self.geometry.createData()

    def shapes(self, position) -> List[Tuple[str, np.ndarray, float]]:
        """
        Return the drawing at joint positions ``position`` (the bag's joint order).

        Each item is (kind, points in the x-z plane, size): ('rod', its two
        ends, radius), ('box', its outline, 0), ('ball', its centre, radius),
        ('joints', the polyline through the joints, 0) when nothing is visual.
        """
        frames = self.frames
        frames.place(position)
        self._pinocchio.updateGeometryPlacements(frames.model, frames.data, self.geometry,
                                                 self.geometry_data)
        out = []
        for placement, item in zip(self.geometry_data.oMg, self.geometry.geometryObjects):
            shape = item.geometry
            kind = type(shape).__name__
            if kind == 'Cylinder':
                ends = [placement.act(np.array([0.0, 0.0, z]))
                        for z in (-shape.halfLength, shape.halfLength)]
                out.append(('rod', np.array(ends)[:, [0, 2]], float(shape.radius)))
            elif kind == 'Box':
                half = np.asarray(shape.halfSide)
                corners = np.array([placement.act(half * np.array(signs)) for signs in
                                    np.array(np.meshgrid(*[[-1, 1]] * 3)).T.reshape(-1, 3)])
                low, high = corners[:, [0, 2]].min(axis=0), corners[:, [0, 2]].max(axis=0)
                out.append(('box', np.array([low, [high[0], low[1]], high, [low[0], high[1]],
                                             low]), 0.0))
            elif kind == 'Sphere':
                out.append(('ball', placement.translation[[0, 2]][None, :], float(shape.radius)))
        if not out:
            points = [np.zeros(3)] + [placement.translation
                                      for placement in frames.data.oMi[1:]]
            out.append(('joints', np.array(points)[:, [0, 2]], 0.0))
        return out


def skeleton_of(run: RunData) -> Skeleton:
    """Return the skeleton of the plant a bag recorded (its /run_config gives the plant)."""
    from .report import recorded_config
    cfg = recorded_config(run)
    if cfg is None:
        raise BagError(f'{run.path} has no /run_config this package reads: the plant to draw '
                       'is unknown')
    if cfg.system.urdf is None:
        raise BagError(f'the {cfg.system.name} system has no description to draw')
    return Skeleton(cfg.system.urdf(cfg.simulated_plant()), run.joint_names)


def frame_rows(run: RunData, fps: float, speed: float) -> np.ndarray:
    """Return the bag row of each frame: ``speed`` simulated seconds per wall second."""
    times = np.arange(run.time[0], run.time[-1] + 1e-12, speed / fps)
    rows = np.searchsorted(run.time, times, side='right') - 1
    return np.clip(rows, 0, len(run.time) - 1)


def controller_at(run: RunData, t: float) -> str:
    """Return the controller in the loop at time ``t``."""
    active = [name for at, name in run.switches if at <= t + 1e-12]
    if active:
        return active[-1]
    return next(iter(run.commands), 'unknown')


class Drawing:
    """One matplotlib figure whose artists each frame moves."""

    def __init__(self, run: RunData, skeleton: Skeleton, limits: Optional[np.ndarray]):
        """Lay out the robot panel, the caption and the effort bars."""
        import matplotlib
        matplotlib.use('Agg')
        from matplotlib.figure import Figure
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        self.run, self.skeleton = run, skeleton
        self.figure = Figure(figsize=SIZE, dpi=DPI)
        self.canvas = FigureCanvasAgg(self.figure)
        self.axes = self.figure.add_axes([0.08, 0.3, 0.9, 0.62])
        self.bars_axes = self.figure.add_axes([0.25, 0.05, 0.7, 0.17])
        self.axes.set_aspect('equal')
        self.axes.set_xlabel('x [m]')
        self.axes.set_ylabel('z [m]')
        self.axes.grid(alpha=0.3)
        self._set_limits()
        self.ghost = [self._artist(kind, ghost=True) for kind, _, _ in
                      skeleton.shapes(run.ref_position[0])]
        self.robot = [self._artist(kind) for kind, _, _ in skeleton.shapes(run.position[0])]
        self.caption = self.axes.set_title('')
        n = run.effort.shape[1]
        self.limits = limits if limits is not None else np.full(n, np.inf)
        labels = [f'u{i}' for i in range(n)]
        self.bars = self.bars_axes.barh(labels, np.zeros(n), color='tab:blue')
        self.bars_axes.set_xlim(-1.0, 1.0)
        self.bars_axes.axvline(0.0, color='black', linewidth=0.5)
        self.bars_axes.set_xlabel('effort / limit')
        self.bars_axes.invert_yaxis()
        # the axes, ticks and labels are drawn once; each frame redraws only what moves
        self.moving = self.ghost + self.robot + [self.caption] + list(self.bars)
        for artist in self.moving:
            artist.set_animated(True)
        self.canvas.draw()
        self.background = self.canvas.copy_from_bbox(self.figure.bbox)

    def _set_limits(self):
        run, rows = self.run, np.linspace(0, len(self.run.time) - 1, 50).astype(int)
        points = [points for row in rows for source in (run.position, run.ref_position)
                  if np.all(np.isfinite(source[row]))
                  for _, points, _ in self.skeleton.shapes(source[row])]
        every = np.vstack(points)
        low, high = every.min(axis=0), every.max(axis=0)
        margin = 0.1 * max(float(np.max(high - low)), 0.2)
        self.axes.set_xlim(low[0] - margin, high[0] + margin)
        self.axes.set_ylim(low[1] - margin, high[1] + margin)

    def _artist(self, kind, ghost=False):
        style = {'color': 'lightgrey' if ghost else 'tab:blue', 'solid_capstyle': 'round'}
        if kind == 'ball':
            return self.axes.plot([], [], 'o', markersize=12, zorder=1 if ghost else 3,
                                  color=style['color'])[0]
        width = 2 if ghost or kind in ('box', 'joints') else 5
        marker = 'o' if kind == 'joints' else None
        return self.axes.plot([], [], linewidth=width, marker=marker, zorder=1 if ghost else 2,
                              linestyle='--' if ghost else '-', **style)[0]

    def draw(self, row: int) -> np.ndarray:
        """Draw the bag's row ``row``; return the frame as RGB pixels."""
        run = self.run
        for artists, source in ((self.ghost, run.ref_position), (self.robot, run.position)):
            visible = bool(np.all(np.isfinite(source[row])))
            shapes = self.skeleton.shapes(source[row]) if visible else []
            for artist, (_, points, _) in zip(artists, shapes):
                artist.set_data(points[:, 0], points[:, 1])
            for artist in artists:
                artist.set_visible(visible)
        t = float(run.time[row])
        self.caption.set_text(f'{controller_at(run, t)}    t = {t:.2f} s')
        share = run.effort[row] / self.limits
        for bar, value in zip(self.bars, share):
            bar.set_width(float(np.clip(value, -1.0, 1.0)))
            bar.set_color('tab:red' if abs(value) >= 1.0 - 1e-12 else 'tab:blue')
        self.canvas.restore_region(self.background)
        for artist in self.moving:
            self.figure.draw_artist(artist)
        return np.asarray(self.canvas.buffer_rgba())[:, :, :3].copy()


def animate(run: RunData, out: str, fps: float = 25.0, speed: float = 1.0,
            force: bool = False, progress=None) -> int:
    """Write the animation of ``run`` to ``out`` (.gif or .mp4); return its frame count."""
    from .report import effort_limits
    from ..outputs import OutputError, writing
    extension = os.path.splitext(out)[1].lower()
    if extension not in ('.gif', '.mp4'):
        raise OutputError(f'{out}: write a .gif or an .mp4')
    if extension == '.mp4' and shutil.which('ffmpeg') is None:
        raise OutputError(f'{out}: an MP4 needs ffmpeg, which is not installed here; write a '
                          '.gif')
    drawing = Drawing(run, skeleton_of(run), effort_limits(run))
    rows = frame_rows(run, fps, speed)
    with writing(out, 'file', force) as path:
        if extension == '.gif':
            _write_gif(drawing, rows, path, fps, progress)
        else:
            _write_mp4(drawing, rows, path, fps, progress)
    return len(rows)


def _write_gif(drawing, rows, path, fps, progress):
    from PIL import Image
    frames = []
    for i, row in enumerate(rows):
        frames.append(Image.fromarray(drawing.draw(row)).quantize(colors=64))
        if progress:
            progress((i + 1) / len(rows))
    with open(path, 'wb') as stream:
        frames[0].save(stream, format='GIF', save_all=True, append_images=frames[1:],
                       duration=int(round(1000.0 / fps)), loop=0)


def _write_mp4(drawing, rows, path, fps, progress):
    import subprocess
    height, width, _ = drawing.draw(rows[0]).shape
    command = ['ffmpeg', '-loglevel', 'error', '-y', '-f', 'rawvideo', '-pix_fmt', 'rgb24',
               '-s', f'{width}x{height}', '-r', f'{fps:g}', '-i', '-', '-pix_fmt', 'yuv420p',
               '-vf', 'pad=ceil(iw/2)*2:ceil(ih/2)*2', '-f', 'mp4', path]
    encoder = subprocess.Popen(command, stdin=subprocess.PIPE)
    try:
        for i, row in enumerate(rows):
            encoder.stdin.write(drawing.draw(row).tobytes())
            if progress:
                progress((i + 1) / len(rows))
    finally:
        encoder.stdin.close()
        if encoder.wait() != 0:
            raise OSError(f'ffmpeg exited with {encoder.returncode}')
