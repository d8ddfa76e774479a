# Preset `smoke`: checks the plumbing end to end (numbers are NOT results:
# coarse meshes that under-resolve the roughness, tiny photon counts).
preset: smoke
description: plumbing check - every rule and every entry, tiny photon counts and coarse meshes (numbers are not results)
outdir: results/smoke
seed: null              # master seed of the entries (--config seed=N); null: the default seeds
simulate:
  photons_per_chunk: 16384   # one simulate job: 8 independent batches of chunk_photons
  chunk_photons: 2048
  batches_per_chunk: 8
  event_mixture:               # beta: reflect with (1 - beta) R + beta/2 (docs/statistics.md, section 6)
    transmissive_base: 0.5     # dielectric base: the returning paths need a rare reflection
    opaque_base: 0.0           # metal base: every photon comes back; mixing only adds variance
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
  entry_round_cpu_s: 6     # modelled CPU-s an adaptive round may add to one open entry: one chunk
  cost_model:             # modelled CPU-s of a chunk (workflow/scripts/allocate.py); fitted to the 292 chunks of the
    per_chunk_s: 5.251      # default campaign on 47596f2 by scripts/chunk_cost_model.py (median error 12 %)
    per_mtriangle_s: 0.9304
    per_mcast_s: 0.8403
    per_mcast_channel_s: 0.2055
scatmech:             # the SCATMECH comparison (workflow/rules/scatmech.smk)
  cases:              # case -> [scene file configs/scenes/<scene>.yaml, incidence angle in degrees]
    silver400_t40: [scatmech_silver400, 40.0]           # the paper's Fig. 4 case
    aluminium450_t80: [scatmech_aluminium450, 80.0]     # a conductor at grazing incidence
    gold670_t60: [scatmech_gold670, 60.0]               # gold at 670 nm (McPeak)
    dielectric1.5_t56.3: [scatmech_dielectric1.5, 56.3] # near Brewster (atan 1.5 = 56.31 deg)
  photons: 20000      # per run
  meshes: 2          # surface realisations (mesh.seed = 1..meshes), >= 2
  sensor: 32          # pixels per edge (figures)
  rebin: 2            # sensor pixels per analysis cell per edge
  n_sub: 2            # sub-samples per pixel edge of the analytic images
  n_azimuth: 8        # azimuths of the analytic shadowing average
  lobe_fraction: 0.05 # the lobe: SCATMECH m00 above this fraction of its maximum
ellipsometry:         # the virtual ellipsometer (workflow/rules/ellipsometry.smk)
  thetas: [30, 45, 60]
  wavelength_nm: 670.0
  acceptance_deg: [2.5, 1.0, 5.0]   # detector half-angles; the first is plotted, the others show sensitivity
  exit_half_range_deg: 20.0
  exit_step_deg: 2.0
  sandpaper_config: configs/sandpaper/p1200.yaml
  gold_scene: configs/scenes/ellipsometry_gold_a0.3.yaml
  measured: null      # a measured-data CSV to overlay (reference_data/ellipsometer_format.md)
  photons: 24000    # per (surface, incidence angle)
  meshes: 2          # sandpaper realisations x 1 batch each, >= 2
  batches: 4         # gold: batches on the scene's mesh, >= 2
accuracy:             # what accuracy costs in time (workflow/rules/accuracy.smk)
  cases: {sim01: 60.0, sim06: 60.0, sim07: 60.0}   # scene -> incidence angle of the study
  reference_photons: 20000
  photons: [2000, 5000, 10000]
  equal_time_photons: 8000
  mesh_resolutions: [64, 128]
  mesh_photons: 5000
  wavelength_photons: 4000
  mode_photons: 4000
  sensor: 32
  grid: 8
  pilot: true
  pilot_photons: 20000   # the brute-force pilot (only where the fast model straddles)
  skip_photons: 2000
  skip_repeats: 3
  theta_deg: 60.0     # the exact-skip costs
  tolerances: [0.01, 0.05]   # the planner decisions: every campaign entry at each tolerance
  fast_photons: 16384     # the fast model's first run per decision
  fast_max_photons: 65536   # its cap; a still straddling interval goes to the brute-force pilot
  runtime_min: 20
smith:                # the fast model beside the brute force (workflow/rules/smith.smk)
  photons: 16384      # first run of each campaign entry
  max_photons: 65536  # cap per entry; the campaign's targets decide when it stops
  bootstrap: 200       # resamples of the rank correlation's interval
decision_map:         # where polarisation matters (workflow/rules/smith.smk, target decision_map)
  alphas: [0.05, 0.8]   # top- and bottom-layer roughness of the map's cells
  thetas_deg: [0, 60]   # one slice (job) per stack and incidence angle
  stacks:             # top first; roughness comes from the map's axes
    dielectric: [{material: dielectric, ior: 1.5}, {material: dielectric, ior: 2.4}]
    gold: [{material: dielectric, ior: 1.5}, {material: conductor, metal: gold}]
  wavelengths_nm: [380, 420, 460, 500, 540, 580, 620, 660, 700]   # those of the campaign scenes
  sensor: 32          # sensor pixels per edge of each cell's run
  cells: {dtheta_deg: 20.0, min_band_width_px: 2.0, min_pixels: 4}   # the lobe's analysis cells
  levels: [0.01, 0.05]   # a cell is decided when its interval excludes every level
  photons: 8192      # first run of a cell
  max_photons: 32768  # cap per cell (cells near a contour)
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
pbrdf:                # the measured_polarized tables of target pbrdf (docs/pbrdf.md); numbers are not results
  photons: 16384        # per incidence angle
  incidence_angles: 4
  grid: [21, 16, 24]    # phi_d, theta_d, theta_h nodes: 2.6 MB tables
  seed: 1
  nonpol: false
  mem_mb: 500
  runtime_min: 10
