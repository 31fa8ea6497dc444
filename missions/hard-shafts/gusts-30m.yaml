# A gusty 30 m shaft: five 8 mm ropes, strong turbulence (0.7 m/s^2 RMS, 1.2 s gusts), a dim torch.
mission: gusts-30m
building:
  name: Gusty shaft, lift 3
  rope_length_m: 30
  shaft: {width_m: 1.8, depth_m: 1.6}
ropes:
  count: 5
  nominal_diameter_mm: 8
  spacing_mm: 35
  lay_length_mm: 52
drone:
  backend: sim
  flight_budget_min: 25
stages:
  - takeoff: {height_m: 1.0}
  - acquire_rope: {standoff_cm: 25}
  - track_up: {standoff_cm: 25, climb_m_s: 0.3}
  - land
  - inspect
sim:
  seed: 3
  turbulence: {gust_m_s2: 0.7, correlation_s: 1.2}
  lighting: {torch_power: 0.5}
  defects:
    - {rope: 1, kind: rust, from_m: 8.0, to_m: 8.4, severity: 0.8}
    - {rope: 3, kind: rouge, from_m: 20.0, to_m: 20.3, severity: 0.8}
