"""Atomic artifact writes: a reader never sees a half-written file, or a half-built directory,
under its final name."""

from __future__ import annotations

import io
import json
import os
import shutil
import tempfile
import zipfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from yodo.errors import ArtifactError

_UMASK = os.umask(0)
os.umask(_UMASK)


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)  # mkstemp makes 0600; artifacts are ordinary files
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def beside(path: str | Path, folder: str) -> str:
    """``folder``/name in the folder that holds ``path``: a directory artifact's Hydra run dir,
    which may not be inside it, since it appears only whole (``staged_directory``).
    results/assets/gear -> results/assets/.hydra_run/gear"""
    path = Path(path)
    return str(path.parent / folder / path.name)


@contextmanager
def staged_directory(path: str | Path):
    """Yield a fresh staging directory beside ``path``; when the block ends without an error,
    it replaces ``path`` whole. A killed or failed run leaves nothing at ``path`` for a workflow
    to take as complete: Snakemake checks a ``directory()`` output only for existence. A stage
    that a killed run left is removed the next time."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    for stale in path.parent.glob(f".{path.name}.*.partial"):
        shutil.rmtree(stale, ignore_errors=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent))
    try:
        os.chmod(stage, 0o777 & ~_UMASK)  # mkdtemp makes 0700
        yield stage
        if path.exists():  # the artifact this run replaces
            shutil.rmtree(path)
        os.replace(stage, path)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | Path, obj) -> Path:
    return atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=False) + "\n")


def read_json(path: str | Path, *, produced_by: str) -> dict:
    """Load a JSON artifact, naming the file and the rule that produces it on failure."""
    path = Path(path)
    if not path.is_file():
        raise ArtifactError(f"missing artifact {path} (produced by rule '{produced_by}')")
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ArtifactError(f"corrupt artifact {path}: {e} (rerun rule '{produced_by}')") from e


DEPTH_STEP_M = 5e-5  # depth on disk: uint16 in 0.05 mm steps, up to 3.2 m


def encode_depth(depth) -> np.ndarray:
    return np.clip(np.rint(np.asarray(depth) / DEPTH_STEP_M), 0, 65535).astype(np.uint16)


def decode_depth(code: np.ndarray) -> np.ndarray:
    return (code.astype(np.float32) * np.float32(DEPTH_STEP_M)).astype(np.float32)


def stored_depth(depth) -> np.ndarray:
    """Depth as the disk keeps it: a fresh recording then replays as a loaded one does."""
    return decode_depth(encode_depth(depth))


# zlib's fastest level: on a recorded demo (305 frames of gray and depth, 281 MB raw) it wrote
# 148 MB in 7.6 s where numpy's savez_compressed (level 6) wrote 152 MB in 17 s; camera noise
# leaves little for the slower levels to find.
NPZ_COMPRESSLEVEL = 1


def npz_bytes(**arrays) -> bytes:
    """A compressed .npz in numpy's layout (``np.load`` reads it), zlib level
    ``NPZ_COMPRESSLEVEL``; entries carry zipfile's fixed date, so the bytes are the arrays'."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED, compresslevel=NPZ_COMPRESSLEVEL) as z:
        for key, value in arrays.items():
            with z.open(f"{key}.npy", "w", force_zip64=True) as f:  # force_zip64: as numpy
                np.lib.format.write_array(f, np.asanyarray(value), allow_pickle=False)
    return buf.getvalue()


def write_npz(path: str | Path, **arrays) -> Path:
    """Compressed .npz (``npz_bytes``), written atomically."""
    return atomic_write_bytes(path, npz_bytes(**arrays))


def read_npz(path: str | Path, *, what: str, produced_by: str) -> dict:
    """All arrays of an .npz artifact; missing or corrupt -> one ArtifactError naming the rule."""
    path = Path(path)
    if not path.is_file():
        raise ArtifactError(f"missing {what} {path} (produced by rule '{produced_by}')")
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
        raise ArtifactError(f"corrupt {what} {path}: {e} (rerun rule '{produced_by}')") from None
