"""One line describing the host, stored next to every benchmark and training figure (no torch)."""

from __future__ import annotations

import os
import platform
import sys


def cpu_name() -> str:
    """CPU model name from /proc/cpuinfo (``platform.processor()`` elsewhere)."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown CPU"


def machine_description() -> str:
    """CPU, logical cores, OS, Python, and the versions of torch/OpenCV/numba if already imported."""
    parts = [
        f"{cpu_name()}, {os.cpu_count()} logical CPUs",
        f"{platform.system()} {platform.release()}",
        f"python {platform.python_version()}",
    ]
    for mod in ("torch", "cv2", "numba"):
        m = sys.modules.get(mod)
        if m is not None and hasattr(m, "__version__"):
            parts.append(f"{'opencv' if mod == 'cv2' else mod} {m.__version__}")
    return "; ".join(parts)
