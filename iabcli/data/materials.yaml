# Bundled hyperelastic material library (iabcli/layout/materials.py loads it).
# Units: Pa (strings with units allowed), density kg/m^3. Every constant cites its source.
# Uniaxial Mooney-Rivlin fits of these curves give C01 < 0 (DS10: C10 = 75.7 kPa, C01 = -83.3 kPa)
# and are refused for inflation, so none is bundled. Fits: scripts/fit_materials.py.
dragon-skin-10:
  model: ogden
  mu: [34767.7]
  alpha: [2.8584]
  density: 1070
  source: >-
    Default Dragon Skin 10: own one-term Ogden fit (W = mu/alpha (l1^a + l2^a + l3^a - 3), shear
    modulus 49.7 kPa) to the measured uniaxial curve dragon-skin-10-medium-tensile.csv of the Soft
    Robotics Materials Database (Marechal et al., Soft Robotics 2020, doi 10.1089/soro.2019.0115;
    repository LucMarechal/Soft-Robotics-Materials-Database, commit 8ff66c3, ODbL 1.0),
    engineering strain <= 3 (131 points): mu = 34767.7 +- 530 Pa, alpha = 2.8584 +- 0.013, RMSE
    6.0 kPa, R2 0.9979; the same fit as dragon-skin-10-ogden; scripts/fit_materials.py. Density:
    Smooth-On Dragon Skin 10 technical bulletin, specific gravity 1.07.
dragon-skin-10-sorotoki:
  model: yeoh
  c10: 0.036 MPa
  c20: 2.5e-4 MPa
  c30: 2.3e-5 MPa
  density: 1070
  source: >-
    The former default dragon-skin-10 (shear modulus 72 kPa, 1.45 times the measured-curve fit):
    SOROTOKI (B. Caasenbrood, github.com/BJCaasenbrood/SorotokiCode) Dragon Skin 10 Yeoh preset
    C10 = 0.036, C20 = 2.5e-4, C30 = 2.3e-5 MPa (the toolbox's preset values); density: Smooth-On
    Dragon Skin 10 technical bulletin, specific gravity 1.07.
dragon-skin-10-ogden:
  # kept for layouts that name it: the same fit as the default dragon-skin-10
  model: ogden
  mu: [34767.7]
  alpha: [2.8584]
  density: 1070
  source: >-
    Own one-term Ogden fit (W = mu/alpha (l1^a + l2^a + l3^a - 3), shear modulus 49.7 kPa) to the
    uniaxial curve dragon-skin-10-medium-tensile.csv of the Soft Robotics Materials Database
    (Marechal et al., Soft Robotics 2020, doi 10.1089/soro.2019.0115; repository
    LucMarechal/Soft-Robotics-Materials-Database, commit 8ff66c3, ODbL 1.0), engineering strain
    <= 3 (131 points): mu = 34767.7 +- 530 Pa, alpha = 2.8584 +- 0.013, RMSE 6.0 kPa, R2 0.9979;
    scripts/fit_materials.py.
ecoflex-00-30:
  model: yeoh
  c10: 7954.5
  c20: 86.6508
  c30: -0.178047
  density: 1070
  source: >-
    Own Yeoh fit to the uniaxial curve ecoflex-00-30-tensile.csv of the Soft Robotics Materials
    Database (Marechal et al., Soft Robotics 2020, doi 10.1089/soro.2019.0115; repository
    LucMarechal/Soft-Robotics-Materials-Database, commit 8ff66c3, ODbL 1.0), engineering strain
    <= 6 (262 points): C10 = 7954.5 +- 10, C20 = 86.65 +- 0.45, C30 = -0.178 +- 0.006 Pa, RMSE
    0.35 kPa, R2 0.99996 (the small negative C30 keeps the inflation pressure positive beyond
    equibiaxial stretch 6, checked on load); density: Smooth-On Ecoflex 00-30 technical
    bulletin, specific gravity 1.07; scripts/fit_materials.py.
