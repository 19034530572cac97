"""Test-only lookup of the URDFs that example-robot-data ships (the production resolver lives in
emtraj.model.robot).  example-robot-data 6.0.0 has no Python loader: its URDFs are data files of the
installed distribution, under ``cmeel.prefix/share/example-robot-data/robots/``."""

from __future__ import annotations

import importlib.metadata
import pathlib


def erd_urdf(filename: str) -> pathlib.Path:
    """Path of the example-robot-data URDF named ``filename`` (e.g. ``"ur5_robot.urdf"``, or with
    leading directories, ``"anymal_c_simple_description/urdf/anymal.urdf"``, where a bare name is
    ambiguous).  Raises FileNotFoundError when no file or more than one file matches."""
    dist = importlib.metadata.distribution("example-robot-data")
    matches = [
        f
        for f in dist.files or []
        if "example-robot-data/robots/" in f.as_posix()
        and ("/" + f.as_posix()).endswith("/" + filename)
    ]
    if len(matches) != 1:
        found = ", ".join(f.as_posix() for f in matches) or "none"
        raise FileNotFoundError(
            f"example-robot-data URDF {filename!r}: {len(matches)} matches ({found})"
        )
    return pathlib.Path(dist.locate_file(matches[0]))
