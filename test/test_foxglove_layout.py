"""The shipped Foxglove layouts: what `make config` writes, naming what each plant's bag has."""

import json
import os
import re

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest
from ros_helpers import ROOT
from smc_control.descriptions import foxglove

pytestmark = pytest.mark.ros
FOLDER = os.path.join(ROOT, 'foxglove')


def shipped(executable):
    with open(os.path.join(FOLDER, f'{executable}.json')) as stream:
        return json.load(stream)


@pytest.mark.parametrize('executable', sorted(foxglove.PLANTS))
def test_the_shipped_layout_is_what_make_config_writes(executable):
    assert shipped(executable) == foxglove.layout(executable, ROOT)


def panels_of(tree):
    """Return the panel ids a layout tree places."""
    if isinstance(tree, str):
        return [tree]
    return panels_of(tree['first']) + panels_of(tree['second'])


def value_at(message, path):
    """Follow a Foxglove message path (``field.sub[3].x``) into a decoded message."""
    for name, index in re.findall(r'(\w+)(?:\[(\d+)\])?', path):
        message = getattr(message, name)
        if index:
            message = message[int(index)]
    return message


@pytest.mark.parametrize('executable', sorted(foxglove.PLANTS))
def test_every_topic_and_field_of_the_layout_is_in_a_bag_of_its_plant(
        procs, tmp_path, executable):
    layout = shipped(executable)
    panels = layout['configById']
    assert sorted(panels_of(layout['layout'])) == sorted(panels)
    system, params = foxglove.PLANTS[executable]
    bag = tmp_path / 'bag'
    arguments = ['--params-file', os.path.join(ROOT, params)] if params else []
    # paced, long enough for a /diagnostics report (once a wall second)
    sim = procs.start(executable, '--ros-args', *arguments, '-p', 'duration:=1.5',
                      '-p', 'real_time_factor:=1.0', '-p', f'bag:={bag}')
    assert procs.wait(sim, timeout=120) == 0, procs.output(sim)
    first = {}
    with open(next(bag.glob('*.mcap')), 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, _, decoded in reader.iter_decoded_messages():
            first.setdefault(channel.topic, decoded)
    paths = [path['value'] for panel in panels.values() for path in panel.get('paths', [])]
    assert paths
    for path in paths:
        topic, _, fields = path.partition('.')
        assert topic in first, path
        assert isinstance(value_at(first[topic], fields), float), path
    three_d = panels['3D!robot']
    assert three_d['layers']['urdf']['topic'] in first and set(three_d['topics']) <= set(first)
    frames = {t.child_frame_id for t in first['/tf'].transforms} | {'base_link'}
    assert three_d['followTf'] in frames
    assert panels['DiagnosticSummary!loop']['topicToRender'] in first
