# The box check of tests/test_box_schedule_simulate.py: the bundled paper-8iab layout (same
# sites, domes and pressure range) with silicone-on-skin friction 1.0 instead of 0.5 and relaxed
# requirements, so the trusted workspace claims a fraction of the box that iab schedule and
# iab simulate can measure against their 0.1 mm / 0.1 deg tolerance.
name: box-check-8iab
description: paper-8iab with relaxed requirements, for the box check of iab schedule + iab simulate
head:
  shape: ellipsoid
  semi_axes: [7.5 cm, 10.0 cm, 9.5 cm]
  mass: 5 kg
iab_types:
  dome-275:
    radius: 2.75 cm
    thickness: 2.5 mm
    material: dragon-skin-10
    ring_c4: 1.0 MPa
  dome-300:
    radius: 3.0 cm
    thickness: 2.5 mm
    material: dragon-skin-10
    ring_c4: 1.0 MPa
contact:
  model: soft-finger
  friction: 1.0
pressure:
  min: 3 psi
  max: 15 psi
  max_rate: 10 psi/s
  time_constant: 50 ms
requirements:
  # claimed corners (fraction 0.47: 1.4 mm per translation axis) far above the 0.1 mm tolerance
  correction_box: {translation: 3 mm, rotation: 0.2 deg}
  # lifted: no IAB layout with a 3 psi floor meets 10 kPa (docs/requirements.md)
  skin_pressure_max: 200 kPa
  # the hold iab schedule and iab simulate start from (control/plant.py: mid-range, margin 0.3)
  holding: {objective: mid-range, cone_margin: 0.3}
correction_box:
  translation: 5 mm
  rotation: 3 deg
iabs:
  - id: neck-L
    type: dome-275
    mount: [47.27 mm, -83.92 mm, -34.86 mm]
    axis: [-0.65041, 0.69106, 0.31529]
    valve: 0
  - id: neck-R
    type: dome-275
    mount: [-47.27 mm, -83.92 mm, -34.86 mm]
    axis: [0.65041, 0.69106, 0.31529]
    valve: 1
  - id: occiput-L
    type: dome-275
    mount: [38.03 mm, -35.73 mm, -87.55 mm]
    axis: [-0.52649, 0.29615, 0.79693]
    valve: 2
  - id: occiput-R
    type: dome-275
    mount: [-38.03 mm, -35.73 mm, -87.55 mm]
    axis: [0.52649, 0.29615, 0.79693]
    valve: 3
  - id: forehead-L
    type: dome-275
    mount: [33.51 mm, 57.65 mm, 79.33 mm]
    axis: [-0.47186, -0.48660, -0.73523]
    valve: 4
  - id: forehead-R
    type: dome-275
    mount: [-33.51 mm, 57.65 mm, 79.33 mm]
    axis: [0.47186, -0.48660, -0.73523]
    valve: 5
  - id: chin-L
    type: dome-275
    mount: [33.71 mm, -84.30 mm, 53.17 mm]
    axis: [-0.48062, 0.72093, -0.49926]
    valve: 6
  - id: chin-R
    type: dome-275
    mount: [-33.71 mm, -84.30 mm, 53.17 mm]
    axis: [0.48062, 0.72093, -0.49926]
    valve: 7
