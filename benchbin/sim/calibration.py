"""A cell's depth-scale calibration against its known background (``noise.table_calibration``).

The Dex-Net noise model multiplies a whole image by one Gamma factor (shape 1000: a standard
deviation of 3.2 %, about 2 cm at 0.65 m). Training sees it as augmentation; at test time it moves
every grasp a policy plans by the same 2 cm along the optical axis, into the table or above the
object, whatever the policy. A robot cell knows the depth of its static background (the table
plane and the bin, from the camera's extrinsic calibration) and where the heap is (the segmask, by
background subtraction), so it can measure the scale of each image on the background pixels and
divide it out, as cells with depth sensors whose scale drifts do. What is left is the
pixel-correlated GP noise and the scale's estimation error (a median over tens of thousands of
pixels: under 0.1 %).

The estimate: the median ratio observed / expected over the pixels outside the heap mask where
both are valid and the ratio is within ``band`` of 1 (a 20 % band holds every Gamma draw of the
paper's noise beyond 6 standard deviations). Fewer than ``min_pixels`` such pixels (a heap that
fills the view): no estimate.
"""

from __future__ import annotations

import numpy as np

BAND = 0.2
MIN_PIXELS = 500


def depth_scale(
    observed: np.ndarray, expected: np.ndarray, heap_mask: np.ndarray, band: float = BAND, min_pixels: int = MIN_PIXELS
) -> float | None:
    """The image's scale factor on the background (see the module docstring), or None."""
    ok = (expected > 0) & (observed > 0) & ~np.asarray(heap_mask, dtype=bool)
    r = observed[ok] / expected[ok]
    r = r[(r > 1.0 - band) & (r < 1.0 + band)]
    if r.size < min_pixels:
        return None
    return float(np.median(r))


def calibrate(observed: np.ndarray, expected: np.ndarray, heap_mask: np.ndarray) -> tuple[np.ndarray, float | None]:
    """``observed`` divided by its scale on the background, and the scale (None: left as it is)."""
    s = depth_scale(observed, expected, heap_mask)
    if s is None:
        return observed, None
    return (observed / np.float32(s)).astype(np.float32), s
