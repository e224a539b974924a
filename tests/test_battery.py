"""Battery accounting: the paper's positive work, the original's absolute work."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from revolt.errors import ConfigError
from revolt.sim import discharge, make_meter, step_work

finite = st.floats(min_value=-10.0, max_value=10.0, allow_nan=False)
joint_lists = st.integers(min_value=0, max_value=12).flatmap(
    lambda n: st.tuples(
        st.lists(finite, min_size=n, max_size=n),
        st.lists(finite, min_size=n, max_size=n),
        st.lists(finite, min_size=n, max_size=n),
    )
)


def test_positive_work_counts_only_driving_joints() -> None:
    # Joint 0 drives (torque along the motion), joint 1 brakes (torque against it).
    torques, v_prev, v = [0.2, 0.1], [1.0, 2.0], [3.0, -4.0]
    # Mid-step velocities: 2.0 and -1.0; powers 0.4 W and -0.1 W.
    assert step_work(torques, v_prev, v, 0.005) == pytest.approx(0.4 * 0.005)
    assert step_work(torques, v_prev, v, 0.005, "absolute") == pytest.approx(0.5 * 0.005)


def test_mid_step_velocity_is_used() -> None:
    # A joint that speeds up from 0 to 2 rad/s did its work at a mean 1 rad/s.
    assert step_work([1.0], [0.0], [2.0], 0.01) == pytest.approx(0.01)


@given(joint_lists, st.floats(min_value=1e-4, max_value=0.05))
def test_absolute_is_never_below_positive(lists: tuple[list[float], ...], dt: float) -> None:
    torques, v_prev, v = lists
    positive = step_work(torques, v_prev, v, dt)
    assert positive >= 0.0
    assert step_work(torques, v_prev, v, dt, "absolute") >= positive


@given(joint_lists, st.sampled_from(["positive", "absolute"]))
def test_meter_matches_step_work_and_rolls_velocities(
    lists: tuple[list[float], ...], power: str
) -> None:
    torques, v_prev, v = lists
    # The meter reads PyBullet's joint-state tuples: (position, velocity, forces, torque).
    states = [(0.0, vel, (0.0,) * 6, tau) for vel, tau in zip(v, torques, strict=True)]
    carried = list(v_prev)
    per_dt = make_meter(power)(states, carried)
    assert per_dt * 0.005 == pytest.approx(step_work(torques, v_prev, v, 0.005, power), abs=1e-12)
    assert carried == v


def test_discharge_never_goes_negative() -> None:
    assert discharge(10.0, 4.0) == (4.0, 6.0, False)
    assert discharge(10.0, 12.5) == (10.0, 0.0, True)
    assert discharge(10.0, 10.0) == (10.0, 0.0, True)
    assert discharge(10.0, 0.0) == (0.0, 10.0, False)


def test_unknown_power_mode_names_the_field() -> None:
    with pytest.raises(ConfigError, match="power"):
        step_work([1.0], [0.0], [1.0], 0.01, "braking")
    with pytest.raises(ConfigError, match="power"):
        make_meter("braking")
