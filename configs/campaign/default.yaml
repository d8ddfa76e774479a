# Preset `default`: the whole campaign and every comparison after it (the measured wall times of a run:
# reports/provenance.json, written by scripts/campaign.sh).
# Select another with `snakemake --config preset=smoke`; override any value with --config.
# Budget: sims 1-16 x 4 angles, each entry answered to the targets below in rounds of chunks of
# 1 048 576 photons (32 batches each, event choice mixed with 1/2): 1 chunk in round 1, then what
# its interval needs, up to 40 chunks (4.2e7 photons), at most 150 modelled CPU-s per adaptive round
# and entry, 3 rounds in all;
# the scenes' own meshes, 5-degree polar cells (10-degree cells and the 32^2, 64^2 Cartesian grids
# reported beside). Heitz: 4 chunks x 5e4 = 2e5 photons per entry (binomial SE <= sqrt(0.25/2e5)
# = 0.0011 < 0.002) at two mesh resolutions.
preset: default
description: the whole campaign, every entry answered to its accuracy target or its photon cap, with every validation and study after it
outdir: results
seed: null              # master seed of the entries (--config seed=N); null: the default seeds
simulate:
  photons_per_chunk: 1048576   # one simulate job: 32 independent batches of chunk_photons
  chunk_photons: 32768
  batches_per_chunk: 32        # more batches, more degrees of freedom: narrower intervals (docs/statistics.md)
  event_mixture:               # beta: reflect with (1 - beta) R + beta/2 (docs/statistics.md, section 6)
    transmissive_base: 0.5     # dielectric base: the returning paths need a rare reflection
    opaque_base: 0.0           # metal base: every photon comes back; mixing only adds variance
  max_interactions: 256
mesh:
  resolution: null        # null: each scene's own meshes (resolve every layer's roughness)
  factor: 1.0
sensor:
  resolution: 256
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
  # cells, extra_dtheta_deg and extra_grids are binned by the chunk jobs (cells.npz): changing them reruns the chunks
  cells:              # the headline analysis cells: theta_o bands x phi_o sectors of comparable solid angle
    dtheta_deg: 5.0
    min_band_width_px: 2.0
    min_pixels: 4
  extra_dtheta_deg: [10]   # polar cells of these band widths, reported beside (cell-size dependence)
  map_grid: 32         # Cartesian grid of the maps and figures
  extra_grids: [32, 64]   # Cartesian grids whose intervals are reported beside (grid dependence)
  thresholds: [0.01, 0.05, 0.10]
  curve_thresholds: [0.005, 0.01, 0.02, 0.05, 0.10, 0.20]
  headline: 0.05
targets:              # what counts as an answer (docs/statistics.md)
  confidence: 0.95
  rel_half_width: 0.2     # resolved: the interval lies within +-20 % of the value
  decision_level: 0.01    # bounded: the interval's upper end is below 1 %
  margin: 1.3             # factor on the predicted photons still needed
  initial_chunks: 1
  max_chunks: 40           # 4.2e7 photons
  rounds: 3
  entry_round_cpu_s: 150   # modelled CPU-s an adaptive round may add to one open entry (at least one chunk)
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
  photons: 500000      # per run
  meshes: 16          # surface realisations (mesh.seed = 1..meshes), >= 2
  sensor: 64          # pixels per edge (figures)
  rebin: 2            # sensor pixels per analysis cell per edge
  n_sub: 3            # sub-samples per pixel edge of the analytic images
  n_azimuth: 64        # azimuths of the analytic shadowing average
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
  photons: 6400000    # per (surface, incidence angle)
  meshes: 32          # sandpaper realisations x 1 batch each, >= 2
  batches: 8         # gold: batches on the scene's mesh, >= 2
accuracy:             # what accuracy costs in time (workflow/rules/accuracy.smk)
  cases: {sim01: 60.0, sim06: 60.0, sim07: 60.0}   # scene -> incidence angle of the study
  reference_photons: 1000000
  photons: [10000, 30000, 100000, 300000]
  equal_time_photons: 200000
  mesh_resolutions: [128, 256, 512, 1024]
  mesh_photons: 200000
  wavelength_photons: 200000
  mode_photons: 100000
  sensor: 128
  grid: 32
  pilot: true
  pilot_photons: 100000   # the brute-force pilot (only where the fast model straddles)
  skip_photons: 50000
  skip_repeats: 3
  theta_deg: 60.0     # the exact-skip costs
  tolerances: [0.01, 0.05]   # the planner decisions: every campaign entry at each tolerance
  fast_photons: 200000     # the fast model's first run per decision
  fast_max_photons: 3200000   # its cap; a still straddling interval goes to the brute-force pilot
  runtime_min: 120
smith:                # the fast model beside the brute force (workflow/rules/smith.smk)
  photons: 500000      # first run of each campaign entry
  max_photons: 8388608  # cap per entry; the campaign's targets decide when it stops
  bootstrap: 2000       # resamples of the rank correlation's interval
decision_map:         # where polarisation matters (workflow/rules/smith.smk, target decision_map)
  alphas: [0.05, 0.1, 0.2, 0.3, 0.45, 0.6, 0.8]   # top- and bottom-layer roughness of the map's cells
  thetas_deg: [0, 30, 50, 60, 70, 85]   # one slice (job) per stack and incidence angle
  stacks:             # top first; roughness comes from the map's axes
    dielectric: [{material: dielectric, ior: 1.5}, {material: dielectric, ior: 2.4}]
    gold: [{material: dielectric, ior: 1.5}, {material: conductor, metal: gold}]
  wavelengths_nm: [380, 420, 460, 500, 540, 580, 620, 660, 700]   # those of the campaign scenes
  sensor: 64          # sensor pixels per edge of each cell's run
  cells: {dtheta_deg: 15.0, min_band_width_px: 2.0, min_pixels: 4}   # the lobe's analysis cells
  levels: [0.01, 0.05]   # a cell is decided when its interval excludes every level
  photons: 131072      # first run of a cell
  max_photons: 524288  # cap per cell (cells near a contour)
realisation:          # does the surface realisation matter for ADM? (rule realisation)
  sims: [sim01, sim07]
  theta_deg: 60
  mesh_seeds: [7, 8, 9]
  chunks: 4             # of simulate.photons_per_chunk each
heitz:
  photons_per_chunk: 50000
  chunks: 4
  mesh_factors: [0.5, 1.0]  # convergence: half and full default resolution
  main_mesh_factor: 1.0
  max_se: 0.002
resources:
  photons_per_second: 3000
  fixed_runtime_min: 5
  base_mem_mb: 1000
  mem_mb_per_mvertex: 700
render:
  exposure_percentile: 99.5
pbrdf:                # the measured_polarized tables of target pbrdf (docs/pbrdf.md)
  photons: 1000000      # per incidence angle, 8 batches
  incidence_angles: 10  # at 4.5, 13.5, ..., 85.5 degrees
  grid: [61, 46, 90]    # phi_d, theta_d, theta_h nodes: 80.8 MB tables
  seed: 1
  nonpol: false         # true: also each simulation's non-polarised table
  mem_mb: 2500
  runtime_min: 60
