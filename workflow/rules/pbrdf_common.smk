# Settings and paths of the measured_polarized tables (workflow/rules/pbrdf.smk).

PBRDF = config["pbrdf"]
PBRDF_SIMS = sorted(CAMPAIGN)


def pbrdf_files(scene, mode="pol"):
    stem = f"{OUT}/pbrdf/{scene}" + ("" if mode == "pol" else "_nonpol")
    return [f"{stem}.pbsdf", f"{stem}.errors.npz", f"{stem}.json"]


def pbrdf_outputs():
    modes = ("pol", "nonpol") if PBRDF["nonpol"] else ("pol",)
    return [p for s in PBRDF_SIMS for m in modes for p in pbrdf_files(s, m)] + [f"{OUT}/pbrdf/tables.csv", f"{OUT}/pbrdf/tables.md"]


def _check_pbrdf_settings():
    """The pbrdf section as simcore pbrdf checks its options, before any job runs."""
    from simcore.errors import InputError
    from simcore.export.pbrdf_export import PbrdfOptions

    fields = {"--photons": "photons", "--incidence-angles": "incidence_angles", "--grid": "grid", "--seed": "seed"}
    try:
        PbrdfOptions(photons=int(PBRDF["photons"]), incidence_angles=int(PBRDF["incidence_angles"]),
                     grid=tuple(int(g) for g in PBRDF["grid"]), seed=int(PBRDF["seed"])).validate()
    except InputError as exc:
        _config_error(f"pbrdf.{fields.get(exc.field, exc.field)}", str(exc).split(": ", 1)[-1])


_check_pbrdf_settings()
