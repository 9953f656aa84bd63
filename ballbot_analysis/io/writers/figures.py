"""Figures to PNG: reproducible bytes (no software stamp) written atomically."""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Any

from ..provenance.atomic import atomic_path


def png_bytes(fig: Any, dpi: int = 90) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    return buf.getvalue()


def write_png(fig: Any, path: str | os.PathLike[str], dpi: int = 90) -> Path:
    data = png_bytes(fig, dpi)
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)
