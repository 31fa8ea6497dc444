# The demo shaft flown with the paper's method (the `paper` plugin set), the baseline the default set is
# measured against. Fly it:  ropescout run missions/demo-paper.yaml
mission: demo-paper
building:
  name: Demo tower, lift 1
  rope_length_m: 12
  shaft: {width_m: 1.8, depth_m: 1.6}
safety: {cage: {fix_within_m: 0.32}}  # the paper's torch model reads a rope at 40 cm as 53 cm: trust it nearer
ropes:
  count: 4
  nominal_diameter_mm: 10
  spacing_mm: 45
  lay_length_mm: 65
drone:
  backend: sim
  flight_budget_min: 25
stages:
  - takeoff: {height_m: 1.0}
  - acquire_rope: {standoff_cm: 25}
  - track_up: {standoff_cm: 25, climb_m_s: 0.3}
  - land
  - inspect
pipeline:
  recognition: paper
  distance: paper
  diameter: paper
  defects: [paper]
  options:
    paper: {distance_a: -5.751, distance_b: 61.443}   # fitted to the simulator's torch (benchmarks/fit_paper_distance.py)
inspection:
  undersize_pct: 6
sim:
  seed: 1
  defects:
    - {rope: 1, kind: rust, from_m: 4.0, to_m: 4.4, severity: 0.8}
    - {rope: 2, kind: rouge, from_m: 8.0, to_m: 8.3, severity: 0.8}
    - {rope: 3, kind: undersize, from_m: 6.0, to_m: 7.0, severity: 0.1}   # 10% thinner than nominal
