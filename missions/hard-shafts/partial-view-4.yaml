# Four ropes 70 mm apart; an 8 s blackout while the velocity estimate gains a sideways bias, so the drone
# drifts blind by about a quarter of a metre: it sees the ropes again with only some of them in view.
mission: partial-view-4
building:
  name: Partial view
  rope_length_m: 16
  shaft: {width_m: 1.8, depth_m: 1.6}
ropes: {count: 4, nominal_diameter_mm: 10, spacing_mm: 70, lay_length_mm: 65}
drone: {backend: sim, flight_budget_min: 25}
stages:
  - takeoff: {height_m: 1.0}
  - acquire_rope: {standoff_cm: 25}
  - track_up: {standoff_cm: 25, climb_m_s: 0.3}
  - land
  - inspect
sim:
  seed: 8
  faults:
    - {kind: camera_blackout, at_s: 25, duration_s: 8}
    - {kind: velocity_bias, at_s: 25.5, duration_s: 30, magnitude: 0.035, direction_deg: 90}
  defects:
    - {rope: 0, kind: rust, from_m: 10.0, to_m: 10.5, severity: 0.8}
    - {rope: 3, kind: rouge, from_m: 12.0, to_m: 12.4, severity: 0.8}
