"""File I/O shared by the stages: atomic writes, float32 OpenEXR with metadata, PNG.

OpenCV's wheel cannot read or write EXR, so EXR goes through the ``OpenEXR`` package; PNG through
OpenCV. Every writer writes to a temporary file next to the target and renames it, so a failed or
interrupted write never leaves a half-written file.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from vlcsim.errors import ParameterError

METADATA_KEY = "vlcsim"

#: Largest memory (bytes) an image read by :func:`read_image` may take once decoded, counting
#: the decoded array and 12 bytes per pixel of float working copies (a Lumia 1020 frame,
#: 7712×4352 RGB, takes 0.5 GB).
MAX_IMAGE_BYTES = 2 ** 31
WORKING_BYTES_PER_PIXEL = 12


@contextlib.contextmanager
def atomic_path(path, suffix: str | None = None):
    """Yield a temporary path next to ``path``; rename it onto ``path`` if the block succeeds."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.",
                               suffix=suffix if suffix is not None else path.suffix)
    os.close(fd)
    try:
        yield Path(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; give the usual permissions
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_exr(path, image: np.ndarray, metadata: dict | None = None) -> Path:
    """Write ``image`` (H×W, H×W×1 or H×W×3) as float32 EXR; ``metadata`` goes to a header string.

    Channels are R, G, B for three channels and Y for one.
    """
    import OpenEXR

    image = np.asarray(image, dtype=np.float32)
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[..., 0]
    if image.ndim == 2:
        channels = {"Y": np.ascontiguousarray(image)}
    elif image.ndim == 3 and image.shape[2] == 3:
        channels = {c: np.ascontiguousarray(image[..., i]) for i, c in enumerate("RGB")}
    else:
        raise ParameterError("image", f"array of shape {image.shape}", "H×W or H×W×3")
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    if metadata is not None:
        header[METADATA_KEY] = json.dumps(metadata, default=_to_builtin)
    with atomic_path(path) as tmp:
        with OpenEXR.File(header, channels) as f:
            f.write(str(tmp))
    return Path(path)


def read_exr(path) -> tuple[np.ndarray, dict]:
    """Read an EXR written by :func:`write_exr`: (float32 H×W×C image, metadata dict)."""
    import OpenEXR

    path = _existing(path)
    with OpenEXR.File(str(path), separate_channels=True) as f:
        channels = f.channels()
        meta = f.header().get(METADATA_KEY)  # the header dict empties when the file closes
        names = [c for c in "RGB" if c in channels] or sorted(channels)
        image = np.stack([np.asarray(channels[c].pixels, dtype=np.float32) for c in names], -1)
    return image, (json.loads(meta) if meta else {})


def write_png(path, image: np.ndarray) -> Path:
    """Write a uint8 or uint16 image (H×W or H×W×3, RGB order) as PNG, atomically."""
    import cv2

    image = np.asarray(image)
    if image.dtype not in (np.uint8, np.uint16):
        raise ParameterError("image.dtype", str(image.dtype), "uint8 or uint16")
    if image.ndim == 3:
        image = image[..., ::-1]
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), np.ascontiguousarray(image)):
            raise OSError(f"could not write PNG {path}")
    return Path(path)


def read_image(path, *, name: str = "image") -> np.ndarray:
    """Read a PNG/JPEG/TIFF (any bit depth) as an array, RGB order.

    A missing, empty, unreadable or truncated file is a one-line :class:`ParameterError` naming
    ``name``, and so is one whose header announces more pixels than :data:`MAX_IMAGE_BYTES`
    allows (checked before decoding); the decoder's own messages (libjpeg writes warnings to
    stderr) are kept from the terminal and, for a truncated file, turned into that error.
    """
    import cv2

    path = Path(path)
    if not path.is_file():
        raise ParameterError(name, str(path), "an existing image file")
    if path.stat().st_size == 0:
        raise ParameterError(name, str(path), "a non-empty image file")
    _check_decoded_size(path, name)
    with _captured_stderr() as messages:
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    complaint = "".join(messages).strip()
    if image is None or image.size == 0 or "premature end" in complaint.lower():
        detail = f" ({complaint.splitlines()[0]})" if complaint else ""
        raise ParameterError(name, str(path), f"a complete, readable PNG, JPEG or TIFF image{detail}")
    if image.ndim == 3:
        image = image[..., 2::-1] if image.shape[2] >= 3 else image[..., 0]
    return image


def _check_decoded_size(path: Path, name: str) -> None:
    """Refuse, from the header alone (Pillow reads it lazily), an image too large to decode."""
    import warnings

    from PIL import Image

    expected = f"an image of at most {MAX_IMAGE_BYTES / 2**30:g} GiB decoded"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Image.DecompressionBombWarning)
        try:
            with Image.open(path) as im:
                (w, h), bands, mode = im.size, len(im.getbands()), im.mode
        except Image.DecompressionBombError as err:  # Pillow's own bound is lower than ours
            raise ParameterError(name, str(path), f"{expected} ({err})") from None
        except Exception:  # not Pillow's to read: OpenCV decides
            return
    sample_bytes = 4 if mode in ("I", "F") else 2 if mode.startswith("I;16") else 1
    need = w * h * (bands * sample_bytes + WORKING_BYTES_PER_PIXEL)
    if need > MAX_IMAGE_BYTES:
        raise ParameterError(name, str(path),
                             f"{expected} (its header says {w}×{h} pixels: {need / 2**30:.1f} GiB)")


def preview_png(path, linear: np.ndarray, *, percentile: float = 99.5) -> Path:
    """Write an 8-bit sRGB preview of a linear image, scaled so ``percentile`` maps to white."""
    import colour

    linear = np.asarray(linear, dtype=np.float64)
    scale = np.percentile(linear, percentile)
    scaled = np.clip(linear / scale if scale > 0 else linear, 0.0, 1.0)
    encoded = colour.cctf_encoding(scaled, function="sRGB")
    return write_png(path, np.round(encoded * 255).astype(np.uint8).squeeze())


def read_toml(path) -> dict:
    """Parse a TOML file; a missing file or a syntax error is a one-line error."""
    import tomllib

    path = _existing(path)
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise ParameterError("config", str(path), "a UTF-8 text file (TOML)") from None
    except tomllib.TOMLDecodeError as err:
        raise ParameterError("config", str(path), f"valid TOML ({err})") from None


@contextlib.contextmanager
def _captured_stderr():
    """Redirect file descriptor 2 (C libraries' stderr) into a temporary file for the block."""
    import sys

    sys.stderr.flush()
    saved = os.dup(2)
    captured: list[str] = []
    with tempfile.TemporaryFile(mode="w+") as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield captured
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            captured.append(sink.read())


def _existing(path) -> Path:
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no such file: {path}")
    if path.is_dir():
        raise IsADirectoryError(f"is a directory, not a file: {path}")
    return path


def check_writable_folder(path, *, name: str) -> Path:
    """``Path(path)`` if it is, or can be made as, a writable folder (its nearest existing
    ancestor must be a writable folder); else a one-line error naming ``name``. Creates nothing."""
    path = Path(path)
    existing = next((p for p in (path, *path.parents) if p.exists()), Path("."))
    if not existing.is_dir():
        raise ParameterError(name, str(path), f"a folder ({existing} is a file)")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ParameterError(name, str(path), f"a writable folder ({existing} is read-only)")
    return path


def print_json(obj) -> None:
    """Print ``obj`` as one JSON document on stdout (a ``--json`` command's only stdout)."""
    print(json.dumps(obj, default=_json_default), flush=True)


def _json_default(o):
    if hasattr(o, "tolist"):
        return o.tolist()
    raise TypeError(f"not JSON serializable: {type(o).__name__}")


def _to_builtin(o):
    if hasattr(o, "tolist"):
        return o.tolist()
    raise TypeError(f"not JSON serializable: {type(o).__name__}")
