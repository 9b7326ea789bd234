"""Time budgets of board and marker detection, without OpenCV (the CLI's option defaults).

An image file is one the user chose because it shows the board, and there are few: every
detector stage may run (2 s covers both sector-based searches of a 1280 x 960 image). A video
or live frame is one of many, most without a board: 80 ms, the classic stages only at
640 x 480 (issue 3: 100 ms for the whole marker pose of a live frame).
"""

from __future__ import annotations

IMAGE_FILE_TIMEOUT_MS = 2000.0
FRAME_TIMEOUT_MS = 80.0
MAX_TIMEOUT_MS = 60_000.0  # the largest --timeout-ms a command takes
