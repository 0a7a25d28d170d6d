"""Domain names, parsed once: built-in ids in their spellings, map files, generated maps and
their families, the command line's ``all``, and what each loads and which id runs it."""

from __future__ import annotations

from pathlib import Path

import pytest

from guide_env.domain import Domain, parse_domain, parse_domains
from guide_env.maps import builtin_map, save_map


@pytest.mark.parametrize(
    ("text", "ident"),
    [
        ("I", "I"),
        ("ii", "II"),
        ("III", "III"),
        ("DomainII", "II"),
        ("domain_iii", "III"),
        ("Domain I", "I"),
        (" domain-II ", "II"),
    ],
)
def test_builtin_spellings(text: str, ident: str) -> None:
    domain = parse_domain(text)
    assert domain == Domain(ident, builtin=ident)
    assert str(domain) == ident and domain.env_name == f"Domain{ident}"
    assert domain.load() is builtin_map(ident)


@pytest.mark.parametrize("text", ["IV", "0", "domain", "I I", "maps/domain_I.json", "iiii"])
def test_other_names_are_map_files(text: str) -> None:
    domain = parse_domain(text)
    assert domain.builtin is None and domain.kind is None
    assert domain.path == Path(text) and domain.name == text and domain.env_name == "Custom"
    with pytest.raises(ValueError, match="neither a built-in domain"):
        domain.load()


def test_a_map_file_loads_as_its_map(tmp_path: Path) -> None:
    copy = tmp_path / "copy.json"
    save_map(builtin_map("II"), copy)
    for given in (str(copy), copy):
        domain = parse_domain(given)
        assert domain.name == str(copy)
        assert domain.load().content_hash() == builtin_map("II").content_hash()


def test_generated_names() -> None:
    one = parse_domain("procedural:open:12")
    assert (one.kind, one.seed, one.is_family, one.env_name) == ("open", 12, False, "Custom")
    family = parse_domain("procedural:rooms")
    assert (family.kind, family.seed, family.is_family) == ("rooms", None, True)
    assert family.env_name == "Procedural"
    assert [d.name for d in family.members(2)] == ["procedural:rooms:0", "procedural:rooms:1"]
    assert [d.seed for d in family.members(1, pool=3)] == [3_000_000]
    with pytest.raises(ValueError, match="not a family name"):
        one.members(2)
    with pytest.raises(ValueError, match="a family of maps, not one map"):
        family.load()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("procedural:castle", "unknown building kind 'castle'"),
        ("procedural:", "unknown building kind ''"),
        ("procedural:rooms:x", "non-negative integer, got 'x'"),
        ("procedural:rooms:-1", "non-negative integer"),
    ],
)
def test_malformed_generated_names(text: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        parse_domain(text)


def test_a_parsed_domain_is_itself() -> None:
    domain = parse_domain("procedural:rooms:3")
    assert parse_domain(domain) is domain


def test_command_line_names() -> None:
    names = [d.name for d in parse_domains(["all", "ii", "procedural:open", "II"], maps=2)]
    assert names == ["I", "II", "III", "procedural:open:0", "procedural:open:1"]
    assert parse_domains(["ALL"], maps=1) == parse_domains(["I", "II", "III"], maps=1)


@pytest.mark.parametrize(
    "fields",
    [{}, {"builtin": "II", "kind": "rooms"}, {"builtin": "II", "seed": 3}, {"seed": 3}],
)
def test_a_domain_is_one_kind_of_map(fields: dict) -> None:
    with pytest.raises(ValueError, match="exactly one of"):
        Domain("x", **fields)
