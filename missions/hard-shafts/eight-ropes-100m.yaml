# A 100 m shaft with eight 10 mm ropes in a row, flown at 35 cm (the distance plugin trusted to 42 cm).
mission: eight-ropes-100m
building:
  name: High rise, lift 1
  rope_length_m: 100
  shaft: {width_m: 2.2, depth_m: 1.8}
ropes: {count: 8, nominal_diameter_mm: 10, spacing_mm: 40, lay_length_mm: 65}
drone: {backend: sim, flight_budget_min: 25}
safety: {cage: {fix_within_m: 0.42}}
stages:
  - takeoff: {height_m: 1.0}
  - acquire_rope: {standoff_cm: 35}
  - track_up: {standoff_cm: 35, climb_m_s: 0.35}
  - land
  - inspect
sim:
  seed: 5
  defects:
    - {rope: 2, kind: rust, from_m: 30.0, to_m: 30.5, severity: 0.8}
    - {rope: 6, kind: rouge, from_m: 70.0, to_m: 70.4, severity: 0.8}
