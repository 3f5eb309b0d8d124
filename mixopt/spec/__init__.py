"""Layer 1: immutable, validated descriptions (materials, arms, tubes). Knows nothing of optimisation."""

from .arm import GLOBAL_PARAMS, LINK_PARAMS, ArmSpec, Drive, Inertial, Link, dh_link, n_params, rotation_from_rpy
from .checks import SpecError
from .config import arm_from_dict, load_arm, mixing_arm_from_dict, reference_arm, reference_mixing_arm
from .constants import DEFAULT_GRAVITY_M_PER_S2, STANDARD_GRAVITY_M_PER_S2
from .materials import Catalogue, Material, default_catalogue, load_catalogue
from .mixing_arm import ArmJoint, MixingArmSpec, Tube, TubeSection
from .problem import ProblemSpec, load_problem_spec, shipped_problem_path

__all__ = ["GLOBAL_PARAMS", "LINK_PARAMS", "ArmJoint", "ArmSpec", "Catalogue", "DEFAULT_GRAVITY_M_PER_S2", "Drive",
           "Inertial", "ProblemSpec", "load_problem_spec", "rotation_from_rpy", "shipped_problem_path",
           "Link", "Material",
           "MixingArmSpec", "SpecError", "Tube", "TubeSection", "arm_from_dict", "default_catalogue", "dh_link",
           "load_arm", "load_catalogue", "mixing_arm_from_dict", "n_params", "reference_arm",
           "reference_mixing_arm", "STANDARD_GRAVITY_M_PER_S2"]
