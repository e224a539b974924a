"""Simulation: engines, battery accounting and the measures of one run.

A :class:`Job` (URDF, brain, :class:`SimSettings`) goes in, :class:`Measures` come out:
:func:`simulate` runs one with the settings' engine, optionally watched by a
:class:`Recorder`, :func:`run_jobs` a batch. Where many jobs run (processes, a cluster)
is the executors' business; which engines exist is :mod:`revolt.sim.registry`'s.
"""

import os

# MuJoCo picks its OpenGL backend when it is first imported, and without a display only EGL
# can draw (Mesa's software renderer will do). Every engine module is imported after this
# package, so MuJoCo's pictures work headless unless MUJOCO_GL says otherwise.
os.environ.setdefault("MUJOCO_GL", "egl")

from revolt.measures import Measures, Pose
from revolt.sim.battery import discharge, make_meter, step_work
from revolt.sim.engine import (
    ENGINES,
    Engine,
    batch_size,
    engine_version,
    get_engine,
    run_jobs,
    simulate,
    warm_up,
)
from revolt.sim.episode import euler_angles
from revolt.sim.job import Job
from revolt.sim.recording import Camera, ControlState, Frame, Recorder, Scene
from revolt.sim.scoring import balance, exploit, failed, speed_cm_s
from revolt.sim.settings import SimSettings

__all__ = [
    "ENGINES",
    "Camera",
    "ControlState",
    "Engine",
    "Frame",
    "Job",
    "Measures",
    "Pose",
    "Recorder",
    "Scene",
    "SimSettings",
    "balance",
    "batch_size",
    "discharge",
    "engine_version",
    "euler_angles",
    "exploit",
    "failed",
    "get_engine",
    "make_meter",
    "run_jobs",
    "simulate",
    "speed_cm_s",
    "step_work",
    "warm_up",
]
