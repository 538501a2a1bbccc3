"""rosbag2's bag metadata (``metadata.yaml``, version 9) for the ``rosbag2`` MCAP metadata record.

rosbag2's MCAP reader takes the topics' QoS and message counts from this record; Jazzy
writes version 9 (QoS policies as strings). Used by the launch log when it opens and
closes a file and by the salvage of an unfinished one.
"""

from __future__ import annotations

import yaml

from . import msg_definitions, qos_yaml

#: rosbag2 bag metadata version the ``rosbag2`` record declares (Jazzy: 9, QoS policies as strings).
BAG_METADATA_VERSION = 9
ROS_DISTRO = "jazzy"


def bag_metadata(file_name: str, topics: list[tuple[str, str, str, int]], start_ns: int, end_ns: int) -> str:
    """rosbag2_storage's BagMetadata YAML, version 9: ``topics`` as (name, type, qos YAML, count)."""
    total = sum(t[3] for t in topics)
    duration = max(0, end_ns - start_ns) if total else 0
    meta = {
        "version": BAG_METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start_ns},
        "message_count": total,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": name,
                    "type": type_name,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": qos_yaml.parse(qos),
                    "type_description_hash": msg_definitions.type_hash(type_name),
                },
                "message_count": count,
            }
            for name, type_name, qos, count in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [
            {
                "path": file_name,
                "starting_time": {"nanoseconds_since_epoch": start_ns},
                "duration": {"nanoseconds": duration},
                "message_count": total,
            }
        ],
        "custom_data": None,
        "ros_distro": ROS_DISTRO,
    }
    return yaml.safe_dump(meta, sort_keys=False)
