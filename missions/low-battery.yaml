# A battery that cannot cover the shaft: the drone must turn back early and land safely (exit code 3).
mission: low-battery
building:
  name: 20-storey tower on a part-charged battery
  rope_length_m: 60
ropes: {count: 4, nominal_diameter_mm: 10, spacing_mm: 45}
drone:
  backend: sim
  battery: {start_pct: 14, reserve_pct: 10, critical_pct: 8}
stages:
  - takeoff
  - acquire_rope
  - track_up
  - land
  - inspect
sim:
  seed: 3
