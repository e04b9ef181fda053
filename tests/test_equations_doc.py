"""Every equation number the code cites is defined in docs/equations.md (users have no other copy of the maths)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "equations.md"
SOURCES = [p for pkg in ("controllers", "quad_env", "training") for p in (ROOT / pkg).rglob("*.py")]

_EQ = re.compile(r"\beqs?\.\s*\(?(\d+[a-z]?)\)?(?:\s*[–-]\s*\(?(\d+[a-z]?)\)?)?")
_RANGE = re.compile(r"\((\d+[a-z]?)\)\s*[–-]\s*\((\d+[a-z]?)\)")
_LETTERED = re.compile(r"\((\d+[a-z])\)")
_SECTION = re.compile(r"docs/equations\.md §(\d+)")


def defined_equations() -> set[str]:
    return set(re.findall(r"^\*\*\((\d+[a-z]?)\)\*\*", DOC.read_text(), flags=re.M))


def cited(text: str) -> set[str]:
    found: set[str] = set()
    for a, b in _EQ.findall(text) + _RANGE.findall(text):
        found.update(x for x in (a, b) if x)
    found.update(_LETTERED.findall(text))
    return found


def test_the_equations_document_numbers_the_papers_39_equations_and_the_projects_additions():
    numbers = defined_equations()
    assert {str(i) for i in range(1, 40)} <= numbers
    assert "24a" in numbers


def test_every_equation_number_cited_in_the_code_is_defined_in_docs_equations():
    defined = defined_equations()
    missing = {}
    for path in SOURCES:
        for number in cited(path.read_text()) - defined:
            missing.setdefault(number, []).append(str(path.relative_to(ROOT)))
    assert not missing, f"cited but not defined in docs/equations.md: {missing}"


def test_every_section_of_docs_equations_cited_in_the_code_exists():
    sections = set(re.findall(r"^## (\d+)\.", DOC.read_text(), flags=re.M))
    for path in [*SOURCES, ROOT / "README.md"]:
        for number in _SECTION.findall(path.read_text()):
            assert number in sections, f"{path.name} cites docs/equations.md §{number}, which does not exist"


def test_the_citation_scanner_finds_what_it_should():
    assert cited("eq. (15); eqs. (30)–(39), (1)-(9), eq. 24a and (24a)") == {"15", "30", "39", "1", "9", "24a"}
    assert "99" in cited("see eq. (99)")
