"""Reading and writing logs: canonical CSV / Parquet and ROS formats."""

from .writers.canonical import read_csv, read_parquet, write_csv, write_json, write_parquet
from .writers.logs import FORMATS, default_suffix, write_log
from .writers.ros import write_mcap, write_ros, write_ros1, write_rosbag2

__all__ = ["FORMATS", "default_suffix", "read_csv", "read_parquet", "write_csv", "write_json",
           "write_log", "write_mcap", "write_parquet", "write_ros", "write_ros1",
           "write_rosbag2"]

from .containers.formats import open_container
from .containers.read import read_topic

__all__ += ["open_container", "read_topic"]
from .ingest.logs import read_log, read_logs  # noqa: E402

__all__ += ["read_log", "read_logs"]
