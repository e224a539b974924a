"""Bodies: modules, development on the grid, descriptors, URDF and drawings."""

from revolt.body.descriptors import DESCRIPTOR_NAMES, descriptors
from revolt.body.develop import Body, Module, Robot, develop, develop_json
from revolt.body.draw import (
    DRAWING_FORMATS,
    add_key,
    body_figure,
    draw_body,
    drawing_format,
    key_handles,
    save_body,
)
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
    "DRAWING_FORMATS",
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
    "add_key",
    "body_figure",
    "descriptors",
    "develop",
    "develop_json",
    "draw_body",
    "drawing_format",
    "key_handles",
    "save_body",
    "to_urdf",
]
