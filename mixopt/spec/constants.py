"""Physical constants every layer shares (one definition, so no layer carries its own copy)."""

#: standard gravity, m/s^2 (the value every load in the model is computed with)
STANDARD_GRAVITY_M_PER_S2 = 9.81
#: gravity along -z of the base frame, the default of an arm spec
DEFAULT_GRAVITY_M_PER_S2 = (0.0, 0.0, -STANDARD_GRAVITY_M_PER_S2)
