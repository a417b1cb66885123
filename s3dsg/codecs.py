"""The frame codecs every job shares: JPEG, PNG (8 and 16 bit) and EXR, as bytes in memory.

Encoders return bytes, so a caller writes them atomically (`s3dsg.io.atomic_write_bytes`);
decoders take bytes or a path and raise ValueError when the data does not decode. OpenCV and
OpenEXR are imported inside the functions, so importing the core stays cheap. Colour is RGB(A)
in and out (OpenCV's BGR stays inside this module).
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

JPEG_QUALITY = 95
MAX_DEPTH_MM = 65535


def _bgr_order(channels: int) -> list[int]:
    """The channel order that turns RGB(A) into OpenCV's BGR(A), and back."""
    return [2, 1, 0, 3][:channels]


# -- encoding ------------------------------------------------------------------------------


def encode_jpeg(rgb: np.ndarray, quality: int = JPEG_QUALITY) -> bytes:
    """An HxWx3 uint8 RGB image as JPEG bytes."""
    import cv2

    ok, buf = cv2.imencode(".jpg", np.ascontiguousarray(rgb[..., ::-1]), [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise RuntimeError("JPEG encoding failed")
    return buf.tobytes()


def encode_png(image: np.ndarray) -> bytes:
    """PNG bytes of an HxW uint8/uint16 image or an HxWx3/4 RGB(A) uint8 image."""
    import cv2

    if image.dtype not in (np.uint8, np.uint16) or image.ndim not in (2, 3):
        raise ValueError(f"expected an HxW or HxWxC uint8/uint16 image, got {image.dtype} {image.shape}")
    if image.ndim == 3:
        image = image[..., _bgr_order(image.shape[2])]
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(image))
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return buf.tobytes()


def encode_exr(channels: dict[str, np.ndarray], num_threads: int = 1) -> bytes:
    """EXR bytes of float32 channels: ZIP compression, scanlines, no timestamp in the header.

    One thread by default: the frame writers already run side by side with the renderer.
    """
    import OpenEXR

    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    data = {name: np.ascontiguousarray(a, dtype=np.float32) for name, a in channels.items()}
    stream = io.BytesIO()
    OpenEXR.File(header, data, num_threads=num_threads).write(stream)
    return stream.getvalue()


def depth_to_mm(depth: np.ndarray) -> np.ndarray:
    """Metres to uint16 millimetres, rounded; 0 stays 0 and anything beyond 65.535 m becomes 0."""
    mm = np.rint(np.asarray(depth, dtype=np.float64) * 1000.0)
    mm[(mm > MAX_DEPTH_MM) | ~np.isfinite(mm) | (mm < 0)] = 0
    return mm.astype(np.uint16)


# -- decoding ------------------------------------------------------------------------------


def decode_image(data: bytes, what: str = "image", rgb: bool = True) -> np.ndarray:
    """Decode PNG/JPEG bytes unchanged (uint8 or uint16; colour as RGB(A) unless not `rgb`)."""
    import cv2

    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED) if data else None
    if image is None:
        raise ValueError(f"not a decodable {what}")
    if image.ndim == 3 and rgb:
        image = image[..., _bgr_order(image.shape[2])] if image.shape[2] >= 3 else image
    return np.ascontiguousarray(image)


def decode_exr(data: bytes, channel: str | None = "Z") -> np.ndarray:
    """One channel of an EXR file's bytes (None: its first) as float32."""
    import OpenEXR

    try:
        with OpenEXR.File(io.BytesIO(data), separate_channels=True) as exr:
            channels = exr.channels()
            if channel is None:
                channel = next(iter(channels), None)
            if channel not in channels:
                raise ValueError(f"EXR has no channel {channel!r} (has {sorted(channels)})")
            return np.array(channels[channel].pixels, dtype=np.float32)
    except (RuntimeError, ValueError, OSError) as exc:
        raise ValueError(f"not a decodable EXR: {exc}") from None


def _read(path: str | Path, what: str) -> bytes:
    try:
        return Path(path).read_bytes()
    except OSError as exc:
        raise ValueError(f"{path}: cannot read {what} ({exc.strerror or exc})") from None


def read_image(path: str | Path) -> np.ndarray:
    """An image file, decoded unchanged (see `decode_image`)."""
    return decode_image(_read(path, "image"), Path(path).suffix.lstrip(".").upper() or "image")


def read_rgb(path: str | Path) -> np.ndarray:
    """A colour image file as HxWx3 uint8 RGB (grey expanded, alpha dropped)."""
    import cv2

    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise ValueError(f"{path}: not a readable image")
    return np.ascontiguousarray(image[..., ::-1])


def read_png16(path: str | Path) -> np.ndarray:
    """A 16-bit greyscale PNG as HxW uint16."""
    import cv2

    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None or image.dtype != np.uint16 or image.ndim != 2:
        raise ValueError(f"{path}: not a 16-bit greyscale PNG")
    return image


def read_depth(path: str | Path, channel: str | None = "Z") -> np.ndarray:
    """An EXR depth file's `channel` as HxW float32 metres."""
    return decode_exr(_read(path, "EXR"), channel)
