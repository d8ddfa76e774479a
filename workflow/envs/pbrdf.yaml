# Software of the pbrdf rules (`snakemake --use-conda`): the simcore environment and Mitsuba 3,
# whose TensorFile writer writes the measured_polarized tables.
channels:
  - conda-forge
dependencies:
  - python=3.11
  - numpy>=1.26
  - scipy
  - numba
  - pandas>=2
  - matplotlib>=3.8
  - pyyaml>=6
  - tqdm
  - pip
  - pip:
      - OpenEXR>=3.3
      - embreex>=4.3
      - trimesh>=4
      - refractiveindex>=1.3
      - mitsuba>=3.5
      - -e ../..   # the simcore package of this repository (path relative to this file)
