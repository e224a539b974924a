"""Simulation: PyBullet world, battery accounting, measures, one evaluation, a pool.

``evaluate(genotype_json, settings, limits)`` develops and simulates one robot and returns
its :class:`Measures`; :class:`EvaluationPool` runs batches of them on worker processes.
"""

from revolt.sim.battery import discharge, make_meter, step_work
from revolt.sim.evaluate import Recorder, evaluate, run_episode, simulate
from revolt.sim.measures import Measures, balance, exploit, failed, speed_cm_s
from revolt.sim.pool import EvalTask, EvaluationPool, evaluate_task
from revolt.sim.settings import SimSettings
from revolt.sim.world import World, get_world

__all__ = [
    "EvalTask",
    "EvaluationPool",
    "Measures",
    "Recorder",
    "SimSettings",
    "World",
    "balance",
    "discharge",
    "evaluate",
    "evaluate_task",
    "exploit",
    "failed",
    "get_world",
    "make_meter",
    "run_episode",
    "simulate",
    "speed_cm_s",
    "step_work",
]
