"""The colours every view shares: vehicle palette and uncertainty colour map."""

import numpy as np

from bridge.views.palette import _lab, uncertainty_colours, vehicle_colours


def test_palette_stays_distinct_for_forty_aircraft_and_is_prefix_stable() -> None:
    colours = vehicle_colours(40)
    lab = _lab(colours / 255.0)
    d = np.linalg.norm(lab[:, None] - lab[None], axis=2) + np.eye(40) * 1e9
    assert d[:30, :30].min() >= 30.0 and d.min() >= 25.0
    np.testing.assert_array_equal(vehicle_colours(12), colours[:12])


def test_uncertainty_colours_follow_the_png_colour_map() -> None:
    from matplotlib import colormaps
    from matplotlib.colors import LogNorm

    z = np.array([1.0, 0.5, 0.02, 0.001, 1e-6])
    share = LogNorm(0.02**2, 1.0)(np.clip(z, 0.02**2, 1))
    want = np.round(255 * colormaps["viridis"](share))[:, :3]
    np.testing.assert_array_equal(uncertainty_colours(z, 0.02), want.astype(np.uint8))
