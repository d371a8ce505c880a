"""``smc_control animate``: frames, size, and the robot drawn where the bag says it was."""

import math
import os
import shutil

import numpy as np
from PIL import Image
import pytest
from smc_control.analysis import animate
from smc_control.analysis.report import effort_limits
from smc_control.bag.reader import read_run
from smc_control.cli import main


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    base = tmp_path_factory.mktemp('animate')
    for system in ('arm', 'cartpole'):
        assert main(['simulate', '--quiet', '--system', system, '--controller', 'smc',
                     '--duration', '2', '--bag', str(base / system)]) == 0
    return base


def test_the_gif_has_a_frame_per_step_of_its_clock_and_the_drawing_s_size(bags, capsys):
    out = bags / 'arm.gif'
    assert main(['animate', str(bags / 'arm'), '--out', str(out), '--fps', '10',
                 '--speed', '0.5']) == 0
    assert '40 frames in' in capsys.readouterr().err
    with Image.open(out) as gif:  # 2 s of simulated time at half speed, 10 frames a second
        assert gif.n_frames == 40
        assert gif.size == (round(animate.SIZE[0] * animate.DPI),
                            round(animate.SIZE[1] * animate.DPI))
        assert gif.info['duration'] == 100
    assert main(['animate', str(bags / 'arm'), '--out', str(out)]) == 2  # never overwritten
    assert 'exists already' in capsys.readouterr().err


def test_the_arm_is_drawn_where_its_joint_angles_put_it(bags):
    run = read_run(str(bags / 'arm'))
    drawing = animate.Drawing(run, animate.skeleton_of(run), effort_limits(run))
    l1 = l2 = 1.0  # the thesis arm's links (its defaults)
    for row in (0, 500, 1999):
        drawing.draw(row)
        q1, q2 = run.position[row]
        elbow = np.array([l1 * math.cos(q1), l1 * math.sin(q1)])
        tip = elbow + l2 * np.array([math.cos(q1 + q2), math.sin(q1 + q2)])
        drawn = [np.column_stack(artist.get_data()) for artist in drawing.robot]
        rods = [points for points in drawn if len(points) == 2]
        balls = [points[0] for points in drawn if len(points) == 1]
        np.testing.assert_allclose(rods[0], [[0.0, 0.0], elbow], atol=1e-12)
        np.testing.assert_allclose(rods[1], [elbow, tip], atol=1e-12)
        np.testing.assert_allclose(balls, [elbow, tip], atol=1e-12)  # the point masses
        assert drawing.caption.get_text() == f'smc    t = {run.time[row]:.2f} s'
        # the bar: the effort against the arm's limit, 1000 N m (effort_limit)
        assert drawing.bars[0].get_width() == pytest.approx(run.effort[row, 0] / 1000.0)


def test_the_cart_moves_with_its_position_and_the_pole_with_its_angle(bags):
    run = read_run(str(bags / 'cartpole'))
    skeleton = animate.skeleton_of(run)
    row = 1500
    x, phi = run.position[row]
    shapes = {kind: points for kind, points, _ in skeleton.shapes(run.position[row])}
    outline = shapes['box']
    np.testing.assert_allclose((outline.min(axis=0) + outline.max(axis=0))[0] / 2, x, atol=1e-12)
    bottom, top = shapes['rod']
    np.testing.assert_allclose(bottom, [x, 0.0], atol=1e-12)
    # the pole tips toward -x for a positive angle (models.cartpole)
    length = np.hypot(*(top - bottom))
    np.testing.assert_allclose(top - bottom, length * np.array([-math.sin(phi), math.cos(phi)]),
                               atol=1e-12)


def test_an_mp4_needs_ffmpeg_and_other_formats_are_refused(bags, capsys):
    out = bags / 'arm.mp4'
    code = main(['animate', str(bags / 'arm'), '--out', str(out), '--fps', '5'])
    if shutil.which('ffmpeg') is None:
        assert code == 2 and 'needs ffmpeg' in capsys.readouterr().err
        assert not out.exists()
    else:
        assert code == 0 and out.stat().st_size > 0
    assert main(['animate', str(bags / 'arm'), '--out', str(bags / 'arm.avi')]) == 2
    assert 'write a .gif or an .mp4' in capsys.readouterr().err
    assert not [name for name in os.listdir(bags) if name.endswith('.tmp')]
