"""A rosbag2 bag directory's bookkeeping: topic handles, the file name and ``metadata.yaml`` (v9).

Shared by the writer (:mod:`drill_twin.bag.writer`), the repair of a failed write
(:mod:`drill_twin.bag.repair`) and ``bag recover`` (:mod:`drill_twin.bag.recover`).
"""
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Union

import yaml

from .constants import (MCAP_SUFFIX, MESSAGE_ENCODING, METADATA_FILE, METADATA_VERSION,
                        ROS_DISTRO, STORAGE_ID)
from .qos import parse_qos_yaml

__all__ = ['TopicHandle', 'bag_file_name', 'metadata_dict', 'dump_yaml', 'write_metadata_yaml']


@dataclass(frozen=True)
class TopicHandle:
    """A topic added to a :class:`BagWriter` (one MCAP channel)."""

    topic: str
    type_name: str
    channel_id: int
    qos_yaml: str
    type_hash: str


def bag_file_name(directory: Union[str, Path]) -> str:
    """Return the storage file name of a bag directory: ``<dirname>_0.mcap``."""
    return f'{Path(directory).name}_0{MCAP_SUFFIX}'


def metadata_dict(file_name: str, topics: List[TopicHandle], counts: Dict[int, int],
                  start_ns: int, end_ns: int) -> dict:
    """Build the ``rosbag2_bagfile_information`` content (metadata version 9) of a one-file bag.

    Parameters
    ----------
    file_name : str
        The ``.mcap`` file, relative to the bag directory.
    topics : list of TopicHandle
        Every channel of the file.
    counts : dict
        Message count per channel id.
    start_ns, end_ns : int
        Smallest and largest log time [ns]; ignored when there are no messages.
    """
    total = sum(counts.values())
    start = start_ns if total else 0
    duration = max(0, end_ns - start_ns) if total else 0
    return {
        'version': METADATA_VERSION,
        'storage_identifier': STORAGE_ID,
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': total,
        'topics_with_message_count': [
            {
                'topic_metadata': {
                    'name': t.topic,
                    'type': t.type_name,
                    'serialization_format': MESSAGE_ENCODING,
                    'offered_qos_profiles': parse_qos_yaml(t.qos_yaml),
                    'type_description_hash': t.type_hash,
                },
                'message_count': counts.get(t.channel_id, 0),
            }
            for t in topics
        ],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [file_name],
        'files': [{
            'path': file_name,
            'starting_time': {'nanoseconds_since_epoch': start},
            'duration': {'nanoseconds': duration},
            'message_count': total,
        }],
        'custom_data': {},
        'ros_distro': ROS_DISTRO,
    }


def dump_yaml(data: dict) -> str:
    """Return `data` as block-style YAML in insertion order (how the bag files are written)."""
    return yaml.safe_dump(data, default_flow_style=False, sort_keys=False)


def write_metadata_yaml(directory: Path, info: dict) -> Path:
    """Write ``metadata.yaml`` of a bag atomically (a temporary file, then a rename).

    Raises OSError (the temporary file removed) if it cannot be written.
    """
    tmp = directory / (METADATA_FILE + '.tmp')
    try:
        with open(tmp, 'w', encoding='utf-8') as f:
            f.write(dump_yaml({'rosbag2_bagfile_information': info}))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, directory / METADATA_FILE)
    except OSError:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise
    return directory / METADATA_FILE
