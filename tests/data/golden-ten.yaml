# Ten of the head-24 candidate sites (golden-output test of iab synth)
name: golden-ten
description: 'ten of the head-24 sites: a small candidate set for the golden-output
  test'
head:
  shape: ellipsoid
  semi_axes:
  - 7.5 cm
  - 10.0 cm
  - 9.5 cm
  mass: 5 kg
iab_types:
  dome-275:
    radius: 2.75 cm
    thickness: 2.5 mm
    material: dragon-skin-10
    ring_c4: 1.0 MPa
contact:
  model: soft-finger
  friction: 0.5
pressure:
  min: 3 psi
  max: 15 psi
  max_rate: 10 psi/s
  time_constant: 50 ms
correction_box:
  translation: 5 mm
  rotation: 3 deg
count:
  min: 6
  max: 7
sizes:
  radius:
    min: 2.25 cm
    max: 3.5 cm
  thickness:
    min: 2.0 mm
    max: 3.0 mm
requirements:
  dofs:
  - x
  - y
  - z
  - rx
  - ry
  - rz
  hold: gravity
  workspace: false
objective: sigma_min
keep: 2
sites:
- id: neck-high-L
  region: neck
  mount:
  - 52.08 mm
  - -73.52 mm
  - -44.49 mm
  axis:
  - -0.70246
  - 0.5927
  - 0.39404
  mirror: neck-high-R
- id: neck-high-R
  region: neck
  mount:
  - -52.08 mm
  - -73.52 mm
  - -44.49 mm
  axis:
  - 0.70246
  - 0.5927
  - 0.39404
  mirror: neck-high-L
- id: occiput-low-L
  region: occiput
  mount:
  - 38.03 mm
  - -35.73 mm
  - -87.55 mm
  axis:
  - -0.52649
  - 0.29615
  - 0.79693
  mirror: occiput-low-R
- id: occiput-low-R
  region: occiput
  mount:
  - -38.03 mm
  - -35.73 mm
  - -87.55 mm
  axis:
  - 0.52649
  - 0.29615
  - 0.79693
  mirror: occiput-low-L
- id: temple-high-L
  region: temple
  mount:
  - 80.79 mm
  - 34.02 mm
  - 4.29 mm
  axis:
  - -0.9696
  - -0.2424
  - -0.03357
  mirror: temple-high-R
- id: temple-high-R
  region: temple
  mount:
  - -80.79 mm
  - 34.02 mm
  - 4.29 mm
  axis:
  - 0.9696
  - -0.2424
  - -0.03357
  mirror: temple-high-L
- id: forehead-L
  region: forehead
  mount:
  - 33.51 mm
  - 57.65 mm
  - 79.33 mm
  axis:
  - -0.47186
  - -0.4866
  - -0.73523
  mirror: forehead-R
- id: forehead-R
  region: forehead
  mount:
  - -33.51 mm
  - 57.65 mm
  - 79.33 mm
  axis:
  - 0.47186
  - -0.4866
  - -0.73523
  mirror: forehead-L
- id: chin-L
  region: chin
  mount:
  - 33.71 mm
  - -84.30 mm
  - 53.17 mm
  axis:
  - -0.48062
  - 0.72093
  - -0.49926
  mirror: chin-R
- id: chin-R
  region: chin
  mount:
  - -33.71 mm
  - -84.30 mm
  - 53.17 mm
  axis:
  - 0.48062
  - 0.72093
  - -0.49926
  mirror: chin-L
