"""One line instead of torchcodec's 60-line load error when FFmpeg's shared libraries are missing.

LeRobot picks its video decoder with ``get_safe_default_video_backend``: torchcodec if it loads,
else pyav, logging the whole torchcodec load error (one paragraph per FFmpeg major version tried)
at every dataset it opens. Decoding with pyav works, so the error is noise for a user; this filter
on LeRobot's logger keeps the warning but shortens it to one line with the fix. Installed by the
package's import (it imports only :mod:`logging`).
"""

from __future__ import annotations

import logging

LOGGER = "lerobot.utils.import_utils"
MARKER = "'torchcodec' is installed but cannot be loaded"
SHORT = ("torchcodec cannot load FFmpeg's shared libraries, so LeRobot decodes videos with pyav "
         "(install FFmpeg 4-7, e.g. `apt-get install ffmpeg`, for torchcodec)")


class _ShortTorchcodecWarning(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        if MARKER in str(record.msg):
            record.msg, record.args = SHORT, ()
        return True


def install_torchcodec_warning_filter() -> None:
    logger = logging.getLogger(LOGGER)
    if not any(isinstance(f, _ShortTorchcodecWarning) for f in logger.filters):
        logger.addFilter(_ShortTorchcodecWarning())
