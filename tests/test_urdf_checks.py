"""The URDF's text checked against what it means (emtraj.model.urdf_checks): masses, inertias, joint
origins, axes, limits, transmissions, names, size; and Pinocchio's build without silent drops."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from emtraj.errors import RobotDescriptionError
from emtraj.model.urdf import build_model, read_urdf_xml, urdf_gear_ratios
from emtraj.model.urdf_checks import MAX_LINKS, check_inertia, check_urdf

INERTIA = 'ixx="0.02" iyy="0.03" izz="0.04" ixy="0" ixz="0" iyz="0"'


def arm(*, inertial_origin='xyz="0 0 0.1" rpy="0 0 0"', mass="2.5", inertia=INERTIA,
        joint_origin='xyz="0 0 0.2" rpy="0 0 0"', axis='xyz="0 0 1"',
        limit='lower="-1" upper="1" velocity="2" effort="30"', extra=""):
    """A two-link arm with one revolute joint, every field replaceable."""
    return f"""<?xml version="1.0"?>
<robot name="arm">
  <link name="base"/>
  <link name="forearm">
    <inertial><origin {inertial_origin}/><mass value="{mass}"/><inertia {inertia}/></inertial>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="base"/><child link="forearm"/>
    <origin {joint_origin}/><axis {axis}/><limit {limit}/>
  </joint>
  {extra}
</robot>
"""


def check(tmp_path, text):
    path = tmp_path / "robot.urdf"
    path.write_text(text)
    check_urdf(read_urdf_xml(path), path)
    return path


def test_a_valid_arm_passes_and_builds_the_mass_it_says(tmp_path):
    path = check(tmp_path, arm())
    model = build_model(path)
    assert model.inertias[1].mass == pytest.approx(2.5)


@pytest.mark.parametrize("field, message", [
    ({"inertial_origin": 'xyz="0 0 0.1" rpy="0 nan 0"'},
     "link 'forearm': <inertial>: <origin> rpy=\"nan\" is not a number"),
    ({"inertial_origin": 'xyz="0 0" rpy="0 0 0"'}, "<origin> xyz=\"0 0\": expected three numbers"),
    ({"mass": "-1"}, "link 'forearm': <inertial><mass value=\"-1\">: expected a mass >= 0 kg"),
    ({"mass": "1e400"}, "<mass> value=\"1e400\" is not a finite number"),
    ({"inertia": INERTIA.replace('iyy="0.03"', 'iyy="-0.03"')}, "are not all >= 0"),
    ({"inertia": INERTIA.replace('izz="0.04"', 'izz="0.09"')}, "break the triangle inequality"),
    ({"inertia": INERTIA.replace('ixy="0"', 'ixy="0.05"')}, "not positive definite"),
    ({"inertia": INERTIA.replace('iyz="0"', "")}, "missing iyz=\"...\""),
    ({"joint_origin": 'xyz="0 0 inf"'}, "joint 'elbow': <origin> xyz=\"inf\" is not a number"),
    ({"axis": 'xyz="0 0 0"'}, "joint 'elbow': <axis xyz> gives no direction"),
    ({"axis": 'xyz="0 0 1_0"'}, "<axis> xyz=\"1_0\" is not a number"),
    ({"limit": 'lower="1" upper="-1" velocity="2" effort="30"'}, "lower=1 > upper=-1"),
    ({"limit": 'lower="-1" upper="1" velocity="-2" effort="30"'},
     "joint 'elbow': <limit> velocity=\"-2\": expected a velocity limit > 0"),
    ({"limit": 'lower="-1" upper="1" velocity="2" effort="-30"'}, "effort limit > 0"),
    ({"limit": 'lower="-1" upper="nan" velocity="2" effort="30"'}, "upper=\"nan\" is not"),
    ({"limit": 'lower="-1" upper="1" effort="30"'}, "<limit>: missing velocity=\"...\""),
])
def test_bad_physics_is_refused_naming_link_or_joint_and_field(tmp_path, field, message):
    with pytest.raises(RobotDescriptionError, match=f"robot.urdf: .*{_escape(message)}"):
        check(tmp_path, arm(**field))


def _escape(text):
    import re

    return re.escape(text)


def test_inertia_rule_against_a_sampled_mass_distribution():
    # A physical body: point masses give a tensor that passes; moving one principal moment past
    # the sum of the other two breaks it.
    rng = np.random.default_rng(7)
    points, masses = rng.normal(size=(50, 3)), rng.uniform(0.1, 1.0, 50)
    tensor = sum(m * (p @ p * np.eye(3) - np.outer(p, p)) for p, m in zip(points, masses,
                                                                             strict=True))
    check_inertia(tensor, "body")
    moments, axes = np.linalg.eigh(tensor)
    broken = axes @ np.diag([moments[0], moments[1], moments[0] + moments[1] + 1e-3]) @ axes.T
    with pytest.raises(RobotDescriptionError, match="triangle inequality"):
        check_inertia(broken, "body")
    check_inertia(np.zeros((3, 3)), "massless")  # a massless link
    check_inertia(np.diag([0.0, 2.0, 2.0]), "rod")  # a thin rod: the inequality's limit


def test_links_welded_to_the_root_may_carry_placeholder_inertias(tmp_path):
    # Many real URDFs give sensor mounts on the fixed base junk inertias; they move with nothing.
    welded = """<link name="mount"><inertial><mass value="0.1"/>
      <inertia ixx="1e-3" iyy="1e-3" izz="1e-2" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <joint name="mount_joint" type="fixed"><parent link="base"/><child link="mount"/></joint>"""
    check(tmp_path, arm(extra=welded))
    moving = welded.replace('parent link="base"', 'parent link="forearm"')
    with pytest.raises(RobotDescriptionError, match="link 'mount'.*triangle inequality"):
        check(tmp_path, arm(extra=moving))


def test_names_are_checked_once_each_in_linear_time(tmp_path):
    links = "".join(f'<link name="l{i}"/><joint name="j{i}" type="fixed"><parent link="base"/>'
                    f'<child link="l{i}"/></joint>' for i in range(MAX_LINKS - 2))
    started = time.perf_counter()
    check(tmp_path, arm(extra=links))
    assert time.perf_counter() - started < 5.0
    with pytest.raises(RobotDescriptionError, match="two <joint>s are named 'j7'"):
        check(tmp_path, arm(extra=links + '<joint name="j7" type="fixed"><parent link="base"/>'
                                          '<child link="forearm"/></joint>'))
    with pytest.raises(RobotDescriptionError, match=f"{MAX_LINKS + 1} links, more than the "
                       f"{MAX_LINKS} emtraj loads"):
        check(tmp_path, arm(extra=links + '<link name="x1"/>'))


def test_a_deep_fixed_chain_builds_instead_of_crashing(tmp_path):
    # 5000 fixed links in a chain overflow the 8 MB main-thread stack inside urdfdom/Pinocchio.
    chain = "".join(
        f'<link name="c{i}"><inertial><mass value="0.001"/><inertia ixx="1e-6" iyy="1e-6" '
        f'izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        f'<joint name="cj{i}" type="fixed"><parent link="{"forearm" if i == 0 else f"c{i-1}"}"/>'
        f'<child link="c{i}"/><origin xyz="0 0 0.001"/></joint>' for i in range(5000))
    model = build_model(check(tmp_path, arm(extra=chain)))
    assert model.inertias[1].mass == pytest.approx(2.5 + 5.0)


def test_urdfdom_dropping_a_mass_is_an_error_quoting_it(tmp_path):
    # Past the text check (called directly), urdfdom drops the link's inertial and says so.
    path = tmp_path / "robot.urdf"
    path.write_text(arm(inertial_origin='xyz="0 0 0.1" rpy="nan 0 0"'))
    assert pin.buildModelFromUrdf(str(path)).inertias[1].mass == 0.0  # what urdfdom does
    with pytest.raises(RobotDescriptionError, match="urdfdom.*says: .*Could not parse inertial "
                       "element for Link \\[forearm\\]"):
        build_model(path)


def test_a_huge_comment_parses_in_one_pass(tmp_path):
    path = tmp_path / "robot.urdf"
    path.write_text(arm(extra="<!--" + "x" * 20_000_000 + "-->"))
    started = time.perf_counter()
    check_urdf(read_urdf_xml(path), path)
    assert time.perf_counter() - started < 5.0


def transmission(name, joint, reduction):
    return (f'<transmission name="{name}"><type>SimpleTransmission</type><joint name="{joint}"/>'
            f'<actuator name="{name}_motor"><mechanicalReduction>{reduction}</mechanicalReduction>'
            "</actuator></transmission>")


def test_transmissions_are_read_strictly(tmp_path):
    path = check(tmp_path, arm(extra=transmission("t1", "elbow", "100")))
    assert urdf_gear_ratios(read_urdf_xml(path), path) == {"elbow": 100.0}
    for reduction in ("nan", "inf", "1e999", "ten", ""):
        path = check(tmp_path, arm(extra=transmission("t1", "elbow", reduction)))
        with pytest.raises(RobotDescriptionError, match="<transmission name='t1'> of joint "
                           "'elbow': <mechanicalReduction>"):
            urdf_gear_ratios(read_urdf_xml(path), path)
    path = check(tmp_path, arm(extra=transmission("t1", "elbow", "50")
                                + transmission("t2", "elbow", "80")))
    with pytest.raises(RobotDescriptionError, match="joint 'elbow' is driven by two "
                       "<transmission>s \\('t1' and 't2'\\)"):
        urdf_gear_ratios(read_urdf_xml(path), Path(path))
