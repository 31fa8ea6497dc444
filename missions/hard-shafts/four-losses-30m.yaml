# A 30 m shaft where the rope is lost four times, each loss short: retries must count per loss.
mission: four-losses-30m
building:
  name: Four losses
  rope_length_m: 30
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
  seed: 4
  faults:
    - {kind: camera_blackout, at_s: 20, duration_s: 1.6}
    - {kind: camera_blackout, at_s: 40, duration_s: 1.6}
    - {kind: camera_blackout, at_s: 60, duration_s: 1.6}
    - {kind: camera_blackout, at_s: 80, duration_s: 1.6}
