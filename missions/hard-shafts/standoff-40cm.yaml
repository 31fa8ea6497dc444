# A 40 cm stand-off. With safety.cage.fix_within_m at 0.32 m the loader rejects it (no sighting would correct the
# cage's position at that distance); this file says how far its distance plugin is trusted.
mission: standoff-40cm
building:
  name: Wide stand-off
  rope_length_m: 20
  shaft: {width_m: 1.8, depth_m: 1.8}
ropes: {count: 4, nominal_diameter_mm: 12, spacing_mm: 50, lay_length_mm: 78}
drone: {backend: sim, flight_budget_min: 25}
safety: {cage: {fix_within_m: 0.45}}
stages:
  - takeoff: {height_m: 1.0}
  - acquire_rope: {standoff_cm: 40}
  - track_up: {standoff_cm: 40, climb_m_s: 0.3}
  - land
  - inspect
sim:
  seed: 6
  start_distance_m: 0.55
  faults:
    - {kind: velocity_bias, at_s: 10, duration_s: 60, magnitude: 0.02, direction_deg: 90}
