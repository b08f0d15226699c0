"""State and control channels, defined once, with their units.

Every tensor in pincode is ordered ``(batch, robot, time, channel)``. Units are SI: metres,
seconds, radians, m/s and rad/s. Headings are wrapped to (-pi, pi].

- pose channels ``POSE = (x, y, theta)``: position in the site frame [m], heading [rad];
- control channels ``CONTROL = (v, omega)``: linear [m/s] and angular [rad/s] velocity;
- series channels ``SERIES = POSE + CONTROL``: one row of a resampled 1 Hz series.
"""

POSE = ("x", "y", "theta")
CONTROL = ("v", "omega")
SERIES = POSE + CONTROL

X, Y, THETA, V, OMEGA = range(5)
"""Column indices into a ``SERIES`` row."""

SAMPLE_RATE_HZ = 1.0
"""The resampled grid: one sample at every whole UTC second."""
DT_S = 1.0 / SAMPLE_RATE_HZ
