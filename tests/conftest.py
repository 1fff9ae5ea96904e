"""Shared test fixtures: the data paths, the paper's mission and synthesis, and
the command runner.

Import the constants with ``from conftest import DATA, SURVEILLANCE``; the
fixtures need no import.
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import pytest

#: The repository's root and its data folder (absolute: tests do not depend on
#: the working directory).
ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data"
#: The paper's case study (Example II.1, Fig. 1).
SURVEILLANCE = DATA / "surveillance.yaml"
#: The paper's mission, formula (1), and its propositions in the file's order.
PAPER_FORMULA = ("base & X(((!base U rwd1) | ((!base U rwd2) & (!base U rwd3))) & "
                 "((!dmg1 U base) | (!dmg2 U base)))")
PAPER_PROPS = ["rwd1", "rwd2", "rwd3", "dmg1", "dmg2", "base"]


@pytest.fixture(scope="session")
def paper_synthesis():
    """``synthesize`` on the paper's case study (computed once per session;
    do not mutate it)."""
    from quadlab import synthesize

    return synthesize(SURVEILLANCE)


@pytest.fixture(scope="session")
def paper_fsa():
    """The automaton of the paper's mission over its six propositions."""
    from quadlab.spec.automaton import fsa_from_formula

    return fsa_from_formula(PAPER_FORMULA, props=PAPER_PROPS)


class CommandResult(NamedTuple):
    """What one ``quadlab`` command did: its exit status and its two outputs."""

    code: int
    out: str
    err: str


@pytest.fixture
def cli(capsys):
    """Run the ``quadlab`` command in-process: ``cli("graph", path)`` returns
    ``(code, out, err)``; arguments may be paths."""
    from quadlab.cli import main

    def run(*argv) -> CommandResult:
        capsys.readouterr()
        code = main([str(a) for a in argv])
        out, err = capsys.readouterr()
        return CommandResult(code, out, err)

    return run
