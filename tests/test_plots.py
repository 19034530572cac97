"""Tests of emtraj.io.plots: the solution figure (paper's Figs. 5–8) and the binding figure."""

from __future__ import annotations

import struct
import xml.etree.ElementTree as ET

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from emtraj.errors import SolutionFileError  # noqa: E402
from emtraj.io.plots import (  # noqa: E402
    POSITION_RATIO_NOTE,
    RASTER_DPI,
    joint_bands,
    plot_binding,
    plot_solution,
)

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
ROWS = ("position q [rad]", "velocity q̇ [rad/s]", "current I [A]", "voltage U [V]")
ROW_CONSTRAINTS = ("position", "motor_speed", "current", "voltage")


@pytest.fixture(scope="module")
def solution(scara_task3_plan):
    """Task 3 of the paper (Table 2) at μ = 1, quintic spline with 5 segments (Fig. 8)."""
    return scara_task3_plan


@pytest.fixture(scope="module")
def solution_figure(solution):
    return plot_solution(solution)


@pytest.fixture(scope="module")
def binding_figure(solution):
    return plot_binding(solution)


def png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == PNG_MAGIC
    return struct.unpack(">II", data[16:24])


def test_solution_figure_layout(solution, solution_figure):
    fig = solution_figure
    n = solution.robot.dof
    assert len(fig.axes) == 4 * n
    axes = np.array(fig.axes).reshape(4, n)
    for j, joint in enumerate(solution.robot.joint_names):
        assert axes[0, j].get_title().startswith(joint)
        for row, label in enumerate(ROWS):
            assert axes[row, j].get_ylabel() == label
        assert axes[-1, j].get_xlabel() == "time t [s]"
        assert axes[-1, j].get_xlim() == pytest.approx((0.0, solution.duration))
    title = fig.get_suptitle()
    assert f"T = {solution.duration:.4g} s" in title
    assert "μ = 1" in title and "quintic spline, 5 segments" in title
    assert f"J = {solution.cost:.4g} s" in title


def test_solution_figure_shows_limits_and_worst_ratios(solution, solution_figure):
    n = solution.robot.dof
    axes = np.array(solution_figure.axes).reshape(4, n)
    motors = solution.motors
    limits = (None, motors.max_motor_speed / motors.gear_ratio, motors.current_limit,
              motors.voltage_limit)
    for j, joint in enumerate(solution.robot.joint_names):
        for row, constraint in enumerate(ROW_CONSTRAINTS):
            ax = axes[row, j]
            horizontal = {
                round(float(line.get_ydata()[0]), 9) for line in ax.get_lines()
                if len(line.get_ydata()) == 2 and line.get_ydata()[0] == line.get_ydata()[1]
                and line.get_linestyle() == "--"
            }
            bound = limits[row][j] if limits[row] is not None else solution.robot.upper[j]
            assert round(float(bound), 9) in horizontal, (joint, constraint)
            low, high = ax.get_ylim()
            assert low <= -bound and bound <= high or row == 0
            check = next(c for c in solution.audit.checks
                         if c.constraint == constraint and c.joint == joint)
            texts = [t.get_text() for t in ax.texts]
            suffix = " from mid" if constraint == "position" else ""  # |q − q_mid| / half range
            assert f"{100 * check.ratio:.0f} %{suffix}" in texts, (joint, constraint, texts)


def test_png_and_svg_files(solution, tmp_path):
    png = tmp_path / "fig.png"
    fig = plot_solution(solution, png)
    data = png.read_bytes()
    width, height = png_size(data)
    assert (width, height) == (round(fig.get_figwidth() * RASTER_DPI),
                               round(fig.get_figheight() * RASTER_DPI))
    svg = tmp_path / "fig.svg"
    solution.plot(svg)
    root = ET.parse(svg).getroot()
    assert root.tag.endswith("svg")
    binding = tmp_path / "binding.png"
    solution.plot(binding, kind="binding")
    assert png_size(binding.read_bytes())[0] > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["binding.png", "fig.png", "fig.svg"]


def test_binding_figure_layout(solution, binding_figure):
    fig = binding_figure
    families = ["position", "motor_speed", "current", "voltage", "current_rate"]
    assert len(fig.axes) == len(families) + 1
    *panels, bars = fig.axes
    for ax, family in zip(panels, families, strict=True):
        assert ax.get_ylim() == pytest.approx((0.0, 1.05))
        assert ax.get_title(loc="left").startswith(family.replace("_", " "))
        ones = [line for line in ax.get_lines()
                if len(line.get_ydata()) == 2 and list(line.get_ydata()) == [1.0, 1.0]]
        assert ones, family
        curves = [line for line in ax.get_lines() if len(line.get_xdata()) > 100]
        assert len(curves) == solution.robot.dof
        worst = max(np.max(line.get_ydata()) for line in curves)
        assert worst == pytest.approx(solution.audit.worst(family).ratio, rel=2e-3)
    labels = [t.get_text() for t in bars.get_yticklabels()]
    assert any(label.startswith("RMS current (14f)") for label in labels)
    texts = [t.get_text() for t in bars.texts]
    for check in solution.audit.checks:
        assert f"{100 * check.ratio:.0f} %" in texts
    assert "μ = 1" in fig.get_suptitle()


def test_plot_without_path_writes_nothing_and_bad_paths(solution, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    fig = solution.plot()
    assert fig.axes and list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError, match="kind"):
        solution.plot(kind="3d")
    with pytest.raises(SolutionFileError, match="does not exist"):
        solution.plot(tmp_path / "missing" / "fig.png")
    with pytest.raises(SolutionFileError, match=r"\.png"):
        solution.plot(tmp_path / "fig.unknown")
    assert list(tmp_path.iterdir()) == []


def test_many_joints_wrap_into_bands_of_three(solution_figure):
    assert [joint_bands(n) for n in (1, 2, 3, 4, 6, 7, 9)] == [
        (1, 1), (1, 2), (1, 3), (2, 2), (2, 3), (3, 3), (3, 3)]
    # The figure says how the position ratio is measured (from mid-range, eq. 14a).
    assert POSITION_RATIO_NOTE in solution_figure._suptitle.get_text()
    assert "|q − q_mid| / half range" in POSITION_RATIO_NOTE
