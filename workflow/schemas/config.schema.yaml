$schema: "https://json-schema.org/draft/2020-12/schema"
description: >
  Campaign configuration (a preset from configs/campaign/<preset>.yaml, deep-merged with
  any --config values). Validated at workflow start by snakemake.utils.validate.
type: object
additionalProperties: false
required: [preset, outdir, simulate, mesh, sensor, campaign, analysis, targets, scatmech, ellipsometry, accuracy, smith, decision_map, realisation, heitz, resources, render, pbrdf]
properties:
  preset:
    type: string
    pattern: "^[A-Za-z0-9_-]+$"
    description: name of the campaign preset file in configs/campaign (without .yaml), chosen with --config preset=NAME
  description:
    type: string
  outdir:
    type: string
    minLength: 1
    description: folder that receives every generated file of this preset
  seed:
    type: [integer, "null"]
    minimum: 0
    maximum: 4294967295
    default: null
    description: >-
      master seed of the campaign's entries (--config seed=N): every chunk's photon seed and every campaign scene's
      surface realisation (mesh.seed) derive from it (wfcommon.chunk_seed, wfcommon.mesh_seed); null keeps the
      default seeds. The Heitz, SCATMECH, planner, fast-model and study targets keep their own seeds.
  simulate:
    type: object
    additionalProperties: false
    required: [photons_per_chunk, chunk_photons, batches_per_chunk, event_mixture]
    properties:
      photons_per_chunk:
        type: integer
        minimum: 8
        maximum: 10000000000
        description: photons launched by one campaign simulate job (one chunk); a multiple of batches_per_chunk x chunk_photons
      chunk_photons:
        type: integer
        minimum: 1
        maximum: 10000000000
        description: photons per seeded sub-chunk of a run; a chunk's batches are its sub-chunks modulo batches_per_chunk
      batches_per_chunk:
        type: integer
        minimum: 8
        maximum: 1024
        description: independent batches of one chunk (simcore run --batches); an entry of n chunks has n x this batches, and its intervals Student-t quantiles with that many minus 1 degrees of freedom
      event_mixture:
        type: object
        additionalProperties: false
        required: [transmissive_base, opaque_base]
        description: defensive mixture beta of the campaign's event choice (simcore run --event-mixture), reflect with (1 - beta) R + beta/2, 0 is p = R; by the scene's bottom layer (docs/statistics.md, section 6)
        properties:
          transmissive_base:
            type: number
            minimum: 0
            exclusiveMaximum: 1
            description: beta for stacks on a dielectric base (light comes back only after a rare reflection inside the stack)
          opaque_base:
            type: number
            minimum: 0
            exclusiveMaximum: 1
            description: beta for stacks on a conductor or mirror (every photon that reaches the base comes back)
      max_interactions:
        type: integer
        minimum: 1
        maximum: 100000
        default: 256
        description: bounce cap per photon (counted as bounce_capped)
  mesh:
    type: object
    additionalProperties: false
    properties:
      resolution:
        description: vertices per edge for every layer of every campaign scene; null = the scene's own
        oneOf:
          - type: "null"
          - type: integer
            minimum: 8
            maximum: 8192
        default: null
      factor:
        type: number
        exclusiveMinimum: 0
        maximum: 8
        default: 1.0
        description: scale of the scene's own mesh resolutions (used when resolution is null)
  sensor:
    type: object
    additionalProperties: false
    required: [resolution]
    properties:
      resolution:
        type: integer
        minimum: 8
        maximum: 4096
        description: sensor pixels per edge for the campaign scenes (a multiple of analysis.grid)
  campaign:
    type: object
    additionalProperties: false
    required: [sims]
    properties:
      sims:
        type: object
        minProperties: 1
        description: simulation name (a file configs/scenes/<name>.yaml) -> incidence angles in degrees
        propertyNames:
          pattern: "^[A-Za-z0-9_.-]+$"
        additionalProperties:
          type: array
          minItems: 1
          uniqueItems: true
          items:
            type: number
            minimum: 0
            exclusiveMaximum: 90
  analysis:
    type: object
    additionalProperties: false
    required: [cells, map_grid, thresholds, curve_thresholds, headline]
    properties:
      cells:
        type: object
        additionalProperties: false
        description: the headline analysis cells, theta_o bands x phi_o sectors (docs/statistics.md)
        properties:
          dtheta_deg:
            type: number
            minimum: 0.5
            maximum: 30
            default: 5.0
            description: band width in theta_o, degrees; sectors are as wide in arc
          min_band_width_px:
            type: number
            minimum: 0.5
            maximum: 16
            default: 2.0
            description: bands narrower than this (radial sensor pixels) join the grazing band at the horizon
          min_pixels:
            type: integer
            minimum: 1
            maximum: 1000
            default: 4
            description: cells with fewer sensor pixels are invalid
      map_grid:
        type: integer
        minimum: 4
        maximum: 4096
        description: Cartesian grid of the difference maps and figures; divides sensor.resolution
      extra_grids:
        type: array
        default: []
        uniqueItems: true
        items:
          type: integer
          minimum: 4
          maximum: 4096
        description: Cartesian grids whose intervals are reported beside the headline cells (each divides sensor.resolution)
      extra_dtheta_deg:
        type: array
        default: []
        uniqueItems: true
        items:
          type: integer
          minimum: 1
          maximum: 30
        description: band widths (degrees) of further polar cells whose intervals are reported beside (cell-size dependence)
      thresholds:
        type: array
        minItems: 1
        uniqueItems: true
        items:
          type: number
          exclusiveMinimum: 0
          exclusiveMaximum: 1
        description: lobe thresholds of the tables, as fractions of the maximum of f_pol
      curve_thresholds:
        type: array
        minItems: 1
        uniqueItems: true
        items:
          type: number
          exclusiveMinimum: 0
          exclusiveMaximum: 1
        description: lobe thresholds of the threshold-dependence curves
      headline:
        type: number
        exclusiveMinimum: 0
        exclusiveMaximum: 1
        description: the threshold of the headline numbers (one of thresholds)
  targets:
    type: object
    additionalProperties: false
    required: [initial_chunks, max_chunks, rounds, entry_round_cpu_s, cost_model]
    description: what counts as an answer per entry, and the adaptive allocation (docs/statistics.md)
    properties:
      confidence:
        type: number
        exclusiveMinimum: 0.5
        exclusiveMaximum: 1
        default: 0.95
        description: two-sided confidence of every reported interval, for the whole procedure (an adaptive entry spends it over its rounds, docs/statistics.md section 8)
      rel_half_width:
        type: number
        exclusiveMinimum: 0
        maximum: 1
        default: 0.2
        description: resolved = the interval lies within +-this fraction of the value
      decision_level:
        type: number
        exclusiveMinimum: 0
        exclusiveMaximum: 1
        default: 0.01
        description: bounded = the interval's upper end is below this difference magnitude (a fraction)
      margin:
        type: number
        minimum: 1
        maximum: 10
        default: 1.2
        description: factor on the predicted photons an open entry still needs
      mask_share:
        type: number
        exclusiveMinimum: 0
        exclusiveMaximum: 1
        default: 0.5
        description: >-
          share of the error rate spent on the lobe mask (which cells are in the true lobe); the rest goes to the
          values (docs/statistics.md, section 7)
      initial_chunks:
        type: integer
        minimum: 1
        maximum: 10000
        description: chunks of every entry in round 1 (simulate.batches_per_chunk batches each; at least 8 batches in all)
      max_chunks:
        type: integer
        minimum: 1
        maximum: 10000
        description: the per-entry cap (photons cap = max_chunks x photons_per_chunk)
      rounds:
        type: integer
        minimum: 1
        maximum: 20
        description: simulation rounds in all (round 1 plus rounds-1 adaptive ones)
      entry_round_cpu_s:
        type: number
        exclusiveMinimum: 0
        maximum: 1000000000
        description: >-
          modelled CPU-seconds an adaptive round may add to one open entry (at least one chunk; cost_model); per entry,
          so that an entry's chunks never depend on the entries run with it
      cost_model:
        type: object
        additionalProperties: false
        required: [per_chunk_s, per_mtriangle_s, per_mcast_s, per_mcast_channel_s]
        description: >-
          CPU-seconds of a chunk from deterministic features of the entry's chunks (workflow/scripts/allocate.py,
          chunk_cpu_s): per_chunk_s + per_mtriangle_s x mesh triangles / 1e6 + ray casts / 1e6 x (per_mcast_s +
          per_mcast_channel_s x traced channels); fit with scripts/chunk_cost_model.py
        properties:
          per_chunk_s: {type: number, minimum: 0, description: "fixed CPU-s of a chunk (process start, outputs)"}
          per_mtriangle_s: {type: number, minimum: 0, description: "CPU-s per million mesh triangles (mesh, Embree build)"}
          per_mcast_s: {type: number, minimum: 0, description: "CPU-s per million ray casts"}
          per_mcast_channel_s: {type: number, minimum: 0, description: "CPU-s per million ray casts and traced channel (Stokes events)"}
  scatmech:
    type: object
    additionalProperties: false
    required: [cases, photons, meshes, sensor, rebin, n_sub, n_azimuth, lobe_fraction]
    description: the SCATMECH comparison (workflow/rules/scatmech.smk)
    properties:
      cases:
        type: object
        minProperties: 1
        description: case name -> [scene (configs/scenes/<scene>.yaml), incidence angle in degrees]
        additionalProperties:
          type: array
          minItems: 2
          maxItems: 2
          prefixItems:
            - type: string
            - type: number
              minimum: 0
              exclusiveMaximum: 90
      photons:
        type: integer
        minimum: 1
        maximum: 1000000000000
        description: photons per run
      meshes:
        type: integer
        minimum: 2
        maximum: 10000
        description: surface realisations per case (mesh.seed = 1..meshes), >= 2 for the standard errors
      sensor:
        type: integer
        minimum: 8
        maximum: 4096
        description: sensor pixels per edge of the runs (figures)
      rebin:
        type: integer
        minimum: 1
        maximum: 4096
        description: sensor pixels per analysis cell per edge (divides sensor)
      n_sub:
        type: integer
        minimum: 1
        maximum: 16
        description: sub-samples per pixel edge of the analytic images
      n_azimuth:
        type: integer
        minimum: 1
        maximum: 4096
        description: azimuths of the analytic shadowing average
      lobe_fraction:
        type: number
        exclusiveMinimum: 0
        exclusiveMaximum: 1
        description: the lobe of the metrics - SCATMECH m00 above this fraction of its maximum
  ellipsometry:
    type: object
    additionalProperties: false
    required: [thetas, wavelength_nm, acceptance_deg, exit_half_range_deg, exit_step_deg, sandpaper_config, gold_scene, photons, meshes, batches]
    description: the virtual ellipsometer (workflow/rules/ellipsometry.smk)
    properties:
      thetas:
        type: array
        minItems: 1
        items: {type: number, minimum: 0, exclusiveMaximum: 90}
        description: incidence angles, degrees
      wavelength_nm:
        type: number
        minimum: 100
        maximum: 20000
        description: the ellipsometer's wavelength, nm
      acceptance_deg:
        type: array
        minItems: 1
        items: {type: number, exclusiveMinimum: 0, maximum: 45}
        description: detector half-angles, degrees; the first is plotted, the others show sensitivity
      exit_half_range_deg:
        type: number
        exclusiveMinimum: 0
        maximum: 90
        description: detector positions span the specular direction +- this, degrees
      exit_step_deg:
        type: number
        exclusiveMinimum: 0
        maximum: 45
        description: step between detector positions, degrees
      sandpaper_config:
        type: string
        description: the procedural sandpaper's parameters (YAML)
      gold_scene:
        type: string
        description: the Beckmann gold scene compared with the sandpaper
      measured:
        type: ["string", "null"]
        default: null
        description: a measured-data CSV to overlay (reference_data/ellipsometer_format.md); null = $SIMCORE_ELLIPSOMETER_DATA or none
      photons:
        type: integer
        minimum: 1
        maximum: 1000000000000
        description: photons per (surface, incidence angle)
      meshes:
        type: integer
        minimum: 2
        maximum: 10000
        description: sandpaper realisations (one batch each), >= 2 for the standard errors
      batches:
        type: integer
        minimum: 2
        maximum: 10000
        description: batches on the gold scene's mesh, >= 2 for the standard errors
  accuracy:
    type: object
    additionalProperties: false
    required: [cases, reference_photons, photons, equal_time_photons, mesh_resolutions, mesh_photons, wavelength_photons, mode_photons, sensor, grid, pilot, pilot_photons, skip_photons, skip_repeats, theta_deg, tolerances, fast_photons, fast_max_photons, runtime_min]
    description: what accuracy costs in time (workflow/rules/accuracy.smk)
    properties:
      cases:
        type: object
        minProperties: 1
        additionalProperties: {type: number, minimum: 0, exclusiveMaximum: 90}
        description: scene -> incidence angle (degrees) of the accuracy-time study
      reference_photons:
        type: integer
        minimum: 1
        maximum: 1000000000000
        description: photons of the reference run each error is measured against
      photons:
        type: array
        minItems: 1
        items: {type: integer, minimum: 1}
        description: photon counts of the error-vs-time curve
      equal_time_photons:
        type: integer
        minimum: 1
        maximum: 1000000000000
        description: photons of the paired-vs-independent comparison
      mesh_resolutions:
        type: array
        minItems: 1
        items: {type: integer, minimum: 8, maximum: 8192}
        description: mesh resolutions of the mesh-convergence curve
      mesh_photons:
        type: integer
        minimum: 1
        maximum: 1000000000000
        description: photons per mesh resolution
      wavelength_photons:
        type: integer
        minimum: 1
        maximum: 1000000000000
        description: photons per spectral-sample count
      mode_photons:
        type: integer
        minimum: 1
        maximum: 1000000000000
        description: photons of the polarisation / Mueller cost runs
      sensor:
        type: integer
        minimum: 8
        maximum: 4096
        description: sensor pixels per edge of the study's runs (a multiple of grid)
      grid:
        type: integer
        minimum: 4
        maximum: 4096
        description: analysis grid of the study's errors
      pilot:
        type: boolean
        description: "the planner decisions ask about polarisation (the fast model, then the brute-force pilot where its interval straddles); false: exact skips only"
      pilot_photons:
        type: integer
        minimum: 8
        maximum: 1000000000000
        description: photons of the brute-force pilot, run only where the fast model's interval straddles the tolerance
      skip_photons:
        type: integer
        minimum: 1
        maximum: 1000000000000
        description: photons of each exact-skip cost run
      skip_repeats:
        type: integer
        minimum: 1
        maximum: 100
        description: alternating pairs of each exact-skip cost measurement (median)
      theta_deg:
        type: number
        minimum: 0
        exclusiveMaximum: 90
        description: incidence angle of the exact-skip costs, degrees
      tolerances:
        type: array
        minItems: 1
        items: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1}
        description: approximate-skip tolerances (fractions, 0.01 = 1 %) of the planner decisions, each at every campaign entry
      fast_photons:
        type: integer
        minimum: 8
        maximum: 10000000000
        description: photons of the fast model's first run in a planner decision
      fast_max_photons:
        type: integer
        minimum: 8
        maximum: 10000000000
        description: cap on the fast model's photons per planner decision (>= fast_photons); past it a straddling interval goes to the brute-force pilot
      runtime_min:
        type: integer
        minimum: 1
        maximum: 100000
        description: runtime request of one study job (SLURM), minutes
  smith:
    type: object
    additionalProperties: false
    required: [photons, max_photons, bootstrap]
    description: the fast model (position-free Smith layered model) on every campaign entry beside the brute force (workflow/rules/smith.smk, target smith_compare)
    properties:
      photons:
        type: integer
        minimum: 8
        maximum: 10000000000
        description: photons of the first run of an entry (8 independent batches)
      max_photons:
        type: integer
        minimum: 8
        maximum: 10000000000
        description: cap on an entry's photons (>= photons); runs are added until the campaign's targets answer the entry
      bootstrap:
        type: integer
        minimum: 10
        maximum: 1000000
        description: bootstrap resamples (over entries) of the rank correlation's interval
  decision_map:
    type: object
    additionalProperties: false
    required: [alphas, thetas_deg, stacks, wavelengths_nm, sensor, cells, levels, photons, max_photons]
    description: the decision map (target decision_map) - max ADM over the headline lobe by the fast model on a grid of top- and bottom-layer roughness, per stack and incidence angle
    properties:
      alphas:
        type: array
        minItems: 2
        items: {type: number, minimum: 0.001, maximum: 4}
        description: Beckmann roughness values of both axes (top layer, bottom layer), increasing
      thetas_deg:
        type: array
        minItems: 1
        items: {type: number, minimum: 0, exclusiveMaximum: 90}
        description: incidence angles, degrees; one map slice (one job) per stack and angle
      stacks:
        type: object
        minProperties: 1
        propertyNames: {pattern: "^[A-Za-z0-9_-]+$"}
        additionalProperties:
          type: array
          minItems: 2
          maxItems: 2
          items:
            type: object
            description: "a layer of a scene file without its roughness (e.g. {material: dielectric, ior: 1.5})"
        description: stack name -> its two layers, top first (scene-file layers without roughness)
      wavelengths_nm:
        type: array
        minItems: 1
        items: {type: number, minimum: 100, maximum: 20000}
        description: wavelengths of every cell's scene, nm (one traced channel for non-dispersive stacks)
      sensor:
        type: integer
        minimum: 8
        maximum: 4096
        description: sensor pixels per edge of each cell's run
      cells:
        type: object
        additionalProperties: false
        required: [dtheta_deg, min_band_width_px, min_pixels]
        description: the polar analysis cells of the lobe maximum (as analysis.cells)
        properties:
          dtheta_deg: {type: number, minimum: 0.5, maximum: 30, description: band width in theta_o, degrees}
          min_band_width_px: {type: number, minimum: 0.5, maximum: 16, description: narrower bands join the grazing band}
          min_pixels: {type: integer, minimum: 1, maximum: 10000, description: cells with fewer pixels are invalid}
      levels:
        type: array
        minItems: 1
        items: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1}
        description: decision levels (the contours); a cell stops when its interval excludes every level
      photons:
        type: integer
        minimum: 8
        maximum: 10000000000
        description: photons of a cell's first run
      max_photons:
        type: integer
        minimum: 8
        maximum: 10000000000
        description: cap on a cell's photons (>= photons); a cell still straddling a level there is marked undecided
  realisation:
    type: object
    additionalProperties: false
    required: [sims, theta_deg, mesh_seeds, chunks]
    description: the surface-realisation study (rule realisation) - one entry per scene on independent mesh seeds
    properties:
      sims:
        type: array
        items:
          type: string
        description: campaign scenes to study (each must be in campaign.sims)
      theta_deg:
        type: number
        minimum: 0
        exclusiveMaximum: 90
        description: incidence angle of the study, degrees
      mesh_seeds:
        type: array
        minItems: 2
        uniqueItems: true
        items:
          type: integer
          minimum: 0
        description: heightfield seeds (mesh.seed), one realisation each
      chunks:
        type: integer
        minimum: 1
        maximum: 1000
        description: chunks of simulate.photons_per_chunk photons per realisation (simulate.batches_per_chunk batches each)
  heitz:
    type: object
    additionalProperties: false
    required: [photons_per_chunk, chunks, mesh_factors, main_mesh_factor]
    properties:
      photons_per_chunk:
        type: integer
        minimum: 1
        maximum: 10000000000
      chunks:
        type: integer
        minimum: 2
        maximum: 10000
      mesh_factors:
        type: array
        minItems: 1
        uniqueItems: true
        items:
          type: number
          exclusiveMinimum: 0
          maximum: 8
        description: mesh-resolution factors of the convergence study (scene defaults x factor)
      main_mesh_factor:
        type: number
        exclusiveMinimum: 0
        description: the factor whose results form the comparison (one of mesh_factors)
      max_se:
        type: number
        exclusiveMinimum: 0
        default: 0.002
        description: standard errors above this are marked in the table (se_ok = false)
  resources:
    type: object
    additionalProperties: false
    properties:
      photons_per_second:
        type: number
        exclusiveMinimum: 0
        default: 3000
        description: conservative single-core throughput, for runtime requests
      fixed_runtime_min:
        type: number
        minimum: 0
        default: 5
      base_mem_mb:
        type: integer
        minimum: 100
        default: 1000
      mem_mb_per_mvertex:
        type: number
        minimum: 0
        default: 700
        description: extra memory per million mesh vertices (meshes + Embree BVH)
  render:
    type: object
    additionalProperties: false
    properties:
      exposure_percentile:
        type: number
        exclusiveMinimum: 0
        maximum: 100
        default: 99.5
        description: percentile of the polarised image's luminance that maps to white
  pbrdf:
    type: object
    additionalProperties: false
    required: [photons, incidence_angles, grid, seed, nonpol, mem_mb, runtime_min]
    description: the Mitsuba 3 measured_polarized tables of target pbrdf (workflow/rules/pbrdf.smk; simcore pbrdf, docs/pbrdf.md)
    properties:
      photons:
        type: integer
        minimum: 8
        maximum: 10000000000
        description: photons per incidence angle of a table (simcore pbrdf --photons), in 8 independent batches
      incidence_angles:
        type: integer
        minimum: 4
        maximum: 90
        description: incidence angles a table is filled from, at (j + 1/2) 90/K degrees (simcore pbrdf --incidence-angles)
      grid:
        type: array
        items: {type: integer, minimum: 3}
        minItems: 3
        maxItems: 3
        description: table nodes [n_phi_d (odd), n_theta_d, n_theta_h] (simcore pbrdf --grid); n_phi_d x n_theta_d x n_theta_h <= 312500 keeps a table under 100 MB
      seed:
        type: integer
        minimum: 0
        description: seed of the tables; a table's own seed is derived from it and the scene's name
      nonpol:
        type: boolean
        description: also write each simulation's non-polarised table ({scene}_nonpol.pbsdf, the same photon paths with polarisation ignored; simcore pbrdf --nonpol-out)
      mem_mb:
        type: integer
        minimum: 0
        description: memory of a table job beyond its simulation's (the resampling's arrays)
      runtime_min:
        type: number
        exclusiveMinimum: 0
        description: runtime request of a table job, minutes
