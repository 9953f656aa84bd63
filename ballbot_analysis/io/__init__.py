"""Reading and writing logs: canonical CSV / Parquet and ROS formats.

The names load their submodules on first use (a module ``__getattr__``, the
scientific-Python convention): importing one of ``io``'s subpackages does not load the
others, so the layers of the package hold at run time, not only on paper.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import attach

__all__ = ["FORMATS", "default_suffix", "open_container", "read_csv", "read_log", "read_logs",
           "read_parquet", "read_topic", "write_csv", "write_json", "write_log", "write_mcap",
           "write_parquet", "write_ros", "write_ros1", "write_rosbag2"]

__getattr__, __dir__ = attach(__name__, {
    "FORMATS": ".writers.logs",
    "default_suffix": ".writers.logs",
    "open_container": ".containers.formats",
    "read_csv": ".writers.canonical",
    "read_log": ".ingest.logs",
    "read_logs": ".ingest.logs",
    "read_parquet": ".writers.canonical",
    "read_topic": ".containers.read",
    "write_csv": ".writers.canonical",
    "write_json": ".writers.canonical",
    "write_log": ".writers.logs",
    "write_mcap": ".writers.ros",
    "write_parquet": ".writers.canonical",
    "write_ros": ".writers.ros",
    "write_ros1": ".writers.ros",
    "write_rosbag2": ".writers.ros",
})

if TYPE_CHECKING:  # what the names are, for type checkers and editors
    from .containers.formats import open_container
    from .containers.read import read_topic
    from .ingest.logs import read_log, read_logs
    from .writers.canonical import read_csv, read_parquet, write_csv, write_json, write_parquet
    from .writers.logs import FORMATS, default_suffix, write_log
    from .writers.ros import write_mcap, write_ros, write_ros1, write_rosbag2
