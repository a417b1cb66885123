"""Set-of-marks images: entity masks dilated into coloured contours, each labelled with its mark.

Marks help a VLM tie what it says to what it sees (MOKA, Fang and Liu 2024); drawn with
OpenCV, the project's image library.
"""

from __future__ import annotations

import numpy as np

DILATE_PX = 3
_PALETTE = [
    (230, 25, 75),
    (60, 180, 75),
    (255, 225, 25),
    (0, 130, 200),
    (245, 130, 48),
    (145, 30, 180),
    (70, 240, 240),
    (240, 50, 230),
    (210, 245, 60),
    (250, 190, 212),
    (0, 128, 128),
    (170, 110, 40),
]


def draw_marks(rgb: np.ndarray, marks: list[tuple[int, np.ndarray]]) -> np.ndarray:
    """A copy of `rgb` with each (mark, mask) outlined and numbered at the mask's inner point."""
    import cv2

    image = np.ascontiguousarray(rgb.copy())
    kernel = np.ones((2 * DILATE_PX + 1, 2 * DILATE_PX + 1), np.uint8)
    scale = max(0.35, image.shape[1] / 1000)
    h, w = image.shape[:2]
    for mark, mask in marks:
        colour = _PALETTE[(mark - 1) % len(_PALETTE)]
        rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
        if len(rows) == 0:
            continue
        # work inside the mask's box grown by the ring's width: masks are small, frames are not
        r0, r1 = max(0, rows[0] - DILATE_PX), min(h, rows[-1] + DILATE_PX + 1)
        c0, c1 = max(0, cols[0] - DILATE_PX), min(w, cols[-1] + DILATE_PX + 1)
        m = mask[r0:r1, c0:c1].astype(np.uint8)
        ring = cv2.dilate(m, kernel) - m
        image[r0:r1, c0:c1][ring > 0] = colour
        # the label sits at the mask pixel farthest from its border, so it lands on the entity
        dist = cv2.distanceTransform(np.pad(m, 1), cv2.DIST_L2, 3)[1:-1, 1:-1]
        y, x = np.unravel_index(int(np.argmax(dist)), dist.shape)
        y, x = y + r0, x + c0
        text = str(mark)
        (tw, th), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
        x0, y0 = (
            int(np.clip(x - tw // 2, 0, image.shape[1] - tw - 2)),
            int(np.clip(y + th // 2, th + 2, image.shape[0] - 2)),
        )
        cv2.rectangle(image, (x0 - 2, y0 - th - 2), (x0 + tw + 2, y0 + 2), (0, 0, 0), -1)
        cv2.putText(image, text, (x0, y0), cv2.FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv2.LINE_AA)
    return image
