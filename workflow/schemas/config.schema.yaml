$schema: "https://json-schema.org/draft/2020-12/schema"
description: >
  Campaign configuration (a profile from configs/campaign/<profile>.yaml, deep-merged with
  any --config values). Validated at workflow start by snakemake.utils.validate.
type: object
additionalProperties: false
required: [profile, outdir, simulate, mesh, sensor, campaign, analysis, targets, realisation, heitz, resources, render]
properties:
  profile:
    type: string
    pattern: "^[A-Za-z0-9_-]+$"
    description: name of the profile file in configs/campaign (without .yaml)
  description:
    type: string
  outdir:
    type: string
    minLength: 1
    description: folder that receives every generated file of this profile
  simulate:
    type: object
    additionalProperties: false
    required: [photons_per_chunk, chunk_photons]
    properties:
      photons_per_chunk:
        type: integer
        minimum: 8
        maximum: 10000000000
        description: photons launched by one campaign simulate job (one chunk); a multiple of 8 x chunk_photons
      chunk_photons:
        type: integer
        minimum: 1
        maximum: 10000000000
        description: photons per seeded sub-chunk of a run; a chunk's 8 batches are its sub-chunks modulo 8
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
    required: [initial_chunks, max_chunks, rounds, round_photons]
    description: what counts as an answer per entry, and the adaptive allocation (docs/statistics.md)
    properties:
      confidence:
        type: number
        exclusiveMinimum: 0.5
        exclusiveMaximum: 1
        default: 0.95
        description: two-sided confidence of every interval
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
      initial_chunks:
        type: integer
        minimum: 1
        maximum: 10000
        description: chunks of every entry in round 1 (8 batches each; >= 2 recommended)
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
      round_photons:
        type: integer
        minimum: 1
        maximum: 1000000000000
        description: photons an adaptive round may add over all entries (granted cheapest answer first)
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
        description: chunks of simulate.photons_per_chunk photons per realisation (8 batches each)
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
