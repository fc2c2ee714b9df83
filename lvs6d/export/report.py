"""What an export wrote: the result every exporter returns."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path


@dataclass(frozen=True)
class ExportReport:
    """Summary of one export run.

    Attributes
    ----------
    format : str
        "coco" or "unipr".
    out_dir : Path
        The export folder.
    files : tuple of Path
        Annotation and metadata files written (images not listed).
    n_images : int
        Stereo pairs exported (each gives one image entry per view).
    n_annotations : dict of str -> int
        Annotations written per view.
    placed : dict of str -> int
        Image files placed per method ("hardlink", "symlink", "copy"); empty for COCO.
    notes : tuple of str
        Warnings worth printing.
    n_frames_left_out : int
        Stereo pairs of the split not exported (UniPR: no object visible in both views).
    text : str or None
        An export to standard output (``bop-params`` without ``--out``): the text to print.
    summary : str
        The one line to print when done ("" : the command's standard "OK: ..." line).
    """

    format: str
    out_dir: Path
    files: tuple
    n_images: int
    n_annotations: dict
    placed: dict = field(default_factory=dict)
    notes: tuple = ()
    n_frames_left_out: int = 0
    text: str | None = None
    summary: str = ""
