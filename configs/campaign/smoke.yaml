# Profile `smoke`: checks the plumbing end to end in a few minutes (numbers are NOT results:
# coarse meshes that under-resolve the roughness, tiny photon counts).
profile: smoke
description: plumbing check - every rule and all 64 entries in 2 allocation rounds, tiny photon counts, coarse meshes
outdir: results/smoke
simulate:
  photons_per_chunk: 16384   # one simulate job: 8 independent batches of chunk_photons
  chunk_photons: 2048
  max_interactions: 256
mesh:
  resolution: 64
  factor: 1.0
sensor:
  resolution: 64
campaign:
  sims:
    sim01: [50, 56, 60, 65]
    sim02: [50, 56, 60, 65]
    sim03: [50, 56, 60, 65]
    sim04: [50, 56, 60, 65]
    sim05: [10, 40, 60, 80]
    sim06: [10, 40, 60, 80]
    sim07: [10, 40, 60, 80]
    sim08: [10, 40, 60, 80]
    sim09: [10, 40, 60, 80]
    sim10: [10, 40, 60, 80]
    sim11: [10, 40, 60, 80]
    sim12: [10, 40, 60, 80]
    sim13: [10, 40, 60, 80]
    sim14: [10, 40, 60, 80]
    sim15: [10, 40, 60, 80]
    sim16: [10, 40, 60, 80]
analysis:
  cells:              # the headline analysis cells: theta_o bands x phi_o sectors of comparable solid angle
    dtheta_deg: 10.0
    min_band_width_px: 2.0
    min_pixels: 4
  extra_dtheta_deg: [20]   # polar cells of these band widths, reported beside (cell-size dependence)
  map_grid: 16         # Cartesian grid of the maps and figures
  extra_grids: [16, 32]   # Cartesian grids whose intervals are reported beside (grid dependence)
  thresholds: [0.01, 0.05, 0.10]
  curve_thresholds: [0.005, 0.01, 0.02, 0.05, 0.10, 0.20]
  headline: 0.05
targets:              # what counts as an answer (docs/statistics.md)
  confidence: 0.95
  rel_half_width: 0.2     # resolved: the interval lies within +-20 % of the value
  decision_level: 0.01    # bounded: the interval's upper end is below 1 %
  margin: 1.3             # factor on the predicted photons still needed
  initial_chunks: 2
  max_chunks: 4
  rounds: 2
  round_photons: 1000000
realisation:          # does the surface realisation matter for ADM? (rule realisation)
  sims: [sim01, sim07]
  theta_deg: 60
  mesh_seeds: [7, 8, 9]
  chunks: 2             # of simulate.photons_per_chunk each
heitz:
  photons_per_chunk: 3000
  chunks: 2
  mesh_factors: [0.125, 0.25]
  main_mesh_factor: 0.25
  max_se: 0.002
resources:
  photons_per_second: 3000
  fixed_runtime_min: 2
  base_mem_mb: 500
  mem_mb_per_mvertex: 700
render:
  exposure_percentile: 99.5
