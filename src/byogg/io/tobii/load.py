"""Any accepted recording by its path: a Glasses 3 folder or gaze file, a Pro Lab export, a plain CSV."""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path

from byogg.cogload.recording import GazeRecording
from byogg.errors import InputError
from byogg.io.pupil_csv import read_pupil_csv
from byogg.io.tobii.g3 import read_g3_gazedata, read_g3_recording
from byogg.io.tobii.prolab import read_prolab_tsv

__all__ = ["load_recording", "load_recordings", "split_fragment"]

logger = logging.getLogger(__name__)


def split_fragment(spec: str | Path) -> tuple[Path, str | None]:
    """``"export.tsv#Recording1"`` -> (Path("export.tsv"), "Recording1"); no ``#`` -> (path, None)."""
    s = str(spec)
    if "#" in s and not Path(s).exists():
        p, frag = s.split("#", 1)
        return Path(p), frag or None
    return Path(s), None


def load_recording(spec: str | Path) -> GazeRecording:
    """Load any accepted recording by path (the formats are in :mod:`byogg.io.tobii`).

    A folder is a Glasses 3 recording; ``*.gz`` or ``gazedata`` a bare Glasses 3 gaze file;
    ``*.tsv`` / ``*.txt`` a Pro Lab export (``file.tsv#Recording name`` picks one recording);
    ``*.csv`` a plain CSV.

    Raises:
        InputError: missing or unreadable file, unknown kind.
    """
    path, frag = split_fragment(spec)
    if path.is_dir():
        return read_g3_recording(path)
    if not path.exists():
        raise InputError(f"{path}: recording not found")
    suf = path.suffix.lower()
    if suf == ".gz" or path.name == "gazedata":
        return read_g3_gazedata(path)
    if suf in (".tsv", ".txt"):
        return read_prolab_tsv(path, recording_name=frag)
    if suf == ".csv":
        return read_pupil_csv(path)
    raise InputError(
        f"{path}: unknown recording kind; expected a Glasses 3 folder, gazedata.gz, a Pro Lab "
        f".tsv export or a .csv file"
    )


def load_recordings(keys: Sequence[str]) -> tuple[dict[str, GazeRecording], dict[str, str]]:
    """Load every distinct recording; one that fails is reported, not fatal.

    Returns:
        (key -> recording, key -> error message).
    """
    recs: dict[str, GazeRecording] = {}
    errors: dict[str, str] = {}
    for k in dict.fromkeys(keys):
        try:
            recs[k] = load_recording(k)
        except InputError as exc:
            errors[k] = str(exc)
            logger.info("%s", exc)
    return recs, errors
