# A 3.5 m shaft with a broken wire on rope 1: fly it with the example plugin installed.
#   ropescout run mission.yaml
mission: example-doors
building:
  name: Example shaft with two landing doors
  rope_length_m: 3.5
ropes: {count: 4, nominal_diameter_mm: 10, spacing_mm: 45, lay_length_mm: 65}
drone:
  backend: sim
  flight_budget_min: 10
stages:
  - takeoff: {height_m: 1.0}
  - acquire_rope: {standoff_cm: 25}
  - track_up: {standoff_cm: 25, climb_m_s: 0.3}
  - landing_doors: {heights_m: [1.5, 3.0], hold_s: 1.0}   # from this plugin
  - land
  - inspect
pipeline:
  recognition: paper
  distance: paper
  diameter: paper
  defects: [paper, example]                              # "example" is this plugin's broken-wire detector
  options:
    paper: {distance_a: -5.751, distance_b: 61.443}      # fitted to the simulator's torch
    example: {min_wires: 2}
sim:
  seed: 1
  defects:
    - {rope: 1, kind: broken_wire, from_m: 2.0, to_m: 2.2}
