"""The L-system genotype: initialisation, variation, rewriting and its JSON form."""

from __future__ import annotations

import copy
import json
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from revolt.errors import ConfigError, UsageError
from revolt.genotype import (
    BRAIN_COMMANDS,
    CORE,
    MODULE_SYMBOLS,
    MOUNT_COMMANDS,
    MOVE_COMMANDS,
    Genotype,
    GenotypeSettings,
    LSystemVariation,
    Symbol,
    crossover,
    from_json,
    from_text,
    mutate,
    random_genotype,
    rewrite,
    to_json,
)

SEEDS = st.integers(min_value=0, max_value=2**32 - 1)


def evolved(seed: int, steps: int, config: GenotypeSettings) -> Genotype:
    """A genotype after a chain of random crossovers and mutations."""
    rng = np.random.default_rng(seed)
    genotype = random_genotype(rng, config)
    for _ in range(steps):
        if rng.random() < 0.3:
            genotype = crossover(genotype, random_genotype(rng, config), rng)
        genotype = mutate(genotype, rng, config)
    return genotype


@pytest.mark.parametrize("sensors", [True, False])
def test_random_genotype_is_groups_of_brain_mount_module_move(sensors: bool) -> None:
    genotype = random_genotype(np.random.default_rng(7), GenotypeSettings(sensors=sensors))
    lengths = {name: len(rule) for name, rule in genotype.rules.items()}
    groups = lengths["B"] // 4
    assert 1 <= groups <= 3
    names = ("C", "B", "AJ1", "AJ2", "ST") if sensors else ("C", "B", "AJ1", "AJ2")
    assert lengths == {name: 4 * groups + (name == "C") for name in names}
    assert genotype.rules[CORE][0] == Symbol(CORE)
    modules = ("B", "AJ1", "AJ2", "ST") if sensors else ("B", "AJ1", "AJ2")
    for name in genotype.names:
        body = genotype.rules[name][1:] if name == CORE else genotype.rules[name]
        for i, symbol in enumerate(body):
            expected = (BRAIN_COMMANDS, MOUNT_COMMANDS, modules, MOVE_COMMANDS)[i % 4]
            assert symbol.name in expected


def test_joint_parameters_are_drawn_in_range() -> None:
    rng = np.random.default_rng(3)
    joints = [
        s
        for _ in range(30)
        for rule in random_genotype(rng, GenotypeSettings()).rules.values()
        for s in rule
        if s.name in ("AJ1", "AJ2")
    ]
    assert joints
    assert all(1.0 <= p <= 10.0 for s in joints for p in s.params)


def test_same_generator_state_gives_same_genotype() -> None:
    a = random_genotype(np.random.default_rng(11), GenotypeSettings())
    b = random_genotype(np.random.default_rng(11), GenotypeSettings())
    c = random_genotype(np.random.default_rng(12), GenotypeSettings())
    assert a == b and hash(a) == hash(b)
    assert a != c


@settings(max_examples=40, deadline=None)
@given(seed=SEEDS, steps=st.integers(0, 60), cap=st.integers(13, 30))
def test_variation_keeps_rules_valid_and_capped(seed: int, steps: int, cap: int) -> None:
    config = GenotypeSettings(max_rule_length=cap)
    genotype = evolved(seed, steps, config)
    assert all(len(rule) <= cap for rule in genotype.rules.values())
    assert genotype.rules[CORE][0] == Symbol(CORE)
    assert all(
        s.name != CORE for name, rule in genotype.rules.items() for s in rule[name == CORE :]
    )


@settings(max_examples=40, deadline=None)
@given(seed=SEEDS, steps=st.integers(0, 40))
def test_json_round_trip_is_exact(seed: int, steps: int) -> None:
    genotype = evolved(seed, steps, GenotypeSettings())
    text = to_json(genotype)
    back = from_json(text)
    assert back == genotype
    assert to_json(back) == text
    # Parameters come back bit for bit, not merely close.
    for name in MODULE_SYMBOLS:
        for a, b in zip(genotype.rules[name], back.rules[name], strict=True):
            assert [p.hex() for p in a.params] == [p.hex() for p in b.params]


@settings(max_examples=30, deadline=None)
@given(seed=SEEDS)
def test_mutation_changes_one_symbol_in_one_rule(seed: int) -> None:
    rng = np.random.default_rng(seed)
    config = GenotypeSettings()
    parent = random_genotype(rng, config)
    child = mutate(parent, rng, config)
    changed = [name for name in parent.names if parent.rules[name] != child.rules[name]]
    assert len(changed) <= 1
    for name in changed:
        assert abs(len(parent.rules[name]) - len(child.rules[name])) <= 1


def test_mutation_does_all_three_kinds() -> None:
    rng = np.random.default_rng(0)
    config = GenotypeSettings()
    parent = random_genotype(rng, config)
    seen = set()
    for _ in range(200):
        child = mutate(parent, rng, config)
        delta = sum(len(r) for r in child.rules.values()) - sum(
            len(r) for r in parent.rules.values()
        )
        seen.add({-1: "delete", 0: "swap", 1: "add"}[delta])
    assert seen == {"delete", "swap", "add"}


def test_swap_exchanges_two_symbols_of_a_rule() -> None:
    # The original's swap draws two symbols and exchanges their (first) positions; revolt
    # 0.1 replaced one with a fresh random symbol instead.
    parent = from_text({"B": "addf B movel AJ1(2,3,4) moveb"})
    rng = np.random.default_rng(0)
    exchanged = replaced = 0
    for _ in range(400):
        child = mutate(parent, rng, GenotypeSettings())
        for before, after in zip(parent.rules.values(), child.rules.values(), strict=True):
            if before == after or len(before) != len(after):
                continue
            assert sorted(map(repr, before)) == sorted(map(repr, after))  # same symbols
            moved = [k for k, (a, b) in enumerate(zip(before, after, strict=True)) if a != b]
            assert len(moved) == 2 and after[moved[0]] == before[moved[1]]
            exchanged += 1
        legacy = mutate(parent, rng, GenotypeSettings(mutation="replace"))
        old, new = parent.rules["B"], legacy.rules["B"]
        if len(old) == len(new) and old != new:
            replaced += sorted(map(repr, old)) != sorted(map(repr, new))
    assert exchanged > 10 and replaced > 5


def test_the_original_mutation_never_moves_or_removes_the_core() -> None:
    rng = np.random.default_rng(6)
    config = GenotypeSettings()
    genotype = from_text({"C": "C addf B addl AJ1(2,2,2) moveb"})
    for _ in range(500):
        genotype = mutate(genotype, rng, config)
        rule = genotype.rules[CORE]
        assert rule[0] == Symbol(CORE) and all(s.name != CORE for s in rule[1:])


def test_the_original_add_never_appends_after_the_last_symbol() -> None:
    rng = np.random.default_rng(8)
    parent = from_text({"B": "moveb"})
    for _ in range(200):
        child = mutate(parent, rng, GenotypeSettings())
        rule = child.rules["B"]
        if len(rule) == 2:
            assert rule[-1] == Symbol("moveb")


def test_mutation_never_removes_the_core() -> None:
    rng = np.random.default_rng(5)
    config = GenotypeSettings()
    genotype = from_text({"C": "C"})
    for _ in range(300):
        genotype = mutate(genotype, rng, config)
        assert genotype.rules[CORE][0] == Symbol(CORE)


def test_add_at_the_cap_leaves_the_rule_alone() -> None:
    config = GenotypeSettings(max_rule_length=13, max_groups=3)
    full = from_text(
        {
            name: ("C " if name == CORE else "") + "movef " * (13 - (name == CORE))
            for name in MODULE_SYMBOLS
        }
    )
    rng = np.random.default_rng(1)
    for _ in range(100):
        child = mutate(full, rng, config)
        assert all(len(rule) <= 13 for rule in child.rules.values())


def test_crossover_copies_whole_rules_from_either_parent() -> None:
    rng = np.random.default_rng(2)
    config = GenotypeSettings()
    a, b = random_genotype(rng, config), random_genotype(rng, config)
    sources = set()
    for _ in range(30):
        child = crossover(a, b, rng)
        for name in MODULE_SYMBOLS:
            assert child.rules[name] in (a.rules[name], b.rules[name])
            sources.add("a" if child.rules[name] == a.rules[name] else "b")
    assert sources == {"a", "b"}


def test_variation_adapter_uses_its_settings() -> None:
    variation = LSystemVariation(GenotypeSettings(max_rule_length=13))
    rng = np.random.default_rng(4)
    genotype = variation.random(rng)
    for _ in range(200):
        genotype = variation.mutate(variation.crossover(genotype, variation.random(rng), rng), rng)
    assert max(len(rule) for rule in genotype.rules.values()) <= 13


def test_genotypes_pickle_and_copy() -> None:
    genotype = random_genotype(np.random.default_rng(21), GenotypeSettings())
    assert pickle.loads(pickle.dumps(genotype)) == genotype
    assert copy.deepcopy(genotype) == genotype


def test_rewriting_replaces_modules_and_keeps_commands() -> None:
    genotype = from_text({"C": "C addf B", "B": "movef addl B"})
    names = [s.name for s in rewrite(genotype, 1)]
    assert names == ["C", "addf", "B"]
    names = [s.name for s in rewrite(genotype, 2)]
    assert names == ["C", "addf", "B", "addf", "movef", "addl", "B"]
    assert [s.name for s in rewrite(genotype, 0)] == ["C"]


def test_text_form_reads_parameters() -> None:
    genotype = from_text({"C": "C addf AJ1(2, 3.5, 4) brainampperturb(-0.25)"})
    assert genotype.rules["C"][2] == Symbol("AJ1", (2.0, 3.5, 4.0))
    assert genotype.rules["C"][3] == Symbol("brainampperturb", (-0.25,))


def core_rule(core: str) -> str:
    """Genotype JSON with the given C rule and empty other rules."""
    return f'{{"format": 1, "rules": {{"C": {core}, "B": [], "AJ1": [], "AJ2": []}}}}'


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("not json", "not valid JSON"),
        ('{"format": 9, "rules": {}}', "format 1"),
        ('{"format": 1, "rules": {"C": [["C"]]}}', "needs exactly the rules"),
        (core_rule('[["B"]]'), "must start with C"),
        (core_rule('[["C"], ["addf"], ["C"]]'), "only open"),
        (core_rule('[["C"], ["jump"]]'), "unknown symbol"),
        (core_rule('[["C"], ["AJ1", 1]]'), "takes 3"),
        (core_rule('[["C"], ["AJ1", 1, "x", 2]]'), "non-numeric"),
        (core_rule('[["C"], ["AJ1", 1, NaN, 2]]'), "non-finite"),
        (core_rule('[["C"], [3]]'), "malformed symbol"),
        (core_rule('"C"'), "must be a list"),
        (core_rule('[["C"], ["AJ1", 1, 2, ' + "9" * 400 + "]]"), "out of range"),
        ('{"format": true, "rules": {}}', "format 1"),
        ("[1]", "format 1"),
    ],
)
def test_bad_json_is_a_usage_error(text: str, message: str) -> None:
    with pytest.raises(UsageError, match=message):
        from_json(text)


@pytest.mark.parametrize("rule", ["C AJ1(1,,2,3)", "C AJ1(1, 2, 3,)", "C B(x)", "C addf ?"])
def test_bad_rule_text_is_a_usage_error(rule: str) -> None:
    with pytest.raises(UsageError, match="genotype: "):
        from_text({"C": rule})


def test_rule_text_without_parameters() -> None:
    assert from_text({"C": "C() addf()"}).rules["C"] == (Symbol("C"), Symbol("addf"))


def test_json_is_plain_and_stable() -> None:
    genotype = from_text({"C": "C addf AJ2(1.5, 2, 0.1)"})
    data = json.loads(to_json(genotype))
    assert data["rules"]["C"] == [["C"], ["addf"], ["AJ2", 1.5, 2.0, 0.1]]
    assert to_json(genotype) == to_json(from_text({"C": "C addf AJ2(1.5, 2, 0.1)"}))


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"iterations": 0}, "iterations"),
        ({"iterations": True}, "iterations"),
        ({"max_rule_length": 5}, "max_rule_length"),
        ({"min_groups": 0}, "min_groups"),
        ({"min_groups": 3, "max_groups": 2}, "max_groups"),
        ({"max_rule_length": 2**25}, "max_rule_length"),
        ({"iterations": 5}, "iterations"),  # 64 ** 5 symbols would take minutes to develop
    ],
)
def test_settings_out_of_range_name_the_field(kwargs: dict[str, int], field: str) -> None:
    with pytest.raises(ConfigError) as error:
        GenotypeSettings(**kwargs)
    assert error.value.key == field


def test_iterations_are_bounded_by_the_rule_length() -> None:
    assert GenotypeSettings(iterations=4).iterations == 4  # 64 ** 4 = 2 ** 24 symbols
    assert GenotypeSettings(iterations=6, max_rule_length=16).iterations == 6
    with pytest.raises(ConfigError, match=r"with max_rule_length 64 at most 4 \(got 5\)"):
        GenotypeSettings(iterations=5)
