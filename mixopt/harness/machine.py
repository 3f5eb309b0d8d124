"""The machine a study ran on, recorded beside its results (timings are read against it)."""

from __future__ import annotations

import os
import platform


def machine() -> dict:
    """Python version, platform, CPU count and processor of this machine."""
    return {"python": platform.python_version(), "platform": platform.platform(), "cpus": os.cpu_count(),
            "processor": platform.processor()}
