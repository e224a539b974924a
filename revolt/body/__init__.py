"""Bodies: modules, development on the grid, descriptors, URDF and drawings."""

from revolt.body.descriptors import DESCRIPTOR_NAMES, descriptors
from revolt.body.develop import Body, Module, Robot, develop
from revolt.body.draw import draw_body, save_body_png
from revolt.body.modules import (
    BRICK,
    CORE,
    HINGE,
    HINGE_EFFORT,
    HINGE_LIMIT,
    HINGE_VELOCITY,
    MASS,
    SENSOR,
    BodySettings,
)
from revolt.body.urdf import to_urdf

__all__ = [
    "BRICK",
    "CORE",
    "DESCRIPTOR_NAMES",
    "HINGE",
    "HINGE_EFFORT",
    "HINGE_LIMIT",
    "HINGE_VELOCITY",
    "MASS",
    "SENSOR",
    "Body",
    "BodySettings",
    "Module",
    "Robot",
    "descriptors",
    "develop",
    "draw_body",
    "save_body_png",
    "to_urdf",
]
