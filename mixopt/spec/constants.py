"""Physical constants every layer shares (one definition, so no layer carries its own copy)."""

#: standard gravity, m/s^2 (the value every load in the model is computed with)
STANDARD_GRAVITY_M_PER_S2 = 9.81
#: gravity along -z of the base frame, the default of an arm spec
DEFAULT_GRAVITY_M_PER_S2 = (0.0, 0.0, -STANDARD_GRAVITY_M_PER_S2)
#: the largest importance ratio an AHP judgment may state (Saaty's scale stops at 9): beyond it
#: the eigenvector loses its precision (entries of 1e308 gave CR = -1.11, weights [1, 0, 0, 0])
AHP_MAX_RATIO = 1e6
