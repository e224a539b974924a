"""Every config key, read from the settings classes when the documentation is built.

Nothing here lists a key, a default or a range: the sections are the dataclass fields of
:class:`~revolt.config.ExperimentConfig` whose type is a dataclass (a field of such a
class that is itself a dataclass is a nested table), a section's keys are what the config
loader allows (:func:`revolt.typecheck.field_hints`), the defaults are a default
instance's, and the allowed values are what the loader answers when it is handed a value
out of any sensible range: each probe goes through :meth:`ExperimentConfig.from_dict`,
the path a config file takes, and its one-line error is the table's entry. A field's
``metadata`` may add ``doc`` and ``unit``; without them the unit is read off the range.

The directive ``config-keys`` renders the tables in a page (:func:`setup` registers it).
"""

from __future__ import annotations

import dataclasses
import math
import re
import sys
import types
import typing
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from revolt.config import ExperimentConfig
from revolt.errors import ConfigError
from revolt.legacy import ADDED
from revolt.sim import registry
from revolt.typecheck import field_hints

if TYPE_CHECKING:
    from sphinx.application import Sphinx

#: The fields of an experiment that are not keys of a table (the table's own name).
_NOT_KEYS = ("name",)
_BIG = 1e12
_GOT = re.compile(r"\s*\(got .*\)$")
# The unit a range message ends with: "in (0, 3600] s", ">= 0 J".
_UNIT = re.compile(r"[\])] ([^(]+?)(?: \(.*\))?$|(?:>=?|at most) -?[\d.e+]+ ([A-Za-z/]+)$")


@dataclass(frozen=True)
class Key:
    """One config key: where it is written and what it takes."""

    table: str
    key: str
    type: str
    default: str
    unit: str
    allowed: str
    doc: str
    legacy: str


def sections() -> list[tuple[str, type[Any]]]:
    """``(table, settings class)`` of every section, nested tables after their parent."""
    hints = typing.get_type_hints(ExperimentConfig)
    out: list[tuple[str, type[Any]]] = []
    for f in dataclasses.fields(ExperimentConfig):
        if _is_settings(hints[f.name]):
            out.extend(_tables(f.name, hints[f.name]))
    return out


def run_keys() -> list[Key]:
    """The keys written beside the sections (``seed``, ``repetitions``)."""
    hints = typing.get_type_hints(ExperimentConfig)
    defaults = ExperimentConfig.from_dict({"name": "probe"})
    out = []
    for f in dataclasses.fields(ExperimentConfig):
        hint = hints[f.name]
        if f.name in _NOT_KEYS or _is_settings(hint):
            continue
        allowed = _allowed({f.name: None}, f.name, hint)
        shown = _shown(getattr(defaults, f.name))
        out.append(Key("", f.name, _type_name(hint), shown, "", allowed, "", ""))
    return out


def keys(table: str, cls: type[Any]) -> list[Key]:
    """Every key of one section's table."""
    defaults = _defaults(cls)
    legacy = {(a.section, a.key): a for a in ADDED}
    out = []
    for name, hint in field_hints(cls).items():
        if _is_settings(hint):
            continue  # its own table
        meta = _metadata(cls, name)
        allowed = _allowed(_nest(table, name), f"{table}.{name}", hint)
        unit = str(meta.get("unit", "")) or _unit(allowed)
        added = legacy.get((table, name))
        before = f"{_shown(added.before)} (before {added.since})" if added else ""
        shown = _shown(defaults[name]) if name in defaults else ""
        doc = str(meta.get("doc", ""))
        out.append(Key(table, name, _type_name(hint), shown, unit, allowed, doc, before))
    return out


def everything() -> Iterator[tuple[str, type[Any] | None, list[Key]]]:
    """``(table, class, keys)``: the run keys first, then every section."""
    yield "", None, run_keys()
    for table, cls in sections():
        yield table, cls, keys(table, cls)


# --- introspection ------------------------------------------------------------------------


def _is_settings(hint: Any) -> bool:
    return isinstance(hint, type) and dataclasses.is_dataclass(hint)


def _tables(table: str, cls: type[Any]) -> Iterator[tuple[str, type[Any]]]:
    yield table, cls
    for name, hint in field_hints(cls).items():
        if _is_settings(hint):
            yield from _tables(f"{table}.{name}", hint)


def _defaults(cls: type[Any]) -> dict[str, Any]:
    """A default instance's values, by key as a config spells it."""
    instance = cls()
    out = {f.name: getattr(instance, f.name) for f in dataclasses.fields(instance)}
    # Keys that are not fields (an engine's section, spelt flat) take their section's.
    for entry in registry.entries():
        if entry.settings is not None:
            own = entry.settings()
            out.update({key: getattr(own, name) for key, name in entry.keys.items()})
    return out


def _metadata(cls: type[Any], name: str) -> dict[str, Any]:
    for f in dataclasses.fields(cls):
        if f.name == name:
            doc = getattr(f, "doc", None)  # dataclasses.field(doc=...) from Python 3.14 on
            return {**({"doc": doc} if doc else {}), **f.metadata}
    return {}


def _nest(table: str, name: str) -> dict[str, Any]:
    """A config with ``name`` of ``table`` set to None, as nested mappings."""
    out: dict[str, Any] = {name: None}
    for part in reversed(table.split(".")):
        out = {part: out}
    return out


def _allowed(shape: dict[str, Any], key: str, hint: Any) -> str:
    """What the loader says to values far out of range (``; ``-joined, in order)."""
    said: list[str] = []
    for probe in _probes(hint):
        config = _filled(shape, probe)
        try:
            ExperimentConfig.from_dict({"name": "probe", **config})
        except ConfigError as exc:
            if exc.key == key or exc.key.endswith(f".{key}"):
                problem = _GOT.sub("", exc.problem).removeprefix("must be ")
                if problem not in said:
                    said.append(problem)
    return "; ".join(said)


def _filled(shape: dict[str, Any], value: Any) -> dict[str, Any]:
    return {k: _filled(v, value) if isinstance(v, dict) else value for k, v in shape.items()}


def _probes(hint: Any) -> list[Any]:
    """Values of the key's own type, far below and far above anything sensible."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        return [probe for arm in args if arm is not type(None) for probe in _probes(arm)]
    if origin is typing.Literal or hint is str:
        return ["\x00"]
    if origin is tuple:
        item = args[0] if args else float
        width = 1 if len(args) == 2 and args[1] is Ellipsis else max(1, len(args))
        return [[probe] * width for probe in _probes(item)]
    if hint is int:
        return [-int(_BIG), int(_BIG)]
    if hint is float:
        return [-_BIG, _BIG]
    return []  # bool: its type says it all


def _unit(allowed: str) -> str:
    for part in allowed.split("; "):
        found = _UNIT.search(part)
        if found:
            return found.group(1) or found.group(2)
    return ""


def _type_name(hint: Any) -> str:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        arms = [_type_name(arm) for arm in args if arm is not type(None)]
        return " or ".join(arms) + (" (optional)" if type(None) in args else "")
    if origin is typing.Literal:
        return "string"
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"array of {_type_name(args[0])}"
        return f"array of {len(args)} {_type_name(args[0]) if args else 'value'}s"
    names = {bool: "boolean", int: "integer", float: "number", str: "string"}
    return names.get(hint, getattr(hint, "__name__", str(hint)))


def _shown(value: Any) -> str:
    """A value as a TOML file writes it (an absent key for None)."""
    if value is None:
        return "absent"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float) and math.isfinite(value):
        return repr(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_shown(item) for item in value) + "]"
    if isinstance(value, str):
        return f'"{value}"'
    return str(value)


# --- the directive ---------------------------------------------------------------------

_HEAD = ("key", "type", "default", "unit", "allowed", "missing from an old stored config")


def markdown(table: str, cls: type[Any] | None, found: list[Key]) -> list[str]:
    """One section's table, in the Markdown of the site's pages."""
    where = f"`[protocol.{table}]`" if table else "`[protocol]`"
    if cls is None:
        lines = ["## Beside the sections", ""]
        lines.append(f"Written in {where}, `[experiments.NAME]` or `[profiles.NAME]`.")
    else:
        owner = public_name(cls)
        lines = [f"## `[{table}]`", ""]
        lines.append(
            f"Written in {where}, or the same table under `[experiments.NAME]` or "
            f"`[profiles.NAME]`. The settings class {{py:class}}`{owner}` explains each key."
        )
    lines += ["", _row(_HEAD), _row(("---",) * len(_HEAD))]
    for key in found:
        allowed = key.allowed or ("true or false" if key.type == "boolean" else "any")
        doc = f": {key.doc}" if key.doc else ""
        name = f"`{key.key}`{doc}"
        lines.append(
            _row((name, key.type, _code(key.default), key.unit, allowed, _code(key.legacy)))
        )
    return [*lines, ""]


def public_name(cls: type[Any]) -> str:
    """The name the API pages document ``cls`` under: the outermost package exporting it."""
    parts = cls.__module__.split(".")
    for end in range(1, len(parts) + 1):
        module = sys.modules.get(".".join(parts[:end]))
        if module is not None and cls.__name__ in getattr(module, "__all__", ()):
            return f"{module.__name__}.{cls.__name__}"
    return f"{cls.__module__}.{cls.__qualname__}"


def _code(text: str) -> str:
    return f"`{text}`" if text else ""


def _row(cells: tuple[str, ...]) -> str:
    # A table cell is one line of Markdown: its bars and stars are text.
    escaped = (c.replace("|", "\\|").replace("*", "\\*") for c in cells)
    return "| " + " | ".join(escaped) + " |"


def setup(app: Sphinx) -> dict[str, Any]:
    """Register ``config-keys``: a table per section of every key a config may give."""
    # Imported here: the tests read the tables without Sphinx installed.
    from docutils import nodes
    from sphinx.util.docutils import SphinxDirective

    class ConfigKeys(SphinxDirective):
        def run(self) -> list[nodes.Node]:
            lines: list[str] = []
            for table, cls, found in everything():
                lines += markdown(table, cls, found)
            return self.parse_text_to_nodes("\n".join(lines), allow_section_headings=True)

    app.add_directive("config-keys", ConfigKeys)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
