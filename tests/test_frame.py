import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flight.local_frame import LocalFrame


@settings(max_examples=60, deadline=None)
@given(
    lat0=st.floats(-80.0, 80.0),
    lon0=st.floats(-179.0, 179.0),
    alt0=st.floats(-100.0, 3000.0),
    e=st.floats(-20_000.0, 20_000.0),
    n=st.floats(-20_000.0, 20_000.0),
    u=st.floats(-500.0, 5_000.0),
)
def test_enu_geodetic_round_trip(
    lat0: float, lon0: float, alt0: float, e: float, n: float, u: float
) -> None:
    frame = LocalFrame(lat0, lon0, alt0)
    lat, lon, alt = frame.to_geodetic(e, n, u)
    e2, n2, u2 = frame.to_enu(lat, lon, alt)
    assert isinstance(e2, float)
    assert max(abs(e2 - e), abs(n2 - n), abs(u2 - u)) < 1e-6


def test_axes_point_east_north_up_and_arrays_keep_shape() -> None:
    frame = LocalFrame(47.0, 8.0, 400.0)
    lat, lon, alt = frame.to_geodetic(np.array([0.0, 1000.0, 0.0]), np.array([1000.0, 0.0, 0.0]),
                                      np.array([0.0, 0.0, 10.0]))  # fmt: skip
    assert lat.shape == (3,)
    assert lat[0] > 47.0 and math.isclose(lon[0], 8.0, abs_tol=1e-9)  # north
    assert lon[1] > 8.0 and math.isclose(lat[1], 47.0, abs_tol=1e-4)  # east
    assert alt[2] == pytest.approx(410.0)
    # 1 km north is about 1/111 degree of latitude
    assert lat[0] - 47.0 == pytest.approx(1000.0 / 111_200.0, rel=0.01)


def test_bad_origin_is_rejected() -> None:
    with pytest.raises(ValueError, match="lat0_deg"):
        LocalFrame(91.0, 0.0)
