"""Pure measures: speed, balance, exploit checks, the Measures record and SimSettings."""

from __future__ import annotations

import dataclasses
import json
import math

import pandas as pd
import pytest

from revolt.errors import ConfigError, RevoltError
from revolt.measures import is_valid, valid_mask
from revolt.sim import Measures, SimSettings, balance, exploit, failed, speed_cm_s


def test_speed_is_straight_line_distance_over_time() -> None:
    # 3-4-5 triangle in metres over 10 s: 0.5 m/s = 50 cm/s; z plays no part.
    assert speed_cm_s((0.0, 0.0, 0.03), (3.0, 4.0, 0.5), 10.0) == pytest.approx(50.0)
    assert speed_cm_s((1.0, 1.0), (1.0, 1.0), 5.0) == 0.0
    assert speed_cm_s((0.0, 0.0), (1.0, 0.0), 0.0) == 0.0


def test_balance_is_one_when_flat_and_lower_when_tilted() -> None:
    assert balance([0.0] * 10, [0.0] * 10) == 1.0
    # Every sample rolled by 18 degrees: 1 - 18 N / (N 360) = 0.95.
    assert balance([math.radians(18.0)] * 5, [0.0] * 5) == pytest.approx(0.95)
    # Signs do not cancel: a rocking body is not balanced.
    rocking = balance([0.3, -0.3, 0.3, -0.3], [0.1, -0.1, 0.1, -0.1])
    assert rocking == pytest.approx(1.0 - math.degrees(0.4 * 4) / (4 * 360.0))
    # Upside down (roll 180 degrees, pitch 0) is the middle of the scale.
    assert balance([math.pi], [0.0]) == pytest.approx(0.5)
    assert balance([], []) == 1.0
    with pytest.raises(ValueError):
        balance([0.0, 0.1], [0.0])


def test_exploit_catches_nan_flight_and_speed() -> None:
    args = {"max_height": 0.5, "max_speed": 5.0}
    assert exploit((0.1, 0.2, 0.03), (0.1, 0.0, 0.0), 1.5, **args) is None
    assert "non-finite" in str(exploit((0.1, math.nan, 0.03), (0.0, 0.0, 0.0), 0.0, **args))
    assert "non-finite" in str(exploit((0.1, 0.1, 0.03), (0.0, 0.0, 0.0), math.inf, **args))
    assert "above the ground" in str(exploit((0.0, 0.0, 0.8), (0.0, 0.0, 0.0), 0.0, **args))
    assert "m/s" in str(exploit((0.0, 0.0, 0.03), (3.0, 4.0, 1.0), 0.0, **args))


def test_failed_measures_carry_worst_objectives() -> None:
    m = failed("exploit: core moving at 9 m/s", 10.0, lifetime=2.5)
    assert (m.valid, m.speed, m.remaining_charge, m.energy, m.balance) == (False, 0, 0, 10.0, 0)
    assert m.failure == "exploit: core moving at 9 m/s"
    assert m.lifetime == 2.5
    assert not is_valid(m)


def test_validity_is_one_rule_for_measures_and_frames() -> None:
    good = Measures(1.0, 2.0, 3.0, 0.9, 60.0, False)
    rows = [good, failed("crash", 10.0), dataclasses.replace(good, speed=math.nan)]
    assert [is_valid(m) for m in rows] == [True, False, False]
    assert valid_mask(rows).tolist() == [True, False, False]
    frame = pd.DataFrame([m.to_dict() for m in rows])
    assert valid_mask(frame).tolist() == [True, False, False]
    assert valid_mask([]).tolist() == []


def test_measures_round_trip_exactly_through_json() -> None:
    m = Measures(
        speed=0.1 + 0.2,
        remaining_charge=10.0 / 3.0,
        energy=20.0 / 3.0,
        balance=0.987654321012345,
        lifetime=59.995,
        depleted=True,
        final_pose=(0.1, -2.0 / 7.0, 0.0275, 0.0, 0.0, math.sin(0.3), math.cos(0.3)),
    )
    back = Measures.from_dict(json.loads(json.dumps(m.to_dict())))
    assert back == m
    assert back.final_pose == m.final_pose and isinstance(back.final_pose, tuple)
    failure = failed("worker crashed (exit code -11), retried 1x", 10.0)
    assert Measures.from_dict(json.loads(json.dumps(failure.to_dict()))) == failure


def test_measures_from_dict_names_bad_keys() -> None:
    data = failed("x", 1.0).to_dict()
    del data["speed"]
    data["sped"] = 1.0
    with pytest.raises(RevoltError, match=r"speed.*sped"):
        Measures.from_dict(data)


def test_sim_settings_defaults_follow_the_paper() -> None:
    s = SimSettings()
    assert (s.duration, s.timestep, s.control_hz, s.sample_hz) == (60.0, 0.005, 8.0, 5.0)
    assert (s.capacity, s.power, s.friction) == (10.0, "positive", 1.0)
    assert (s.steps, s.control_every, s.sample_every) == (12000, 25, 40)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("duration", -1.0, "duration: must be a number in"),
        ("duration", math.nan, "duration"),
        ("timestep", 0.5, "timestep"),
        ("control_hz", 1000.0, "control_hz: must be at most 1 / timestep = 200 Hz"),
        ("sample_hz", 0.0, "sample_hz"),
        ("capacity", 0.0, "capacity"),
        ("power", "braking", "power: must be one of 'positive', 'absolute', 'original'"),
        ("solver_iterations", 2.5, "solver_iterations: must be an integer"),
        ("solver_iterations", 0, "solver_iterations"),
        ("friction", -0.1, "friction"),
        ("max_core_speed", "fast", "max_core_speed"),
        ("duration", True, "duration"),
    ],
)
def test_sim_settings_reject_bad_values(field: str, value: object, message: str) -> None:
    with pytest.raises(ConfigError, match=message) as info:
        SimSettings(**{field: value})  # type: ignore[arg-type]
    assert info.value.key == field
