"""Every figure (matplotlib, PNG/SVG/PDF/GIF): one module per pipeline stage, one function per picture."""

from __future__ import annotations

from pathlib import Path

# picture formats a figure is written in, chosen by the file's extension
PICTURE_FORMATS = {".png": "png", ".svg": "svg", ".pdf": "pdf"}


def picture_format(path) -> str:
    """``png``, ``svg`` or ``pdf`` from ``path``'s extension (PNG for anything else)."""
    return PICTURE_FORMATS.get(Path(path).suffix.lower(), "png")


def save_png(fig, path, *, dpi: int) -> Path:
    """Write ``fig`` to ``path`` (atomically, cropped to what is drawn) at ``dpi`` and close it:
    every figure is saved here. PNG, or SVG or PDF when ``path``'s extension says so."""
    import matplotlib.pyplot as plt

    from inspectlang.fileio import atomic_path

    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=picture_format(path), dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return path


def check_picture_name(path, option: str, example: str) -> None:
    """Refuse (UsageError, exit 2) a picture name whose extension is none of the formats."""
    if path is None or Path(path).suffix.lower() in PICTURE_FORMATS:
        return
    from inspectlang.errors import UsageError

    raise UsageError(f"{option} writes a picture: name it .png, .svg or .pdf", file=str(path),
                     hint=f"e.g. {option} {example}.png (or .svg, .pdf)")
