"""rosbag2-compatible bags in MCAP: write, read, recover, inspect, export, import CAN logs.

Modules, one concept each (docs/bags.md):

- :mod:`.metadata`: metadata.yaml (rosbag2 version 9) and QoS profile mappings;
- :mod:`.writer`: :class:`BagWriter` (folder, split files, ``ros2`` MCAP profile, flushed chunks);
- :mod:`.reader`: :class:`BagReader` (record-by-record, stops at damage with file and offset);
- :mod:`.recover`: :func:`recover_bag` (index, summary and metadata.yaml for a killed recording);
- :mod:`.info`: :func:`bag_info` (topics, types, counts, duration, rates, gaps);
- :mod:`.export`: :func:`export_bag` (chosen fields to CSV / NPZ);
- :mod:`.import_can`: :func:`import_can_log` (ASC/BLF/candump logs -> /rig/can/rx + /rig/drive).
"""
from gear_dynamics.io.bag.metadata import BagError, MetadataError, TopicInfo, default_qos, qos_dict
from gear_dynamics.io.bag.reader import BagMessage, BagReader, BagReadError, CorruptBagError, decode
from gear_dynamics.io.bag.recover import RecoverError, recover_bag
from gear_dynamics.io.bag.writer import BagWriteError, BagWriter

__all__ = ["BagError", "MetadataError", "TopicInfo", "default_qos", "qos_dict", "BagMessage", "BagReader",
           "BagReadError", "CorruptBagError", "decode", "RecoverError", "recover_bag", "BagWriteError",
           "BagWriter"]
