"""How well does a ``simcore pbrdf`` table agree with simcore in Mitsuba 3? (writes a table; not a test)

    python studies/pbrdf_validation.py [--md reports/pbrdf_validation.md]

Runs the checks of tests/test_pbrdf_mitsuba.py (the same table, reference runs, tolerances and
frame convention: see that file's docstring) and writes, per check, the measured agreement as
the largest and median ratio of |difference| to its tolerance (1 is the tolerance), with the
tolerance's parts.  ``--md`` heads the table with the commit it ran on (``git rev-parse HEAD``,
marked when this script, the test file or the simcore modules it imported differ from it), the
command and the run's wall and CPU time.  About a minute on 2 cores.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import test_pbrdf_mitsuba as v  # noqa: E402  (the checks and their settings)
from record import command_line, git_commit  # noqa: E402  (studies/record.py)


def report(table, eval_rows, albedo, fresnel, recip) -> list[str]:
    rec = table["record"]
    lines = [
        f"Table: {v.SCENE['layers'][0]} ({rec['layers'][0]}), {len(rec['incidence_deg'])} incidence angles "
        f"({', '.join(f'{t:g}' for t in rec['incidence_deg'])} deg) x {rec['options']['photons']} photons, "
        f"grid {'x'.join(map(str, rec['options']['grid']))}, sensor {rec['sensor_resolution']} px, "
        f"{rec['size_bytes'] / 1e6:.1f} MB, {rec['timing']['total_s']:.1f} s. Reference: simcore's sensor, "
        f"{v.REF_BATCHES} independent runs of {v.PHOTONS // v.REF_BATCHES} photons per angle.",
        "",
        "## Mitsuba's eval / cos θ against simcore's sensor (16 elements, 5 wavelengths, the lobe's pixels)",
        "",
        "| θ_i | filled? | pixels | t | max ratio | median ratio | worst element: diff / tol | "
        "median SE / peak M00 | median interp / peak M00 | control: wrong sign of s3, max ratio |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in eval_rows:
        filled = "yes" if r["theta_deg"] in v.FILLED_DEG else "no"
        lines.append(f"| {r['theta_deg']:g} | {filled} | {r['pixels']} (+{r['undefined_pixels']} undefined) | "
                     f"{r['t']:.2f} | {r['max_ratio']:.3f} | {r['median_ratio']:.3f} | {r['worst_element']}: "
                     f"{r['worst_diff']:.3g} / {r['worst_tol']:.3g} | {r['median_se_rel']:.2%} | {r['median_interp_rel']:.2%} | "
                     f"{r['control_max_ratio']:.1f} |")
    lines += ["", "## Directional albedo (540 nm): Mitsuba's importance sampling of the table against simcore's energy split", "",
              "| θ_i | Mitsuba ± SE | simcore ± SE | undefined-corner loss | interp | diff | tol | ratio |",
              "|---|---|---|---|---|---|---|---|"]
    for r in albedo:
        lines.append(f"| {r['theta_deg']:g} | {r['albedo_mitsuba']:.4f} ± {r['se_mitsuba']:.4f} | "
                     f"{r['albedo_simcore']:.4f} ± {r['se_simcore']:.4f} | {r['undefined_loss']:.4f} | {r['interp']:.4f} | "
                     f"{r['diff']:+.4f} | {r['tol']:.4f} | {r['ratio']:.3f} |")
    lines += ["", "## M/M00 at θ_h ≤ 0.5° against the Fresnel Mueller matrix", "",
              f"{fresnel['nodes']} nodes, θ_d up to {fresnel['theta_d_max_deg']:.0f}°; largest |difference| "
              f"{fresnel['max_abs_diff']:.4f}, median {fresnel['median_abs_diff']:.4f}; max ratio {fresnel['max_ratio']:.3f} "
              f"(worst {fresnel['worst_element']} at θ_d = {fresnel['worst_theta_d_deg']:.0f}°: {fresnel['worst_diff']:.4f} / "
              f"{fresnel['worst_tol']:.4f}); multiple-scattering fraction near the peak {fresnel['multi_fraction']:.2g}; "
              f"simcore's Fresnel matrix in Mitsuba's sign of s3 against Mitsuba's: {fresnel['simcore_vs_mitsuba_fresnel']:.1e}. "
              f"Control (the Fresnel matrix in simcore's sign of s3): max ratio {fresnel['control_max_ratio']:.1f}.",
              "", "## Reciprocity M(φ_d + π) = Q M(φ_d)ᵀ Q", "",
              f"{recip['nodes']} lobe nodes ({recip['comparisons']} elements): max ratio {recip['max_ratio']:.3f}, "
              f"median {recip['median_ratio']:.3f}; largest |difference| {recip['max_abs_diff_rel']:.2%} of the peak M00. "
              f"Control (without Q): max ratio {recip['control_max_ratio']:.1f}."]
    return lines


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--md", help="write the table as markdown here, headed by its commit and command")
    args = ap.parse_args(argv)
    t0, c0 = time.perf_counter(), time.process_time()
    mi = v.load_mitsuba()
    with tempfile.TemporaryDirectory() as tmp:
        table = v.make_table(Path(tmp))
        reference = v.make_reference()
        eval_rows = v.check_eval(mi, table, reference, v.FILLED_DEG) + v.check_eval(mi, table, reference, v.OTHER_DEG)
        albedo = v.check_albedo(mi, table, reference)
        fresnel = v.check_fresnel(mi, table, reference)
        recip = v.check_reciprocity(table)
        lines = report(table, eval_rows, albedo, fresnel, recip)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    text = "\n".join(lines) + "\n"
    print(text)
    if args.md:
        command = command_line([sys.argv[0], *(argv or sys.argv[1:])])
        head = (f"# A measured_polarized table in Mitsuba 3 against simcore (validation)\n\n"
                f"Written by `{command}` on commit {git_commit(__file__, 'tests/test_pbrdf_mitsuba.py')}: {wall:.0f} s wall, {cpu:.0f} CPU-s (main process). "
                f"Ratio = |difference| / tolerance, tolerance = t x combined standard error + the table's measured "
                f"interpolation error (tests/test_pbrdf_mitsuba.py; docs/pbrdf.md, section 5).\n\n")
        from simcore.io import write_text

        write_text(args.md, head + text)


if __name__ == "__main__":
    main()
