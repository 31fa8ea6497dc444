# A realistic shaft: a 20-storey building, 60 m of six 12 mm ropes, a few defects along the way.
mission: tower-60m
building:
  name: 20-storey residential tower, lift A
  rope_length_m: 60
  shaft: {width_m: 2.0, depth_m: 1.8}
ropes:
  count: 6
  nominal_diameter_mm: 12
  spacing_mm: 40
  lay_length_mm: 78
drone:
  backend: sim
  flight_budget_min: 25
stages:
  - takeoff: {height_m: 1.0}
  - acquire_rope: {standoff_cm: 30}
  - track_up: {standoff_cm: 30, climb_m_s: 0.35}
  - land
  - inspect
pipeline:
  recognition: default
  distance: default
  diameter: default
  defects: [default]
sim:
  seed: 7
  turbulence: {gust_m_s2: 0.2}
  defects:
    - {rope: 0, kind: rust, from_m: 12.0, to_m: 12.5, severity: 0.8}
    - {rope: 3, kind: rouge, from_m: 31.0, to_m: 31.4, severity: 0.8}
    - {rope: 5, kind: rust, from_m: 47.0, to_m: 47.6, severity: 0.7}
