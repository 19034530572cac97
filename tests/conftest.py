"""Shared fixtures: the paper's SCARA, loaded once per session (a Robot is immutable)."""

from __future__ import annotations

import pathlib

import pytest

from emtraj.robot import load_robot

SCARA_DIR = pathlib.Path(__file__).resolve().parent.parent / "robots" / "scara_irccyn"


@pytest.fixture(scope="session")
def scara():
    """The IRCCyN SCARA of Chettibi & Lemoine (2007), from its robot folder."""
    return load_robot(SCARA_DIR)
