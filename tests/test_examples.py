"""The shipped example arms load and behave as published; the README's Python runs as written.

The Puma 560 file carries the Robotics Toolbox's ``mdl_puma560`` parameters. Its gravity
loads at the toolbox's nominal pose ``qn`` and its tool pose at ``qz`` are the values printed
by the toolbox (``p560.gravload(qn)``, ``p560.fkine(qz)``, as in its documentation and in Corke,
*Robotics, Vision and Control*), to the four decimals printed there. Gravity loads do not
depend on the two inertia tensors the file had to adjust (see its comments).
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mixopt
from mixopt.spec import ArmSpec

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.toml"))
README = ROOT / "README.md"

QN = np.array([0.0, np.pi / 4, np.pi, 0.0, np.pi / 4, 0.0])
#: p560.gravload(qn) as the toolbox prints it, N m
GRAVLOAD_QN = np.array([0.0, 31.6399, 6.0351, 0.0, 0.0283, 0.0])
#: p560.fkine(qz): the tool position at zero joint angles, m (the rotation is the identity)
FKINE_QZ_POSITION = np.array([0.4521, -0.1500, 0.4318])


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_every_example_arm_loads(path):
    arm = mixopt.load_arm(path)
    assert isinstance(arm, ArmSpec) and len(arm.links) >= 2


def test_the_examples_are_the_documented_arm_and_a_six_joint_arm():
    names = {p.name for p in EXAMPLES}
    assert {"two_link.toml", "puma560.toml"} <= names
    assert len(mixopt.load_arm(ROOT / "examples" / "puma560.toml").links) == 6


def test_the_documented_arm_comments_every_field():
    text = (ROOT / "examples" / "two_link.toml").read_text()
    keys = {m.group(1) for m in re.finditer(r"^\s*([a-z0-9_]+)\s*=", text, re.M)}
    assert {"kind", "name", "gravity_m_per_s2", "tool_offset_m", "a_m", "alpha_deg", "d_m", "theta_offset_deg",
            "q_min_deg", "q_max_deg", "mass_kg", "com_m", "inertia_kg_m2"} <= keys
    first = {}
    for line in text.splitlines():  # the first occurrence of each field must carry or follow a comment
        m = re.match(r"^\s*([a-z0-9_]+)\s*=", line)
        if m and m.group(1) not in first:
            first[m.group(1)] = line
    lines = text.splitlines()
    uncommented = [k for k, line in first.items()
                   if "#" not in line and not lines[lines.index(line) - 1].lstrip().startswith("#")]
    assert uncommented == []


def test_the_puma_reproduces_the_toolbox_gravity_loads_and_tool_pose():
    dyn = mixopt.load_arm(ROOT / "examples" / "puma560.toml").dynamics(compiled=False)
    np.testing.assert_allclose(np.ravel(dyn.G(QN)), GRAVLOAD_QN, atol=5e-5)
    T = np.asarray(dyn.forward_kinematics(np.zeros(6)))
    np.testing.assert_allclose(T[:3, 3], FKINE_QZ_POSITION, atol=5e-5)
    np.testing.assert_allclose(T[:3, :3], np.eye(3), atol=1e-12)


def python_blocks(markdown: str) -> list[str]:
    """The ```python fenced blocks of a Markdown text, in order."""
    return re.findall(r"^```python\n(.*?)^```", markdown, re.S | re.M)


def test_python_blocks_finds_each_block_and_nothing_else():
    text = "x\n```python\na = 1\n```\n```bash\nls\n```\n```python\nb = 2\nc = 3\n```\n"
    assert python_blocks(text) == ["a = 1\n", "b = 2\nc = 3\n"]


@pytest.mark.parametrize("index", range(len(python_blocks(README.read_text()))))
def test_the_readme_python_blocks_run_as_written(index, tmp_path):
    # from a scratch folder holding the examples, as a reader's checkout would: the snippet's files
    # (arm.urdf) land there, not in the repository
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    block = python_blocks(README.read_text())[index]
    res = subprocess.run([sys.executable, "-c", block], cwd=tmp_path, check=False, capture_output=True, text=True,
                         timeout=900)
    assert res.returncode == 0, f"README python block {index} failed:\n{block}\n{res.stderr[-3000:]}"


def test_a_failing_block_fails_the_check(tmp_path):
    res = subprocess.run([sys.executable, "-c", "import mixopt\nmixopt.load_arm('examples/none.toml')"], cwd=tmp_path,
                         check=False, capture_output=True, text=True, timeout=120)
    assert res.returncode != 0 and "none.toml" in res.stderr
