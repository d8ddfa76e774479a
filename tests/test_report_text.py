"""The report's text follows the preset.

``workflow/report/workflow.rst`` (the report's front page) and the captions
``workflow/report/*.rst`` are Jinja templates that Snakemake renders with ``snakemake.config``
(the front page also with ``categories``, the report's categories). Each preset of
``configs/campaign/*.yaml`` is loaded the way ``workflow/rules/common.smk`` loads it (the preset
file, deep-merged with --config values, here none, then validated, which fills the schema's
defaults), every template is rendered with it as Snakemake does, and the text must state that
preset's values; the front page's sections must be the categories of the ``report(...)`` calls
in ``workflow/rules/*.smk``, each numbered once.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest
import yaml

from needs import require_module

REPO = Path(__file__).resolve().parents[1]
PRESET_DIR = REPO / "configs" / "campaign"
REPORT_DIR = REPO / "workflow" / "report"
RULE_DIR = REPO / "workflow" / "rules"
SCHEMA = REPO / "workflow" / "schemas" / "config.schema.yaml"
PRESETS = sorted(p.stem for p in PRESET_DIR.glob("*.yaml"))
CAPTIONS = sorted(p.name for p in REPORT_DIR.glob("*.rst") if p.name != "workflow.rst")
# the wildcards of the captions that use them (ellipsometry_figure, scatmech_maps)
WILDCARDS = SimpleNamespace(esurface="sandpaper", theta="45", scmcase="silver400_t40", scene="sim01")


def preset(name: str) -> dict:
    """The preset as the workflow sees it (workflow/rules/common.smk, without --config values)."""
    validate = require_module("snakemake.utils").validate
    sys.path.insert(0, str(REPO / "workflow" / "scripts"))
    try:
        import wfcommon
    finally:
        sys.path.remove(str(REPO / "workflow" / "scripts"))
    cfg = wfcommon.deep_merge(yaml.safe_load((PRESET_DIR / f"{name}.yaml").read_text()) or {}, {})
    cfg["preset"] = name
    validate(cfg, str(SCHEMA))  # fills the schema's defaults, as the workflow's validate() does
    return cfg


def rule_categories() -> list[str]:
    """Every category= of a report(...) in workflow/rules/*.smk (not subcategory=)."""
    found = set()
    for path in sorted(RULE_DIR.glob("*.smk")):
        found |= set(re.findall(r'(?<![A-Za-z_])category\s*=\s*"([^"]*)"', path.read_text()))
    return sorted(found)


def render(name: str, cfg: dict, categories=()) -> str:
    """A template rendered as Snakemake's report renders it, with undefined names an error."""
    jinja2 = require_module("jinja2")
    category = require_module("snakemake.report").Category
    env = jinja2.Environment(trim_blocks=True, lstrip_blocks=True, undefined=jinja2.StrictUndefined)
    snakemake = SimpleNamespace(config=cfg, wildcards=WILDCARDS)
    cats = {category(name=c): {} for c in categories}
    return env.from_string((REPORT_DIR / name).read_text()).render(snakemake=snakemake, categories=cats, files=[])


def flat(text: str) -> str:
    return " ".join(text.split())


def num(x) -> str:
    return f"{int(x):,}".replace(",", " ")


def pct(x) -> str:
    return f"{100 * float(x):g} %"


def count(n, one, many) -> str:
    return f"{n} {one if n == 1 else many}"


def listed(words) -> str:
    words = list(words)
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " and " + words[-1]


def front(name: str) -> str:
    return flat(render("workflow.rst", preset(name), rule_categories()))


# ------------------------------------------------------------------------------ the front page
@pytest.mark.parametrize("name", PRESETS)
def test_front_page_states_the_preset(name):
    cfg = preset(name)
    text = front(name)
    sim, t, a, h = cfg["simulate"], cfg["targets"], cfg["analysis"], cfg["heitz"]
    ppc, batches = int(sim["photons_per_chunk"]), int(sim["batches_per_chunk"])
    entries = sum(len(v) for v in cfg["campaign"]["sims"].values())
    heitz_photons = int(h["photons_per_chunk"]) * int(h["chunks"])
    expected = [
        f"Preset ``{name}``: {flat(cfg['description'])}.",
        f"{count(entries, 'entry', 'entries')} (simulation × incidence angle) over "
        f"{count(len(cfg['campaign']['sims']), 'simulation', 'simulations')}",
        f"a sensor of {cfg['sensor']['resolution']}² pixels",
        f"chunks of {num(ppc)} photons ({batches} independent {'batch' if batches == 1 else 'batches'} "
        f"of {num(ppc // batches)} photons each)",
        f"{count(t['initial_chunks'], 'chunk', 'chunks')} in round 1",
        f"the {pct(t['confidence'])} interval of its max ADM over the true lobe (the lobe mask's uncertainty included, "
        f"the confidence spent over the {count(t['rounds'], 'look', 'looks')} at which it may stop)",
        "*threshold* when its photon cap came first while a cell on the lobe threshold could change the answer",
        f"within ±{pct(t['rel_half_width'])} of the value",
        f"upper end is below {pct(t['decision_level'])}",
        f"Headline lobe threshold {pct(a['headline'])} of the maximum",
        f"the verdict is also given at {listed(pct(x) for x in a['thresholds'])}",
        f"analysis cells of {a['cells']['dtheta_deg']:g}° in θ_o and φ_o",
        f"{count(h['chunks'], 'chunk', 'chunks')} × {num(h['photons_per_chunk'])} = {num(heitz_photons)} photons per entry",
        f"= {(0.25 / heitz_photons) ** 0.5:.2g}, limit {h['max_se']:g})",
        f"at mesh factors {listed(f'{float(f):g}' for f in h['mesh_factors'])}.",
        "reports/provenance.json",
    ]
    if cfg["mesh"]["resolution"] is None:
        expected.append("on the scenes' own meshes")
    else:
        expected.append(f"on meshes of {cfg['mesh']['resolution']} vertices per edge")
    if int(t["rounds"]) > 1:
        expected += [f"up to {count(t['max_chunks'], 'chunk', 'chunks')} ({num(ppc * int(t['max_chunks']))} photons), "
                     f"over {count(t['rounds'], 'round', 'rounds')}",
                     f"at most {num(t['entry_round_cpu_s'])} modelled CPU-s per adaptive round and entry"]
    missing = [e for e in expected if e not in text]
    assert not missing, f"preset {name}: the front page does not state {missing}:\n{text}"


@pytest.mark.parametrize("name", PRESETS)
def test_front_page_plurals(name):
    text = front(name)
    wrong = re.findall(r"(?<![\d.,])1 (?:chunks|rounds|batches|entries|simulations)\b", text)
    assert not wrong, f"preset {name}: {wrong}"


def test_front_page_plurals_for_one():
    """One chunk, one round, one simulation, one Heitz chunk: singular throughout."""
    cfg = preset("smoke")
    cfg["targets"].update(initial_chunks=1, max_chunks=1, rounds=1)
    cfg["campaign"]["sims"] = {"sim01": [50]}
    cfg["heitz"]["chunks"] = 1
    text = flat(render("workflow.rst", cfg, rule_categories()))
    for phrase in ["1 entry (simulation × incidence angle) over 1 simulation", "1 chunk in round 1, the only round.",
                   "1 chunk × "]:
        assert phrase in text, (phrase, text)
    assert not re.findall(r"(?<![\d.,])1 (?:chunks|rounds|entries|simulations)\b", text), text


@pytest.mark.parametrize("name", PRESETS)
def test_description_states_no_numbers(name):
    """The one-line description is prose: the numbers (and never measured run times) come from the
    preset's values through the templates; measured times are in reports/provenance.json."""
    desc = preset(name)["description"]
    assert not re.search(r"\d", desc), f"preset {name}: description states numbers: {desc!r}"


def _template_literals(source: str) -> list[str]:
    """Numbers typed into a template: outside {{ }} expressions, and inside the strings of {% %} tags
    (format strings excepted)."""
    found = []
    for tag in re.findall(r"\{%.*?%\}", source, flags=re.S):
        for s in re.findall(r'"([^"]*)"', tag):
            if not s.startswith(("%", "{")):
                found += re.findall(r"\d+(?:[.\-]\d+)*", s)
    text = re.sub(r"\{\{.*?\}\}|\{%.*?%\}|\{#.*?#\}", " ", source, flags=re.S)
    return found + re.findall(r"\d+(?:[.\-]\d+)*", text)


def test_front_page_types_no_preset_numbers():
    """Every number the front page states comes from snakemake.config, except the paper's
    references (year, tables, figures, sections), Heitz 2016, "round 1" and the binomial bound 0.25."""
    allowed = {"2017", "2016", "1", "0.25", "3-4", "10", "12", "11", "4.3-4.4"}
    typed = _template_literals((REPORT_DIR / "workflow.rst").read_text())
    assert set(typed) <= allowed, f"numbers typed into workflow/report/workflow.rst: {sorted(set(typed) - allowed)}"


# ------------------------------------------------------------------------------ the sections
def test_rule_categories_are_numbered_once():
    cats = rule_categories()
    assert cats, "no report(..., category=...) found in workflow/rules/*.smk"
    numbers = {}
    for c in cats:
        m = re.fullmatch(r"(\d+)\. (\S.*)", c)
        assert m, f"category {c!r} is not 'N. Name'"
        numbers.setdefault(int(m.group(1)), []).append(c)
    twice = {n: names for n, names in numbers.items() if len(names) > 1}
    assert not twice, f"section numbers used by more than one category: {twice}"
    assert sorted(numbers) == list(range(len(numbers))), f"section numbers not 0..{len(numbers) - 1}: {sorted(numbers)}"


@pytest.mark.parametrize("name", PRESETS)
def test_front_page_lists_the_rule_categories(name):
    cats = rule_categories()
    raw = render("workflow.rst", preset(name), cats)
    items = re.findall(r"^\* `([^`]+)`_(.*)$", raw, flags=re.M)
    listed_names = [n for n, _ in items]
    assert listed_names == cats, f"front page sections {listed_names} != rule categories {cats}"
    numbers = [n.split(".", 1)[0] for n in listed_names]
    assert len(numbers) == len(set(numbers)), f"section numbers repeated on the front page: {numbers}"
    bare = [n for n, rest in items if not rest.strip().startswith("(")]
    assert not bare, f"front page sections without a description: {bare}"
    # outside the generated list no section is named with a number of its own
    outside = re.sub(r"^\* `[^`]+`_.*$", "", raw, flags=re.M)
    assert not re.search(r"\*\*\d+\. ", outside), outside


def test_front_page_lists_only_present_categories():
    """A report of part of the workflow lists the categories it has; without any, no section list."""
    cfg = preset("smoke")
    some = rule_categories()[:2]
    assert re.findall(r"^\* `([^`]+)`_", render("workflow.rst", cfg, some), flags=re.M) == some
    assert "Sections:" not in render("workflow.rst", cfg, [])


# ------------------------------------------------------------------------------ the captions
@pytest.mark.parametrize("name", PRESETS)
@pytest.mark.parametrize("caption", CAPTIONS)
def test_caption_renders(name, caption):
    render(caption, preset(name))


def _caption_expectations(cfg: dict) -> dict[str, list[str]]:
    t, a, acc, dm, scm = cfg["targets"], cfg["analysis"], cfg["accuracy"], cfg["decision_map"], cfg["scatmech"]
    ppc = int(cfg["simulate"]["photons_per_chunk"])
    real = cfg["realisation"]
    levels = listed(pct(x) for x in dm["levels"])
    return {
        "summary.rst": [f"with its {pct(t['confidence'])} interval"],
        "summary_table.rst": [f"over the {pct(a['headline'])} lobe", f"{pct(t['confidence'])} interval"],
        "threshold_dependence.rst": [f"from {pct(min(a['curve_thresholds']))} to {pct(max(a['curve_thresholds']))}",
                                     f"jointly valid {pct(t['confidence'])} band", f"The headline uses {pct(a['headline'])}."],
        "verdict.rst": [f"at the {listed(f'{100 * x:g}' for x in a['thresholds'])} % lobe thresholds"],
        "cost.rst": [f"target (±{pct(t['rel_half_width'])})"],
        "realisation.rst": [f"({listed(real['sims'])} at {float(real['theta_deg']):g}°)",
                            f"mesh seeds {', '.join(str(s) for s in real['mesh_seeds'])}",
                            f"the same {num(int(real['chunks']) * ppc)} photons", f"the {pct(t['confidence'])} interval"],
        "accuracy.rst": [listed(f"{s} at {float(th):g}°" for s, th in acc["cases"].items()),
                         f"photon budget of an entry ({num(ppc * int(t['initial_chunks']))} photons)"],
        "planner.rst": [f"(``accuracy.tolerances``, {listed(pct(x) for x in acc['tolerances'])})",
                        f"({num(acc['fast_max_photons'])} photons)", f"over the {pct(a['headline'])} lobe",
                        f"simultaneous {pct(t['confidence'])} interval"],
        "decision_map.rst": [f"over the {pct(a['headline'])} lobe", f"Contours at {levels} (``decision_map.levels``)",
                             f"``decision_map.max_photons``, {num(dm['max_photons'])} photons"],
        "smith_compare.rst": [f"``smith.max_photons``, {num(cfg['smith']['max_photons'])} photons", f"against {levels}"],
        "smith_scatter.rst": [f"the {levels} levels", f"({cfg['smith']['bootstrap']} resamples"],
        "render.rst": [f"{float(cfg['render']['exposure_percentile']):g}th percentile"],
        "skip_savings.rst": [f"at {float(acc['theta_deg']):g}° with the same seed and photon count ({num(acc['skip_photons'])})"],
        "ellipsometry_figure.rst": [f"{float(cfg['ellipsometry']['wavelength_nm']):g} nm"],
        "ellipsometry_overview.rst": ["at incidence " + listed(f"{float(x):g}°" for x in cfg["ellipsometry"]["thetas"])],
        "scatmech_maps.rst": [f"m00 > {pct(scm['lobe_fraction'])}"],
        "scatmech_table.rst": [f"m00 > {pct(scm['lobe_fraction'])} of its maximum, on "
                               f"{int(scm['sensor']) // int(scm['rebin'])}² cells of a {scm['sensor']}² sensor",
                               f"this run, preset ``{cfg['preset']}``: {scm['meshes']} realisations × {num(scm['photons'])} photons"],
        "scatmech_shadowing.rst": [f"this run, preset ``{cfg['preset']}``: {scm['meshes']} realisations × {num(scm['photons'])} photons"],
    }


@pytest.mark.parametrize("name", PRESETS)
def test_captions_state_the_preset(name):
    cfg = preset(name)
    missing = {}
    for caption, phrases in _caption_expectations(cfg).items():
        text = flat(render(caption, cfg))
        lost = [p for p in phrases if p not in text]
        if lost:
            missing[caption] = lost
    assert not missing, f"preset {name}: captions do not state {missing}"


_SUPERSCRIPT = str.maketrans("⁰¹²³⁴⁵⁶⁷⁸⁹⁻", "0123456789-")


def test_quoted_default_results_match_the_default_preset():
    """The SCATMECH captions quote results measured on the default preset with its settings
    ("N realisations × m·10ᵏ photons"): those settings must be the default preset's."""
    scm = preset("default")["scatmech"]
    for caption in ("scatmech_table.rst", "scatmech_shadowing.rst"):
        text = (REPORT_DIR / caption).read_text()
        quoted = re.findall(r"default preset, (\d+) realisations × (\d+(?:\.\d+)?)·10([⁰¹²³⁴⁵⁶⁷⁸⁹⁻]+) photons", text)
        assert quoted, f"{caption}: no quoted default-preset settings found"
        for meshes, mantissa, exponent in quoted:
            photons = float(mantissa) * 10 ** int(exponent.translate(_SUPERSCRIPT))
            assert (int(meshes), photons) == (int(scm["meshes"]), float(scm["photons"])), (caption, meshes, photons)


@pytest.mark.parametrize("name", PRESETS)
def test_rendered_text_is_clean_rst(name):
    """Rendered for the preset, the front page (with a link target per category, as Snakemake
    appends them) and every caption are reStructuredText without warnings."""
    publish_parts = require_module("docutils.core").publish_parts
    writer_class = require_module("docutils.writers").get_writer_class("html")
    cfg, cats = preset(name), rule_categories()
    links = "\n\n" + "\n".join(f".. _{c}: javascript:app.showCategory('{c}')" for c in cats) + "\n"
    texts = {"workflow.rst": render("workflow.rst", cfg, cats) + links}
    texts.update({caption: render(caption, cfg) for caption in CAPTIONS})
    for caption, text in texts.items():
        try:
            publish_parts(text, writer=writer_class(), settings_overrides={"halt_level": 2, "report_level": 5})
        except Exception as exc:  # docutils raises SystemMessage at a warning
            pytest.fail(f"preset {name}: {caption}: {exc}")
