"""Development: read the rewritten sentence with a turtle and build body and brain.

The body lives on a flat 2-D grid of cells, one module per cell, the core at (0, 0)
facing +x. A module's ``facing`` is the grid direction from its parent to it, in quarter
turns counter-clockwise from +x; its back slot faces its parent. Mounting commands pick
a slot of the cursor module, and the next module symbol is placed there if the slot and
its cell are free and the limits allow; otherwise it is skipped. Either way the mounting
command is used up. Moving commands walk the tree through a stack of cursors.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from revolt.body.modules import BRICK, CORE, HINGE, BodyLimits
from revolt.brain import Brain, Oscillator
from revolt.genotype import Genotype, Symbol, alphabet, rewrite

#: Grid steps for facings 0..3 (quarter turns counter-clockwise from +x).
DIRECTIONS: tuple[tuple[int, int], ...] = ((1, 0), (0, 1), (-1, 0), (0, -1))
#: Quarter turns of each slot relative to the module's facing.
SLOT_TURNS = {"front": 0, "left": 1, "right": 3, "back": 2}
SLOTS = {
    CORE: ("front", "left", "right", "back"),
    BRICK: ("front", "left", "right"),
    HINGE: ("front",),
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
    """The modules of a robot; hinges in this order are the joints of URDF and brain."""

    modules: tuple[Module, ...]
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


def develop(genotype: Genotype, limits: BodyLimits, iterations: int) -> Robot:
    """Rewrite the genotype ``iterations`` times and build its robot (deterministic).

    Callers that develop a genotype of an experiment go through
    :meth:`revolt.executors.EvalTask.develop`, which passes that experiment's settings.
    """
    turtle = _Turtle(limits)
    for symbol in rewrite(genotype, iterations):
        turtle.read(symbol)
    return turtle.robot()


class _Turtle:
    """The interpreter's state while it reads one sentence."""

    def __init__(self, limits: BodyLimits) -> None:
        self.limits = limits
        self.modules = [Module(0, CORE, None, None, (0, 0), 0)]
        self.children: dict[int, dict[str, int]] = {0: {}}
        self.occupied: set[Cell] = {(0, 0)}
        self.cursor = 0
        self.stack: list[int] = []
        self.mount: str | None = None
        self.oscillators: list[list[float]] = []

    def read(self, symbol: Symbol) -> None:
        name = symbol.name
        if name in MOUNT_SLOT:
            self.mount = MOUNT_SLOT[name]
        elif name == alphabet.BRICK or name in alphabet.JOINT_SYMBOLS:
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
        slot, self.mount = self._slot(self.mount), None
        parent = self.modules[self.cursor]
        kind = BRICK if symbol.name == alphabet.BRICK else HINGE
        if slot not in SLOTS[parent.kind] or slot in self.children[parent.index]:
            return
        facing = (parent.facing + SLOT_TURNS[slot]) % 4
        step = DIRECTIONS[facing]
        cell = (parent.cell[0] + step[0], parent.cell[1] + step[1])
        if cell in self.occupied or not self._room_for(kind):
            return
        module = Module(
            len(self.modules),
            kind,
            parent.index,
            slot,
            cell,
            facing,
            vertical=symbol.name == alphabet.VERTICAL_JOINT,
        )
        self.modules.append(module)
        self.children[parent.index][slot] = module.index
        self.children[module.index] = {}
        self.occupied.add(cell)
        if kind == HINGE:
            self.oscillators.append([_clamp(p) for p in symbol.params])
        self.stack.append(self.cursor)
        self.cursor = module.index

    def _room_for(self, kind: str) -> bool:
        count = sum(1 for m in self.modules if m.kind == kind)
        limit = self.limits.max_joints if kind == HINGE else self.limits.max_bricks
        return count < limit

    def _move(self, slot: str) -> None:
        child = self.children[self.cursor].get(self._slot(slot))
        if child is not None:
            self.stack.append(self.cursor)
            self.cursor = child

    def robot(self) -> Robot:
        oscillators = tuple(Oscillator(*values) for values in self.oscillators)
        return Robot(Body(tuple(self.modules)), Brain(oscillators))


def _clamp(value: float) -> float:
    low, high = alphabet.OSCILLATOR_RANGE
    return min(max(value, low), high)
