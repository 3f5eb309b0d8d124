"""The problem file: the default problem reproduces the code it replaced, and a user's file
changes objectives, constraint set, design space and model constants without code.

``tests/data/default_problem_reference.json`` holds the outputs of the code *before* problem
files existed (commit 5bbc516, ``MixingArmProblem()`` built from module constants), as exact
hex floats, for the baseline and five random designs (seed 1501): written by running that
commit's code, so the comparison is old code path against new, bit for bit. The outputs were
rewritten once, when the fast build added ``-fno-semantic-interposition`` (issue 16): by that
commit's code again, with the flag patched into its ``compiled.py`` and its normalisation
sample rewritten with it by its own ``benchmarks.sampling --write-normalisation``
(``compiler_flags`` in the file), so that both sides run the same machine code's arithmetic;
and again in the same way when the native build's batch loops became lane-vectorised
(``mixopt/model/lanes.py`` and its use in ``compile_functions`` patched in as well).

The file was written on one machine (AVX-512, 8 lanes). Inputs read from files (bounds, the
normalisation sample) compare bit for bit; values computed here compare to
:data:`CROSS_MACHINE_RTOL`, because LAPACK's kernels (the AHP eigenvector) and the lane
width of the batch loops differ between CPUs and move the last bits (1.1e-16 measured for the
weights on an AVX2 machine).
"""

from __future__ import annotations

import json
import os
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import mixopt
from mixopt.commands.sampling import main as sampling_main
from mixopt.fitness.fitness import Normalisation
from mixopt.problem import MixingArmProblem, load_problem
from mixopt.problem.normalisation import cache_path, problem_fingerprint
from mixopt.problem.problem import constraint_family, default_fingerprint
from mixopt.spec import SpecError
from mixopt.spec.problem import CONSTRAINT_FAMILIES, default_problem_path, load_problem_spec

REFERENCE = json.loads((Path(__file__).parent / "data" / "default_problem_reference.json").read_text())
DEFAULT_TEXT = default_problem_path().read_text()
ARM_PATH = default_problem_path().parent / "reference_arm.toml"


#: relative (and, for values near zero such as active constraints, absolute) tolerance of a
#: computed value against the stored one: last-bit differences between CPUs are about 1e-16,
#: and a change of the model or of the code path moves values by far more than 1e-12
CROSS_MACHINE_RTOL = 1e-12


def _floats(key: str) -> np.ndarray:
    return np.array([float.fromhex(v) for v in REFERENCE[key]])


def _computed_close(actual, key: str) -> None:
    np.testing.assert_allclose(np.asarray(actual, float), _floats(key), rtol=CROSS_MACHINE_RTOL,
                               atol=CROSS_MACHINE_RTOL, err_msg=key)


def _user_file(tmp_path, text: str, name: str = "problem.toml") -> Path:
    """The default problem's text as a user's file elsewhere (arm by absolute path)."""
    text = text.replace('arm = "reference_arm.toml"', f'arm = "{ARM_PATH.as_posix()}"')
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.fixture
def user_cache(tmp_path, monkeypatch):
    d = tmp_path / "cache"
    monkeypatch.setenv("MIXOPT_CACHE_DIR", str(d))
    return d


@pytest.mark.parametrize("how", ["default", "file"])
def test_default_problem_file_reproduces_the_old_code_exactly(how):
    p = MixingArmProblem() if how == "default" else load_problem(default_problem_path())
    assert p.var_names == tuple(REFERENCE["var_names"])
    np.testing.assert_array_equal(p.xl, _floats("xl"))
    np.testing.assert_array_equal(p.xu, _floats("xu"))
    _computed_close(p.weights, "weights")  # the AHP eigenvector (LAPACK)
    np.testing.assert_array_equal(p.normalisation.minimum, _floats("norm_min"))  # read from the shipped sample
    np.testing.assert_array_equal(p.normalisation.maximum, _floats("norm_max"))
    X = _floats("X").reshape(-1, REFERENCE["n_var"])
    np.testing.assert_array_equal(X[0], p.baseline_x)
    ev = p.evaluate(X)
    assert ev.metric_names == tuple(REFERENCE["metric_names"])
    assert ev.constraint_names == tuple(REFERENCE["constraint_names"])
    for key, value in (("metrics", ev.metrics), ("constraints", ev.constraints), ("objectives", ev.objectives),
                       ("fitness_raw", ev.fitness_raw), ("fitness", ev.fitness)):
        _computed_close(np.ravel(value), key)
    assert ev.feasible[0] and not ev.feasible[1:].all()  # the designs test both sides of the penalty


def test_the_cross_machine_tolerance_takes_last_bits_and_catches_a_change():
    metrics = _floats("metrics")
    _computed_close(metrics * (1 + 4e-16), "metrics")  # a few last bits, as between CPUs
    with pytest.raises(AssertionError, match="metrics"):
        _computed_close(metrics * (1 + 1e-10), "metrics")  # far less than any change of the model
    one = metrics.copy()
    one[7] = np.nextafter(one[7], np.inf) * (1 + 1e-9)
    with pytest.raises(AssertionError):
        _computed_close(one, "metrics")


def test_the_default_problem_gets_the_shipped_sample_and_no_other_does(tmp_path, user_cache):
    p = MixingArmProblem()
    assert p.fingerprint() == default_fingerprint()
    assert p.normalisation.provenance["problem"] == p.fingerprint()
    # another arm (a heavier head) is another problem: another fingerprint, its own sample
    heavier = replace(p.base, head_mass_kg=p.base.head_mass_kg + 20)
    q = MixingArmProblem(base=heavier, spec=load_problem_spec(_small_sample_file(tmp_path)))
    assert q.fingerprint() != p.fingerprint()
    assert not np.array_equal(q.normalisation.minimum, p.normalisation.minimum)
    assert cache_path(q.fingerprint()).is_file()
    assert str(cache_path(q.fingerprint())).startswith(str(user_cache))


def _small_sample_file(tmp_path, text: str = DEFAULT_TEXT) -> Path:
    return _user_file(tmp_path, text.replace("samples = 2000", "samples = 48"), "small.toml")


FIFTH = """
[[objective]]
metric = "f1_hz"
sense = "max"
criterion = "first natural frequency"
"""


def _five_objectives(text: str = DEFAULT_TEXT) -> str:
    text = text.replace("\n[ahp]", FIFTH + "\n[ahp]")
    return text.replace("""upper_triangle = [
    [1.5, 1.0, 1.5],  # mass over stiffness, strength, efficiency
    [1.5, 1.0],       # stiffness over strength, efficiency
    [1.5],            # strength over efficiency
]""", "upper_triangle = [[1.5, 1.0, 1.5, 2.0], [1.5, 1.0, 1.5], [1.5, 1.0], [1.0]]")


def test_an_objective_is_added_by_the_problem_file_alone(tmp_path, user_cache):
    path = _small_sample_file(tmp_path, _five_objectives())
    p = load_problem(path)
    assert p.objective_names[-1] == "f1_hz" and p.objective_senses[-1] == 1 and p.n_obj == 5
    assert p.weights.shape == (5,) and p.weights.sum() == pytest.approx(1.0) and np.all(p.weights > 0)
    assert p.settings.ahp.consistency_ratio < 0.10
    # the normalisation is made on demand, cached under the problem's key, and used next time
    key = cache_path(p.fingerprint())
    assert not key.exists()
    norm = p.normalisation
    assert key.is_file() and norm.objectives == p.objective_names
    stamp = os.stat(key).st_mtime_ns
    again = load_problem(path)
    np.testing.assert_array_equal(again.normalisation.maximum, norm.maximum)
    assert os.stat(key).st_mtime_ns == stamp  # read, not recomputed
    ev = p.evaluate(p.baseline_x[None])
    assert ev.objectives.shape == (1, 5)
    np.testing.assert_array_equal(ev.objectives[0, -1], ev.metric("f1_hz")[0])
    assert np.isfinite(ev.fitness).all()
    # the gradient model follows the file too
    x, F, g = p.casadi_model([0, 0, 0], condition=p.evaluator.default_condition())
    assert x.numel() == p.space.n_continuous


def test_a_stored_sample_of_another_problem_is_refused(tmp_path, user_cache):
    path = _small_sample_file(tmp_path, _five_objectives())
    p = load_problem(path)
    key = cache_path(p.fingerprint())
    p.normalisation  # noqa: B018 (computes and caches it)
    data = json.loads(key.read_text())
    data["provenance"]["problem"] = "0123456789abcdef"
    key.write_text(json.dumps(data))
    with pytest.raises(SpecError, match="was made for problem '0123456789abcdef', not for this problem"):
        load_problem(path).normalisation  # noqa: B018
    # a normalisation of other objectives is refused at construction
    four = MixingArmProblem().normalisation
    with pytest.raises(SpecError, match=r"normalisation is of objectives .*mass_kg.* the problem's are .*f1_hz"):
        load_problem(path, normalisation=four)


def test_constraint_set_and_limits_come_from_the_file(tmp_path, user_cache):
    shipped = '''use = ["torque_limit", "overload", "joint_speed", "safety_factor", "deflection", "natural_frequency",
       "material_cost", "reach", "tip_height"]'''
    text = DEFAULT_TEXT.replace(shipped, 'use = ["safety_factor", "deflection", "reach"]')
    text = text.replace("\n[[objective]]", "\n[constraints]\nmax_deflection_mm = 0.5\n\n[[objective]]", 1)
    p = load_problem(_small_sample_file(tmp_path, text))
    assert p.constraint_names == ("safety_factor", "deflection", "reach")
    assert p.evaluator.config.max_deflection_mm == 0.5
    ref = MixingArmProblem()
    x = ref.baseline_x[None]
    ev, ev0 = p.evaluate(x), ref.evaluate(x)
    np.testing.assert_array_equal(ev.metrics, ev0.metrics)  # the limits move no metric
    j = ref.constraint_names.index("deflection")
    assert ev.constraints[0, 1] > ev0.constraints[0, j]  # a tighter limit, a larger g
    assert ev.constraints[0, 1] > 0 and not ev.feasible[0]
    # the gradient model keeps the same constraint set
    x_, F, g = p.casadi_model([0, 0, 0], condition=p.evaluator.default_condition())
    assert g.numel() == 3


def test_design_space_bounds_and_material_choices_come_from_the_file(tmp_path, user_cache):
    text = DEFAULT_TEXT.replace('joint_range_deg = [25.0, 170.0]', '''joint_range_deg = [60.0, 120.0]
materials = ["Q345", "40Cr"]
[[design.segment]]
length_mm = [1200.0, 1400.0]
[[design.segment]]
[[design.segment]]
materials = ["Al6061", "Q345"]''')
    p = load_problem(_small_sample_file(tmp_path, text))
    assert p.xl[:3].tolist() == [1200.0, 110.0, 4.0] and p.xu[0] == 1400.0
    assert p.xl[9:10].tolist() == [60.0] and p.xu[9] == 120.0
    assert p.choices[-3:] == (("Q345", "40Cr"), ("Q345", "40Cr"), ("Q345", "Al6061"))
    assert p.xu[-3:].tolist() == [1.0, 1.0, 1.0]
    x = p.baseline_x.copy()
    x[-1] = 1  # Al6061 on the last segment
    arm = p.decode(x)
    assert [t.material.key for t in arm.segments] == ["Q345", "Q345", "Al6061"]
    np.testing.assert_array_equal(p.encode(arm), x)
    ref = MixingArmProblem()
    # the same physical design evaluates alike in both spaces
    y = ref.encode(arm)
    np.testing.assert_array_equal(p.evaluate(x[None]).metrics, ref.evaluate(y[None]).metrics)
    np.testing.assert_array_equal(p.material_parameters([0, 0, 1]), ref.material_parameters([0, 0, 2]))
    X = p.space.latin_hypercube(40, 3)
    assert np.all(X >= p.xl) and np.all(X <= p.xu)


@pytest.mark.parametrize("old, new, match", [
    ('metric = "mass_kg"', 'metric = "mass"', r"problem\.toml: objective metrics \['mass'\] are not metrics"),
    ('sense = "min"', 'sense = "minimise"', r"problem\.toml: objective\[0\]\.sense must be 'min' or 'max'"),
    ('[1.5],            # strength', '[1.5, 2.0],       # strength',
     r"problem\.toml: ahp\.upper_triangle must have rows of lengths \[3, 2, 1\]"),
    ('length_mm = [820.0, 1460.0]', 'length_mm = [1460.0, 820.0]',
     r"problem\.toml: design\.length_mm must be \[low, high\] .*did you swap"),
    ('"reach", "tip_height"]', '"reach", "tip_height", "stress"]', r"problem\.toml: constraint_set\.use must be"),
    ('joint_range_deg = [25.0, 170.0]', 'joint_range_deg = [25.0, 170.0]\nmaterials = ["Q345", "S690"]',
     r"problem\.toml: design\.materials names unknown materials \['S690'\]"),
    ('[normalisation]', '[constraints]\nmax_deflection = 2.0\n\n[normalisation]',
     r"problem\.toml: \[constraints\] has no key 'max_deflection'"),
    ('[normalisation]', '[constraints]\nmax_deflection_mm = -2.0\n\n[normalisation]',
     r"problem\.toml: model\.max_deflection_mm must be > 0, got -2\.0"),
    ('kind = "problem"', 'kind = "problem"\nobjectives = 3', r"problem\.toml has unknown fields \['objectives'\]"),
    ('[1.5, 1.0, 1.5],  # mass', '[9.0, 0.2, 9.0],  # mass', r"problem\.toml: pairwise matrix is inconsistent"),
])
def test_bad_problem_file_names_file_field_and_value(tmp_path, old, new, match):
    assert old in DEFAULT_TEXT
    with pytest.raises(SpecError, match=match):
        load_problem(_user_file(tmp_path, DEFAULT_TEXT.replace(old, new)))


def test_public_api_and_documented_families():
    assert mixopt.load_problem is load_problem
    p = MixingArmProblem()
    assert {constraint_family(k) for k in p.constraint_names} == set(CONSTRAINT_FAMILIES)
    assert problem_fingerprint(p) == p.fingerprint()


def test_normalisation_refuses_columns_that_do_not_match():
    with pytest.raises(SpecError, match="needs as many min/max entries"):
        Normalisation(np.zeros(3), np.ones(3), np.zeros(3), np.ones(3), {})


def test_joint_friction_enters_the_energy_and_nothing_else():
    """Drive friction from the arm file: the drive supplies ``b qd`` on top of the link torque,
    so the energy rises by about the friction work ``b * integral(qd^2 dt)`` over the stroke
    (through the gear efficiency, and never regenerated), and no other metric moves."""
    p0 = MixingArmProblem()
    b = 200.0  # N m s/rad on the slew
    joints = (replace(p0.base.joints[0], viscous_friction_nm_s_per_rad=b), *p0.base.joints[1:])
    p1 = MixingArmProblem(base=replace(p0.base, joints=joints), normalisation=p0.normalisation)
    assert p1.base.to_arm().links[0].drive.viscous_friction_nm_s_per_rad == b
    x = p0.baseline_x[None]
    cond = p0.evaluator.default_condition()
    e0, e1 = p0.evaluate(x, cond), p1.evaluate(x, cond)
    cfg = p0.evaluator.config
    R, w = p0.base.working_range_rad, 2 * np.pi / cfg.period_s
    work = b * (R / 2) ** 2 * w**2 * cfg.period_s / 2  # integral of b qd_0^2 over the stroke, J
    d_energy = e1.metric("energy_j")[0] - e0.metric("energy_j")[0]
    assert 0.5 * cfg.gear_efficiency * work < d_energy < 2 * work / cfg.gear_efficiency, (d_energy, work)
    moved = {"energy_j", "efficiency_pct"}
    same = [i for i, k in enumerate(e0.metric_names) if k not in moved]
    np.testing.assert_array_equal(e1.metrics[:, same], e0.metrics[:, same])


def test_sampling_command_names_a_bad_problem_file(tmp_path, capsys):
    bad = _user_file(tmp_path, DEFAULT_TEXT.replace('sense = "min"', 'sense = "least"'))
    assert sampling_main(["--problem", str(bad)]) == 2
    assert "problem.toml: objective[0].sense must be 'min' or 'max'" in capsys.readouterr().err
