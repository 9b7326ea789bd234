"""MCAP logs (ROS 2 profile, CDR): the one writer and reader of the project, and its messages.

``mcap_log`` writes and reads the files, ``schemas`` holds the ``.msg`` definitions, ``messages``
builds the message dicts from tropha's values and reads them back, ``rig_samples`` is the rig's
raw samples file on top of them.
"""

from tropha_cli.logs.mcap_log import (
    LogAttachment,
    LogMessage,
    LogReader,
    LogWriter,
    TopicInfo,
    bag_files,
)

__all__ = ["LogAttachment", "LogMessage", "LogReader", "LogWriter", "TopicInfo", "bag_files"]
