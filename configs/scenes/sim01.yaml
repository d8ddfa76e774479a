# sim01: SPEC §6 / paper Tables 3-4 (layers top first). Mesh and sensor defaults
# resolve each layer's roughness (simcore.scene); the campaign preset may override them.
name: sim01
layers:
  - {material: dielectric, ior: 1.5, roughness: 0.1}
  - {material: dielectric, ior: 2.4, roughness: 0.1}
wavelengths_nm: [380, 420, 460, 500, 540, 580, 620, 660, 700]
polarisation: both
