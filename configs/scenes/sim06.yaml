# sim06: SPEC §6 / paper Tables 3-4 (layers top first). Mesh and sensor defaults
# resolve each layer's roughness (simcore.scene); the campaign preset may override them.
name: sim06
layers:
  - {material: conductor, metal: gold, roughness: 0.25}
wavelengths_nm: [380, 420, 460, 500, 540, 580, 620, 660, 700]
polarisation: both
