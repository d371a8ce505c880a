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
