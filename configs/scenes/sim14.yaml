# sim14: SPEC §6 / paper Tables 3-4 (layers top first). Mesh and sensor defaults
# resolve each layer's roughness (simcore.scene); the campaign preset may override them.
name: sim14
layers:
  - {material: dielectric, ior: 1.3, roughness: 0.2}
  - {material: dielectric, ior: 1.5, roughness: 0.3}
  - {material: conductor, metal: copper, roughness: 0.4}
wavelengths_nm: [380, 420, 460, 500, 540, 580, 620, 660, 700]
polarisation: both
