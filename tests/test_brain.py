"""The oscillator brain: outputs, clamping and the mapping onto joint angles."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from revolt.brain import JOINT_LIMIT, Brain, Oscillator

PARAM = st.floats(min_value=1.0, max_value=10.0)
OSCILLATORS = st.lists(st.builds(Oscillator, PARAM, PARAM, PARAM), min_size=1, max_size=10)


def reference_target(o: Oscillator, t: float) -> float:
    """The REFERENCE formula, one oscillator at a time."""
    y = 0.5 + (o.amplitude / 2) * math.sin(2 * math.pi * t / o.period - 2 * math.pi * o.phase)
    y = min(max(y, 0.0), 1.0)
    return -math.pi / 4 + y * (math.pi / 2)


@settings(max_examples=50, deadline=None)
@given(oscillators=OSCILLATORS, t=st.floats(min_value=0.0, max_value=60.0))
def test_targets_follow_the_formula_in_joint_order(oscillators: list[Oscillator], t: float) -> None:
    brain = Brain(tuple(oscillators))
    targets = brain.targets(t)
    assert targets.shape == (len(oscillators),)
    expected = [reference_target(o, t) for o in oscillators]
    np.testing.assert_allclose(targets, expected, rtol=0, atol=1e-9)
    assert np.all(np.abs(targets) <= JOINT_LIMIT + 1e-12)


def test_large_amplitude_saturates_to_the_joint_limits() -> None:
    brain = Brain((Oscillator(period=2.0, phase=1.0, amplitude=10.0),))
    times = np.linspace(0.0, 2.0, 401)
    targets = np.array([brain.targets(t)[0] for t in times])
    at_limit = np.isclose(np.abs(targets), math.pi / 4)
    assert at_limit.mean() > 0.85  # square-ish wave
    assert targets.max() == math.pi / 4 and targets.min() == -math.pi / 4


def test_output_is_periodic_with_the_period() -> None:
    brain = Brain((Oscillator(3.0, 1.25, 0.8), Oscillator(7.0, 2.0, 1.0)))
    for t in (0.0, 0.4, 1.9, 5.5):
        np.testing.assert_allclose(brain.targets(t)[0], brain.targets(t + 3.0)[0], atol=1e-12)
        np.testing.assert_allclose(brain.targets(t)[1], brain.targets(t + 7.0)[1], atol=1e-12)


def test_small_amplitude_stays_inside_the_range() -> None:
    brain = Brain((Oscillator(period=4.0, phase=1.0, amplitude=0.5),))
    targets = [brain.targets(t)[0] for t in np.linspace(0, 4, 101)]
    # y spans 0.25..0.75, i.e. half the hinge range.
    assert math.isclose(max(targets), math.pi / 8, abs_tol=1e-3)
    assert math.isclose(min(targets), -math.pi / 8, abs_tol=1e-3)


def test_a_brain_without_joints_gives_no_targets() -> None:
    assert Brain().targets(1.0).shape == (0,)
    assert Brain().joints == 0
