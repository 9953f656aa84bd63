"""Figures to PNG: reproducible bytes (no software stamp) written atomically."""

from __future__ import annotations

import io
import os
from collections.abc import Callable, Mapping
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


def embed_figures(figures: Mapping[str, Any], out: Path,
                  caption: Callable[[str], str] = str) -> tuple[list[str], list[str]]:
    """Each figure written as ``NAME.png`` into the folder ``out``, and its HTML
    ``<figure>`` with the PNG embedded and ``caption(NAME)`` below: (file names, tags)."""
    import base64
    import html

    files, tags = [], []
    for name, fig in figures.items():
        data = png_bytes(fig)
        (out / f"{name}.png").write_bytes(data)
        files.append(f"{name}.png")
        tags.append(f"<figure><img alt='{html.escape(name)}' "
                    f"src='data:image/png;base64,{base64.b64encode(data).decode()}'>"
                    f"<figcaption>{html.escape(caption(name))}</figcaption></figure>")
    return files, tags
