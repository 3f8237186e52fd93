"""File I/O shared by the stages: bounded reads of input files, atomic writes, float32 OpenEXR
with metadata, PNG.

Every input file (camera files, LED maps, trajectories, TOML configs, images) is opened through
:func:`input_file` / :func:`read_input`: a regular file only (a folder, FIFO, device or socket is
a one-line error, never a blocking or endless read) within a bound per kind
(:data:`MAX_INPUT_BYTES`, images :data:`MAX_IMAGE_BYTES` decoded).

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

#: Largest file (bytes) of each kind of input that :func:`read_input` reads whole (a camera file,
#: an LED map, a trajectory, a TOML config, a JSON file, a photometric beam file); an image file
#: is bounded by :data:`MAX_IMAGE_BYTES`.
MAX_INPUT_BYTES = {"camera": 2**20, "map": 2**24, "trajectory": 2**26, "config": 2**24,
                   "json": 2**26, "beam": 2**24}

#: Largest memory (bytes) an image read by :func:`read_image` may take once decoded, counting
#: the decoded array and 12 bytes per pixel of float working copies (a Lumia 1020 frame,
#: 7712×4352 RGB, takes 0.5 GB).
MAX_IMAGE_BYTES = 2 ** 31
WORKING_BYTES_PER_PIXEL = 12


def input_file(path, *, kind: str, name: str | None = None) -> Path:
    """``Path(path)`` if it names an existing regular file (a symlink to one is followed) no
    larger than the bound of ``kind`` (:data:`MAX_INPUT_BYTES`, ``"image"``:
    :data:`MAX_IMAGE_BYTES`); else a one-line :class:`ParameterError` naming ``name`` (default
    ``kind``). A folder, FIFO, device or socket is refused without being opened, so that
    ``/dev/zero`` or a FIFO never starts an unbounded or blocking read."""
    name = name or kind
    path = Path(path)
    try:
        st = path.stat()
    except FileNotFoundError:
        raise ParameterError(name, str(path), f"an existing {kind} file") from None
    except OSError as err:
        raise ParameterError(name, str(path), f"a readable {kind} file ({err.strerror})") from None
    _check_regular(st, path, kind, name)
    return path


def _check_regular(st, path: Path, kind: str, name: str) -> None:
    import stat

    mode = st.st_mode
    if stat.S_ISDIR(mode):
        raise ParameterError(name, str(path), f"a {kind} file, not a folder")
    if not stat.S_ISREG(mode):
        what = ("a FIFO" if stat.S_ISFIFO(mode) else "a device" if stat.S_ISCHR(mode)
                or stat.S_ISBLK(mode) else "a socket" if stat.S_ISSOCK(mode) else "not a file")
        raise ParameterError(name, str(path), f"a regular {kind} file, not {what}")
    bound = _input_bound(kind)
    if st.st_size > bound:
        raise ParameterError(name, str(path), f"a {kind} file of at most {_size(bound)} "
                             f"(it has {_size(st.st_size)})")


def _input_bound(kind: str) -> int:
    return MAX_IMAGE_BYTES if kind == "image" else MAX_INPUT_BYTES[kind]


def _size(n: int) -> str:
    for unit, scale in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n} bytes"


def read_input(path, *, kind: str, name: str | None = None) -> bytes:
    """The bytes of an input file checked by :func:`input_file`; at most the bound of ``kind``
    is read (a file that grows, or a ``/proc`` file whose size reads 0, is refused past it).
    The file is opened without blocking and checked again once open, so that a path swapped
    for a FIFO in between cannot block the read."""
    name = name or kind
    path = input_file(path, kind=kind, name=name)
    bound = _input_bound(kind)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as err:
        raise ParameterError(name, str(path), f"a readable {kind} file ({err.strerror})") from None
    with os.fdopen(fd, "rb") as f:
        _check_regular(os.fstat(fd), path, kind, name)
        data = f.read(bound + 1)
    if len(data) > bound:
        raise ParameterError(name, str(path), f"a {kind} file of at most {_size(bound)}")
    return data


def read_input_text(path, *, kind: str, name: str | None = None) -> str:
    """:func:`read_input` decoded as UTF-8; binary content is a one-line error naming the first
    byte that is not UTF-8 (a NUL byte counts as binary too)."""
    name = name or kind
    data = read_input(path, kind=kind, name=name)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ParameterError(name, str(path), f"a UTF-8 text {kind} file (byte {err.start} is "
                             "not UTF-8)") from None
    if "\0" in text:
        raise ParameterError(name, str(path), f"a text {kind} file (byte {data.index(0)} is NUL: "
                             "binary content)")
    return text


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

    path = input_file(path, kind="image", name="exr")
    try:
        with OpenEXR.File(str(path), header_only=True) as f:
            (x0, y0), (x1, y1) = f.header()["dataWindow"]
            channels = len(f.header()["channels"])
    except Exception as err:  # OpenEXR raises RuntimeError/ValueError/KeyError variously
        raise ParameterError("exr", str(path), f"a readable OpenEXR file ({err})") from None
    w, h = int(x1) - int(x0) + 1, int(y1) - int(y0) + 1
    need = w * h * (4 * channels + WORKING_BYTES_PER_PIXEL)
    if w <= 0 or h <= 0 or need > MAX_IMAGE_BYTES:
        raise ParameterError("exr", str(path), f"an image of at most {MAX_IMAGE_BYTES / 2**30:g} "
                             f"GiB decoded (its header says {w}×{h} pixels, {channels} channels)")
    with OpenEXR.File(str(path), separate_channels=True) as f:
        channels = f.channels()
        meta = f.header().get(METADATA_KEY)  # the header dict empties when the file closes
        names = [c for c in "RGB" if c in channels] or sorted(channels)
        image = np.stack([np.asarray(channels[c].pixels, dtype=np.float32) for c in names], -1)
    return image, (json.loads(meta) if meta else {})


def write_png(path, image: np.ndarray) -> Path:
    """Write a uint8 or uint16 image (H×W or H×W×3, RGB order) as PNG, atomically."""
    import cv2

    if Path(path).suffix.lower() != ".png":  # OpenCV picks the encoder by the name's ending
        raise ParameterError("path", str(path), "a file name ending in .png")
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
    """Read a PNG/JPEG/TIFF (any bit depth; also BMP, WebP, GIF, PNM/PAM, PFM, Radiance HDR) as
    an array, RGB order.

    A missing, empty, unreadable or truncated file, a folder, FIFO or device
    (:func:`input_file`), and a file whose header announces more pixels than
    :data:`MAX_IMAGE_BYTES` allows (checked before decoding, for every format read; a format
    whose header gives no size is refused) are one-line :class:`ParameterError`s naming
    ``name``; the decoder's own messages (libjpeg writes warnings to stderr) are kept from the
    terminal and, for a truncated file, turned into that error.
    """
    import cv2

    path = input_file(path, kind="image", name=name)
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


#: Formats whose decoded size :func:`read_image` reads from the header before decoding.
SIZED_FORMATS = "PNG, JPEG, TIFF, BMP, WebP, GIF, PNM/PAM, PFM or Radiance HDR"


def _check_decoded_size(path: Path, name: str) -> None:
    """Refuse, from the header alone, an image too large to decode: every format OpenCV reads
    gives its size before any pixel is decoded (PNG, TIFF, PAM, PFM and Radiance HDR headers
    are read here, sample depth included; the rest through Pillow, which reads them lazily).
    A file whose header gives no size is refused: OpenCV would decode it unchecked."""
    expected = f"an image of at most {MAX_IMAGE_BYTES / 2**30:g} GiB decoded"
    try:
        w, h, channels, sample_bytes = _header_size(path)
    except _TooLarge as err:
        raise ParameterError(name, str(path), f"{expected} ({err})") from None
    except (ValueError, OSError, EOFError, IndexError):
        raise ParameterError(name, str(path), "a complete, readable image whose header gives "
                             f"its size ({SIZED_FORMATS})") from None
    need = w * h * (channels * sample_bytes + WORKING_BYTES_PER_PIXEL)
    if need > MAX_IMAGE_BYTES:
        raise ParameterError(name, str(path),
                             f"{expected} (its header says {w}×{h} pixels: {need / 2**30:.1f} GiB)")


class _TooLarge(Exception):
    pass


def _header_size(path: Path) -> tuple[int, int, int, int]:
    """(width, height, channels, bytes per sample) of the array OpenCV decodes ``path`` into
    (``IMREAD_UNCHANGED``; an upper bound where the decoder may expand, e.g. a palette)."""
    import re
    import struct

    with open(path, "rb") as f:
        head = f.read(65536)
        if head.startswith(b"\x89PNG\r\n\x1a\n") and head[12:16] == b"IHDR":
            w, h, depth, colour = struct.unpack(">IIBB", head[16:26])
            return w, h, {0: 1, 2: 3, 3: 4, 4: 4, 6: 4}[colour], 2 if depth == 16 else 1
        if head[:4] in (b"II*\0", b"MM\0*", b"II+\0", b"MM\0+"):
            return _tiff_size(f, head)
    if head.startswith(b"#?"):  # Radiance HDR: header lines, a blank line, the resolution
        _, sep, rest = head.partition(b"\n\n")
        m = re.match(rb"([-+])([XY]) +(\d+) +([-+])([XY]) +(\d+)", rest) if sep else None
        if m is None or m.group(2) == m.group(5):
            raise ValueError("no resolution line")
        dims = {m.group(2): int(m.group(3)), m.group(5): int(m.group(6))}
        return dims[b"X"], dims[b"Y"], 3, 4
    if head[:2] in (b"PF", b"Pf") and head[2:3].isspace():
        w, h = (int(t) for t in head[2:256].split()[:2])
        return w, h, 3 if head[:2] == b"PF" else 1, 4
    if head.startswith(b"P7") and head[2:3].isspace():
        fields = dict(re.findall(rb"^(WIDTH|HEIGHT|DEPTH|MAXVAL)\s+(\d+)", head, re.M))
        return (int(fields[b"WIDTH"]), int(fields[b"HEIGHT"]), int(fields[b"DEPTH"]),
                2 if int(fields[b"MAXVAL"]) > 255 else 1)
    return _pillow_size(path)


def _tiff_size(f, head: bytes) -> tuple[int, int, int, int]:
    """Size of a TIFF's (or BigTIFF's) first image, the one OpenCV reads, from its first IFD."""
    import struct

    order = "<" if head[:2] == b"II" else ">"
    big = struct.unpack(order + "H", head[2:4])[0] == 43
    ifd = struct.unpack(order + ("Q" if big else "I"), head[8:16] if big else head[4:8])[0]
    f.seek(ifd)
    count_fmt, entry = ("Q", 20) if big else ("H", 12)
    (count,) = struct.unpack(order + count_fmt, f.read(struct.calcsize(count_fmt)))
    if not 0 < count <= 4096:
        raise ValueError("bad IFD")
    entries = f.read(count * entry)
    sizes = {1: 1, 3: 2, 4: 4, 16: 8}  # BYTE, SHORT, LONG, LONG8
    tags = {}
    for i in range(count):
        e = entries[i * entry:(i + 1) * entry]
        tag, kind = struct.unpack(order + "HH", e[:4])
        if tag not in (256, 257, 258, 262, 277) or kind not in sizes:
            continue
        n = struct.unpack(order + ("Q" if big else "I"), e[4:12] if big else e[4:8])[0]
        inline = e[12:20] if big else e[8:12]
        raw = inline if n * sizes[kind] <= len(inline) else None
        if raw is None:  # values stored elsewhere (BitsPerSample of several samples)
            offset = struct.unpack(order + ("Q" if big else "I"), inline)[0]
            here = f.tell()
            f.seek(offset)
            raw = f.read(min(n, 64) * sizes[kind])
            f.seek(here)
        fmt = {1: "B", 3: "H", 4: "I", 16: "Q"}[kind]
        k = min(n, 64, len(raw) // sizes[kind])
        tags[tag] = struct.unpack(order + fmt * k, raw[:k * sizes[kind]])
    w, h = tags[256][0], tags[257][0]
    samples = tags.get(277, (1,))[0]
    bits = max(tags.get(258, (1,)) or (1,))
    channels = max(samples, 3) if tags.get(262, (0,))[0] == 3 else samples  # palette → RGB
    return w, h, max(channels, 1), 8 if bits > 32 else 4 if bits > 16 else 2 if bits > 8 else 1


def _pillow_size(path: Path) -> tuple[int, int, int, int]:
    import warnings

    from PIL import Image

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Image.DecompressionBombWarning)
        try:
            with Image.open(path) as im:
                (w, h), bands, mode = im.size, len(im.getbands()), im.mode
                rawmode = im.tile[0][3] if im.tile and isinstance(im.tile[0][3], str) else ""
        except Image.DecompressionBombError as err:  # Pillow's own bound is lower than ours
            raise _TooLarge(str(err)) from None
        except Image.UnidentifiedImageError:
            raise ValueError("not an image Pillow can size") from None
    sample_bytes = (4 if mode in ("I", "F") or ";32" in rawmode
                    else 2 if mode.startswith("I;16") or ";16" in rawmode else 1)
    channels = 4 if mode in ("P", "PA", "LA", "RGBA", "CMYK") else bands  # a palette expands
    return w, h, channels, sample_bytes


def preview_png(path, linear: np.ndarray, *, percentile: float = 99.5) -> Path:
    """Write an 8-bit sRGB preview of a linear image, scaled so ``percentile`` maps to white."""
    import colour

    linear = np.asarray(linear, dtype=np.float64)
    scale = np.percentile(linear, percentile)
    scaled = np.clip(linear / scale if scale > 0 else linear, 0.0, 1.0)
    encoded = colour.cctf_encoding(scaled, function="sRGB")
    return write_png(path, np.round(encoded * 255).astype(np.uint8).squeeze())


def read_toml(path, *, kind: str = "config", name: str | None = None) -> dict:
    """Parse a TOML file read by :func:`read_input_text` (a regular UTF-8 file within the bound
    of ``kind``); a missing or unreadable file or a syntax error is a one-line error naming
    ``name`` (default ``"config"`` for configs, else ``kind``)."""
    import tomllib

    name = name or ("config" if kind == "config" else kind)
    text = read_input_text(path, kind=kind, name=name)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ParameterError(name, str(path), f"valid TOML ({err})") from None
    except RecursionError:  # deeply nested arrays
        raise ParameterError(name, str(path), "valid TOML (nested too deeply)") from None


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
