"""The virtual ellipsometer (paper §4.3-4.4).

* :mod:`simcore.ellipsometry.instrument` - the instrument: arm angles, acceptance cones, input
  states, the analyser, binning exit photons into detector cones, AOP / DOLP, and the
  comparison with measured data.  Pure numpy, no tracing.
* :mod:`simcore.ellipsometry.runner` - the runs: one Mueller simulation per incidence angle of
  a sandpaper mesh or a scene file, through the engine (:mod:`simcore.engine`), into an
  instrument's :class:`~simcore.ellipsometry.instrument.Measurement`.
"""

from .instrument import (
    ANALYSER_DEG,
    INPUT_AOP_DEG,
    INPUT_LABELS,
    INPUT_STATES,
    MEASURED_REQUIRED,
    S_AXIS,
    Instrument,
    Measurement,
    analyser_readings,
    analyser_row,
    aop_branch,
    aop_deg,
    aop_difference,
    aop_paper_deg,
    bin_photons,
    compare,
    detector_axis,
    dolp,
    measurement_from_sums,
    mueller_from_sensor,
    read_measured_csv,
    stokes_from_readings,
)
from .runner import (
    COUNT_KEY,
    DETECTOR_KEY,
    EllipsometerDetector,
    batch_seed,
    default_workers,
    gold_setup,
    load_measurement,
    mesh_stack,
    run_sandpaper,
    run_scene_ellipsometer,
    save_measurement,
    trace_batches,
    with_detector,
)

__all__ = [
    "ANALYSER_DEG", "INPUT_AOP_DEG", "INPUT_LABELS", "INPUT_STATES", "MEASURED_REQUIRED", "S_AXIS",
    "Instrument", "Measurement", "analyser_readings", "analyser_row", "aop_branch", "aop_deg",
    "aop_difference", "aop_paper_deg", "bin_photons", "compare", "detector_axis", "dolp",
    "measurement_from_sums", "mueller_from_sensor", "read_measured_csv", "stokes_from_readings",
    "COUNT_KEY", "DETECTOR_KEY", "EllipsometerDetector", "batch_seed", "default_workers", "gold_setup",
    "load_measurement", "mesh_stack", "run_sandpaper", "run_scene_ellipsometer", "save_measurement",
    "trace_batches", "with_detector",
]
