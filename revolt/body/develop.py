"""Development: read the rewritten sentence with a turtle and build body and brain.

The body lives on a flat 2-D grid of cells, one module per cell, the core at (0, 0)
facing +x. A module's ``facing`` is the grid direction from its parent to it, in quarter
turns counter-clockwise from +x; its back slot faces its parent. Mounting commands pick
a slot of the cursor module, and the next module symbol is placed there if the slot and
its cell are free and the limits allow; otherwise it is skipped. Moving commands walk the
tree through a stack of cursors. :class:`~revolt.body.modules.BodySettings` decides the
rules the original system and revolt 0.1 differ on: whether a failed mount keeps its
command, whether the core's back can be reached, and how the limits are counted.

A touch sensor takes a slot of a core or brick but no grid cell; the cursor stays where
it was, and moving commands never enter a sensor.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from revolt.body.modules import BRICK, CORE, HINGE, SENSOR, BodySettings
from revolt.brain import Brain, Oscillator
from revolt.genotype import Genotype, GenotypeSettings, Symbol, alphabet, from_json, rewrite

#: Grid steps for facings 0..3 (quarter turns counter-clockwise from +x).
DIRECTIONS: tuple[tuple[int, int], ...] = ((1, 0), (0, 1), (-1, 0), (0, -1))
#: Quarter turns of each slot relative to the module's facing.
SLOT_TURNS = {"front": 0, "left": 1, "right": 3, "back": 2}
SLOTS = {
    CORE: ("front", "left", "right", "back"),
    BRICK: ("front", "left", "right"),
    HINGE: ("front",),
    SENSOR: (),
}
#: The core slots that must all be taken before a module can go to its back.
SIDES = ("front", "left", "right")
#: Which kind each module symbol places.
KIND_OF = {
    alphabet.BRICK: BRICK,
    alphabet.HORIZONTAL_JOINT: HINGE,
    alphabet.VERTICAL_JOINT: HINGE,
    alphabet.SENSOR: SENSOR,
}
MOUNT_SLOT = {"addf": "front", "addl": "left", "addr": "right"}
MOVE_SLOT = {"movef": "front", "movel": "left", "mover": "right"}
#: Which oscillator field each brain command perturbs.
PERTURBED = {"brainperperturb": 0, "brainoffperturb": 1, "brainampperturb": 2}

Cell = tuple[int, int]


@dataclass(frozen=True)
class Module:
    """One module of a body, numbered in order of placement (the core is 0)."""

    index: int
    kind: str
    parent: int | None
    slot: str | None  # the parent's slot this module sits in
    cell: Cell
    facing: int
    vertical: bool = False  # hinges only: an AJ2, turned to lift rather than swing

    @property
    def direction(self) -> Cell:
        """The grid step from the parent towards this module."""
        return DIRECTIONS[self.facing]


@dataclass(frozen=True)
class Body:
    """The modules of a robot; hinges in this order are the joints of URDF and brain.

    ``layout`` is where its modules sit in space (:data:`revolt.body.modules.LAYOUTS`),
    chosen by the body settings it was developed with.
    """

    modules: tuple[Module, ...]
    layout: str = "robogen"
    _children: dict[int, dict[str, int]] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        children: dict[int, dict[str, int]] = {m.index: {} for m in self.modules}
        for module in self.modules:
            if module.parent is not None and module.slot is not None:
                children[module.parent][module.slot] = module.index
        object.__setattr__(self, "_children", children)

    def children(self, index: int) -> dict[str, int]:
        """The modules attached to module ``index``, by slot."""
        return dict(self._children[index])

    @property
    def structure(self) -> tuple[Module, ...]:
        """The modules that take a grid cell (all but the sensors)."""
        return tuple(m for m in self.modules if m.kind != SENSOR)

    @property
    def sensors(self) -> int:
        """Number of touch sensors."""
        return sum(1 for m in self.modules if m.kind == SENSOR)

    @property
    def hinges(self) -> tuple[Module, ...]:
        """The hinges in joint order."""
        return tuple(m for m in self.modules if m.kind == HINGE)

    @property
    def joints(self) -> int:
        """Number of hinges."""
        return sum(1 for m in self.modules if m.kind == HINGE)

    @property
    def bricks(self) -> int:
        """Number of bricks."""
        return sum(1 for m in self.modules if m.kind == BRICK)


@dataclass(frozen=True)
class Robot:
    """A developed robot: its body and the brain that drives its hinges."""

    body: Body
    brain: Brain


def develop_json(genotype_json: str, genotype: GenotypeSettings, limits: BodySettings) -> Robot:
    """The robot a stored or new genotype (its JSON form) develops into under an
    experiment's genotype and body settings: the one way a genotype becomes a robot
    (evolution, replay, analysis, calibration and ``revolt sample`` all come here)."""
    return develop(from_json(genotype_json), limits, genotype.iterations)


def develop(genotype: Genotype, limits: BodySettings, iterations: int) -> Robot:
    """Rewrite the genotype ``iterations`` times and build its robot (deterministic).

    Callers that develop a genotype of an experiment go through :func:`develop_json`,
    which passes that experiment's settings.
    """
    turtle = _Turtle(limits)
    for symbol in rewrite(genotype, iterations):
        turtle.read(symbol)
    return turtle.robot()


class _Turtle:
    """The interpreter's state while it reads one sentence."""

    def __init__(self, settings: BodySettings) -> None:
        self.settings = settings
        self.modules = [Module(0, CORE, None, None, (0, 0), 0)]
        self.children: dict[int, dict[str, int]] = {0: {}}
        self.occupied: set[Cell] = {(0, 0)}
        self.counts = {BRICK: 0, HINGE: 0, SENSOR: 0}
        self.cursor = 0
        self.stack: list[int] = []
        self.mount: str | None = None
        self.oscillators: list[list[float]] = []

    def read(self, symbol: Symbol) -> None:
        name = symbol.name
        if name in MOUNT_SLOT:
            self.mount = MOUNT_SLOT[name]
        elif name in KIND_OF:
            self._place(symbol)
        elif name in MOVE_SLOT:
            self._move(MOVE_SLOT[name])
        elif name == "moveb":
            if self.stack:
                self.cursor = self.stack.pop()
        elif name in PERTURBED and self.oscillators:
            # Brain commands act on the most recently placed joint.
            values = self.oscillators[-1]
            slot = PERTURBED[name]
            values[slot] = _clamp(values[slot] + symbol.params[0])
        # C (already placed as the root) and brain commands before any joint do nothing.

    def _slot(self, slot: str) -> str:
        # A hinge has only its front slot; left and right on a hinge mean front.
        return "front" if self.modules[self.cursor].kind == HINGE else slot

    def _place(self, symbol: Symbol) -> None:
        if self.mount is None:
            return
        if self.settings.mount == "used":
            mount, self.mount = self.mount, None
        else:
            mount = self.mount  # kept until a module is placed with it
        kind = KIND_OF[symbol.name]
        parent = self.modules[self.cursor]
        if kind == SENSOR and parent.kind == HINGE:
            return  # a hinge carries no sensor
        slot = self._target_slot(parent, self._slot(mount))
        if slot is None or not self._room_for(kind):
            return
        if kind == SENSOR:
            self._add(symbol, kind, parent, slot, cell=None)
            return
        facing = (parent.facing + SLOT_TURNS[slot]) % 4
        step = DIRECTIONS[facing]
        cell = (parent.cell[0] + step[0], parent.cell[1] + step[1])
        if cell not in self.occupied:
            self._add(symbol, kind, parent, slot, cell)

    def _target_slot(self, parent: Module, slot: str) -> str | None:
        """The free slot of ``parent`` a mount lands in, or None."""
        taken = self.children[parent.index]
        # The original reaches the core's back only this way: once its front, left and
        # right are taken, any mount on the core goes to the back.
        sides_full = all(side in taken for side in SIDES)
        if self.settings.back_slot and parent.kind == CORE and sides_full:
            return None if "back" in taken else "back"
        if slot not in SLOTS[parent.kind] or slot in taken:
            return None
        return slot

    def _add(self, symbol: Symbol, kind: str, parent: Module, slot: str, cell: Cell | None) -> None:
        facing = (parent.facing + SLOT_TURNS[slot]) % 4
        if cell is None:  # a sensor: its "cell" is the one it faces, never taken
            step = DIRECTIONS[facing]
            where = (parent.cell[0] + step[0], parent.cell[1] + step[1])
        else:
            where = cell
            self.occupied.add(cell)
        module = Module(
            len(self.modules),
            kind,
            parent.index,
            slot,
            where,
            facing,
            vertical=symbol.name == alphabet.VERTICAL_JOINT,
        )
        self.modules.append(module)
        self.children[parent.index][slot] = module.index
        self.children[module.index] = {}
        self.counts[kind] += 1
        self.mount = None
        if kind == SENSOR:
            return  # the cursor stays on the parent
        if kind == HINGE:
            self.oscillators.append([_clamp(p) for p in symbol.params])
        self.stack.append(self.cursor)
        self.cursor = module.index

    def _room_for(self, kind: str) -> bool:
        s, counts = self.settings, self.counts
        if s.limit_rule == "revolve":
            # The original counts joints from one, and its gate stops every module once
            # the joint count is full; bricks and joints share the structural cap.
            structural = counts[BRICK] + counts[HINGE]
            return counts[HINGE] < s.joint_cap and structural < s.max_bricks
        if kind == SENSOR:
            return True
        limit = s.max_joints if kind == HINGE else s.max_bricks
        return counts[kind] < limit

    def _move(self, slot: str) -> None:
        child = self.children[self.cursor].get(self._slot(slot))
        if child is not None and self.modules[child].kind != SENSOR:
            self.stack.append(self.cursor)
            self.cursor = child

    def robot(self) -> Robot:
        oscillators = tuple(Oscillator(*values) for values in self.oscillators)
        body = Body(tuple(self.modules), self.settings.layout)
        return Robot(body, Brain(oscillators))


def _clamp(value: float) -> float:
    low, high = alphabet.OSCILLATOR_RANGE
    return min(max(value, low), high)
