# A 25 m shaft with three camera blackouts: 3, 5 and 8 s.
mission: blackouts-25m
building:
  name: Blackout shaft
  rope_length_m: 25
  shaft: {width_m: 1.8, depth_m: 1.6}
ropes: {count: 4, nominal_diameter_mm: 10, spacing_mm: 45, lay_length_mm: 65}
drone: {backend: sim, flight_budget_min: 25}
stages:
  - takeoff: {height_m: 1.0}
  - acquire_rope: {standoff_cm: 25}
  - track_up: {standoff_cm: 25, climb_m_s: 0.3}
  - land
  - inspect
sim:
  seed: 2
  turbulence: {gust_m_s2: 0.3, correlation_s: 1.5}
  faults:
    - {kind: camera_blackout, at_s: 20, duration_s: 3}
    - {kind: camera_blackout, at_s: 40, duration_s: 5}
    - {kind: camera_blackout, at_s: 65, duration_s: 8}
    - {kind: velocity_bias, at_s: 30, duration_s: 60, magnitude: 0.04, direction_deg: 60}
  defects:
    - {rope: 0, kind: rust, from_m: 15.0, to_m: 15.4, severity: 0.8}
