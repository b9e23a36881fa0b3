"""Depth frames the selector cannot use are refused with InputError naming the depth image."""

import numpy as np
import pytest

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.robot.perception.perceive import perceive, workspace_of


@pytest.mark.parametrize(
    "make",
    [
        pytest.param(lambda d: np.full_like(d, np.nan), id="all-nan"),
        pytest.param(lambda d: np.full_like(d, np.inf), id="all-inf"),
        pytest.param(lambda d: np.zeros_like(d), id="all-zero"),
        pytest.param(lambda d: -d, id="negative"),
        pytest.param(lambda d: d.ravel(), id="flat"),
        pytest.param(lambda d: d[:, :, None].repeat(3, axis=2), id="three-channels"),
        pytest.param(lambda d: d[:10, :10], id="wrong-size"),
        pytest.param(lambda d: d + 10.0, id="beyond-the-workspace"),
    ],
)
def test_unusable_depth_is_refused(settled_frame, small_scenario, make):
    depth, X_WC, camera_info = settled_frame
    data = np.asarray(depth.data, dtype=np.float32)[:, :, 0]
    with pytest.raises(InputError, match="depth") as err:
        perceive(make(data), camera_info, X_WC, workspace_of(small_scenario))
    assert "\n" not in str(err.value)
