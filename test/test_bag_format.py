"""Bags as rosbag2 (Jazzy) writes them: offered QoS, type hashes, ros_distro."""

from mcap.reader import make_reader
from smc_control.bag import contract
from smc_control.bag.writer import write_result
from smc_control.config import build
from smc_control.loop.single import simulate
import yaml


def metadata_of(bag):
    return yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']


def channels_of(bag):
    with open(bag / f'{bag.name}.mcap', 'rb') as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        records = list(reader.iter_metadata())
    return {c.topic: c.metadata for c in summary.channels.values()}, records


def check_format(bag):
    metadata = metadata_of(bag)
    assert metadata['version'] == 9 and metadata['ros_distro'] == 'jazzy'
    channels, records = channels_of(bag)
    (record,) = [r for r in records if r.name == 'rosbag2']
    assert 'ros_distro: jazzy' in record.metadata['serialized_metadata']
    topics = {}
    for entry in metadata['topics_with_message_count']:
        topic = entry['topic_metadata']
        topics[topic['name']] = topic
        # the channel carries what metadata.yaml says, as rosbag2's MCAP plugin writes it
        assert yaml.safe_load(channels[topic['name']]['offered_qos_profiles']) == \
            topic['offered_qos_profiles']
        assert channels[topic['name']]['topic_type_hash'] == topic['type_description_hash']
        assert topic['type_description_hash'].startswith('RIHS01_')
        for profile in topic['offered_qos_profiles']:
            assert profile['reliability'] == 'reliable'
            assert profile['durability'] == ('transient_local' if contract.latched(
                topic['name']) else 'volatile')
    return topics


def test_offline_bag_records_the_qos_its_topics_are_offered_with(tmp_path):
    bag = tmp_path / 'offline'
    write_result(simulate(build('arm', 'smc'), duration=0.1), str(bag))
    topics = check_format(bag)
    assert len(topics['/run_config']['offered_qos_profiles']) == 1
    assert topics['/run_config']['offered_qos_profiles'][0]['durability'] == 'transient_local'
    assert topics['/joint_states']['offered_qos_profiles'][0]['durability'] == 'volatile'


def test_a_simulation_analyzes_as_its_bag_reads(tmp_path):
    """``run_of`` gives what ``read_run`` gives for the run's bag: one run type for analysis."""
    from dataclasses import fields
    import numpy as np
    from smc_control.analysis import report
    from smc_control.bag.reader import read_run, run_of
    for system, controller in (('arm', 'smc'), ('cartpole', 'rbf_smc'), ('urdf', 'backstepping')):
        result = simulate(build(system, controller), duration=0.4)
        bag = tmp_path / f'{system}_{controller}'
        write_result(result, bag)
        recorded, direct = read_run(str(bag)), run_of(result, str(bag))
        for field in fields(recorded):
            a, b = getattr(recorded, field.name), getattr(direct, field.name)
            if isinstance(a, np.ndarray):
                assert a.dtype == b.dtype and np.array_equal(a, b), field.name
            elif field.name in ('commands', 'states'):
                assert a.keys() == b.keys()
                for name in a:
                    assert np.array_equal(a[name].time, b[name].time)
                    assert np.array_equal(a[name].values, b[name].values)
                    assert a[name].labels == b[name].labels
            else:
                assert a == b, field.name
        assert report.analyze(recorded) == report.analyze(direct)


def test_the_lean_mcap_writer_writes_what_the_library_writes(tmp_path):
    """Message records, chunks, indexes and statistics byte for byte, across chunk boundaries."""
    import random
    from mcap.writer import CompressionType, Writer
    from smc_control.bag.storage import LeanMcapWriter
    rng = random.Random(5)
    calls = [(rng.randrange(3), rng.randrange(10**12), bytes(rng.randrange(256)
                                                             for _ in range(rng.randrange(400))))
             for _ in range(3000)]
    files = []
    for cls in (Writer, LeanMcapWriter):
        path = tmp_path / f'{cls.__name__}.mcap'
        with open(path, 'wb') as stream:
            writer = cls(stream, chunk_size=64 * 1024, compression=CompressionType.NONE,
                         enable_crcs=True, enable_data_crcs=True)
            writer.start(profile='ros2', library='test')
            schema = writer.register_schema('a/msg/B', 'ros2msg', b'float64 x')
            channels = [writer.register_channel(f'/t{i}', 'cdr', schema) for i in range(3)]
            for channel, t_ns, data in calls:
                writer.add_message(channels[channel], t_ns, data, t_ns, sequence=channel)
            writer.finish()
        files.append(path.read_bytes())
    assert len(files[0]) > 10 * 64 * 1024 and files[0] == files[1]
