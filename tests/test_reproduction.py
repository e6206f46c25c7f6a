"""The committed reproduction report, ``docs/reproduction/``, is up to date and says what it must.

``amfc reproduce`` is run into a temporary directory and compared with the committed copy: the same
files, the same numbers in ``numbers.json`` (to a relative 1e-9: rounding is deterministic on one
machine but may move an ulp elsewhere), the same report text once its numbers are masked, and
SVG figures that parse as XML. Then the numbers are checked against docs/model.md §6 (to 3
significant digits), the claims' verdicts against §7, and every number printed in
``REPRODUCTION.md`` against ``numbers.json``, so the report holds nothing the command did not
compute.

The binary is ``$AMFC_BIN`` (``scripts/test.sh`` builds ``target/release/amfc`` and sets it), else
``target/release/amfc``; a debug build is too slow for this (about 2 minutes against 2 seconds),
so without a release binary the test fails and says how to build one. When the report is stale,
regenerate it with ``cargo build --release -p amfc-cli && target/release/amfc reproduce``.
"""

import json
import math
import os
import re
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
COMMITTED = ROOT / "docs" / "reproduction"
REGENERATE = "cargo build --release -p amfc-cli && target/release/amfc reproduce"
RTOL = float(os.environ.get("AMFC_REPRODUCTION_RTOL", "1e-9"))
ATOL = 1e-15


def amfc_bin():
    given = os.environ.get("AMFC_BIN")
    if given:
        assert Path(given).is_file(), f"AMFC_BIN={given} does not exist"
        return given
    release = ROOT / "target" / "release" / "amfc"
    assert release.is_file(), (
        "no release amfc binary: run `cargo build --release -p amfc-cli` (or scripts/test.sh), "
        "or set AMFC_BIN"
    )
    return str(release)


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduction")
    done = subprocess.run(
        [amfc_bin(), "reproduce", "--out-dir", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    assert "claims:" in done.stdout
    return out


def load(path):
    with open(path / "numbers.json") as f:
        return json.load(f)


@pytest.fixture(scope="module")
def numbers():
    return load(COMMITTED)


def test_the_same_files_are_written(fresh):
    assert COMMITTED.is_dir(), f"docs/reproduction is missing: run `{REGENERATE}`"
    committed = sorted(p.name for p in COMMITTED.iterdir())
    regenerated = sorted(p.name for p in fresh.iterdir())
    assert committed == regenerated, f"docs/reproduction is stale: run `{REGENERATE}`"


def differences(a, b, path="", out=None):
    """Paths where two JSON values differ beyond the tolerance."""
    out = [] if out is None else out
    if isinstance(a, dict) and isinstance(b, dict):
        if sorted(a) != sorted(b):
            out.append(f"{path}: keys {sorted(a)} != {sorted(b)}")
        for k in a:
            if k in b:
                differences(a[k], b[k], f"{path}.{k}", out)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            out.append(f"{path}: {len(a)} entries != {len(b)}")
        for i, (x, y) in enumerate(zip(a, b)):
            differences(x, y, f"{path}[{i}]", out)
    elif isinstance(a, bool) or isinstance(b, bool):
        if a is not b:
            out.append(f"{path}: {a} != {b}")
    elif isinstance(a, (int, float)) and isinstance(b, (int, float)):
        if not math.isclose(a, b, rel_tol=RTOL, abs_tol=ATOL):
            out.append(f"{path}: {a!r} != {b!r}")
    elif a != b:
        out.append(f"{path}: {a!r} != {b!r}")
    return out


def test_numbers_json_is_up_to_date(fresh, numbers):
    diff = differences(numbers, load(fresh))
    shown = "\n".join(diff[:20])
    assert not diff, (
        f"docs/reproduction/numbers.json is stale ({len(diff)} differences; run `{REGENERATE}`):\n{shown}"
    )


NUMBER = re.compile(r"(?<![\w.^])-?\d+(?:\.\d+)?(?:e-?\d+)?(?![\w(])")


def masked(text):
    return NUMBER.sub("#", text)


def test_the_report_text_is_up_to_date(fresh):
    committed = (COMMITTED / "REPRODUCTION.md").read_text()
    regenerated = (fresh / "REPRODUCTION.md").read_text()
    if committed == regenerated:
        return
    # Numbers may differ in a last digit across platforms; numbers.json checks them.
    a, b = masked(committed).splitlines(), masked(regenerated).splitlines()
    first = next((i for i, (x, y) in enumerate(zip(a, b)) if x != y), min(len(a), len(b)))
    assert a == b, (
        f"docs/reproduction/REPRODUCTION.md is stale (first difference at line {first + 1}); "
        f"run `{REGENERATE}`"
    )


def test_the_figures_are_svg(fresh):
    svgs = sorted(COMMITTED.glob("*.svg"))
    assert len(svgs) >= 9
    for path in svgs:
        root = ET.parse(path).getroot()
        assert root.tag.endswith("svg"), path.name
        assert int(root.get("width")) > 0 and int(root.get("height")) > 0, path.name
    report = (COMMITTED / "REPRODUCTION.md").read_text()
    for path in svgs:
        assert f"]({path.name})" in report, f"{path.name} is not linked from the report"


# docs/model.md §6: v(0.2), ss err %, rise ms, OS %, ISE(r-v), ISE(vm-v), sat, ripple %.
SECTION_6 = {
    ("fig4a", "model"): (0.0150000, 0.0000, 13.20, 3.8411, 1.4571e-06, None, None, None),
    ("fig4a", "amfc"): (0.0145649, 2.9008, 17.55, 0.0000, 1.6403e-06, 7.1941e-08, 0.05374, 0.0000),
    ("fig4a", "pid"): (0.0150000, 0.0002, 14.55, 0.2345, 9.0111e-07, 1.0525e-07, 0.10447, 0.0000),
    ("fig4b", "amfc"): (0.0145893, 2.7381, 13.65, 1.3345, 1.5154e-06, 3.0600e-08, 0.00000, 0.0000),
    ("fig4b", "pid"): (0.0080257, 39.8283, 3.10, 56.6253, 1.7176e-05, 1.7455e-05, 0.99900, 151.7255),
    ("fig4c", "amfc"): (0.0145365, 3.0897, 33.35, 0.0000, 2.1157e-06, 4.3001e-07, 0.14346, 0.0000),
    ("fig4c", "pid"): (0.0150089, -0.0593, 31.70, 0.1271, 1.5053e-06, 2.6597e-07, 0.21670, 0.0003),
    ("fig5", "amfc"): (0.0143249, 2.2449, 18.65, 0.2011, 1.7071e-06, 1.0401e-07, 0.06148, 4.2912),
    ("fig5", "pid"): (0.0149900, 0.0078, 17.00, 0.4270, 9.8722e-07, 8.4075e-08, 0.11297, 0.1512),
}
KEYS = [
    "final_velocity_m_per_s",
    "ss_error_pct",
    "rise_time_ms",
    "overshoot_pct",
    "ise",
    "ise_model",
    "saturated_fraction",
    "ripple_pct",
]
# The table's own resolution (its last printed digit), for values at or near zero.
RESOLUTION = [1e-7, 1e-4, 0.05, 1e-4, 1e-12, 1e-12, 1e-5, 1e-4]


def agree_to_3_significant_digits(got, want, resolution):
    if want == 0.0 or abs(want) < 100 * resolution:
        return abs(got - want) <= resolution
    scale = 10 ** (math.floor(math.log10(abs(want))) - 2)
    return abs(got - want) <= 0.5 * scale + resolution / 2


def test_numbers_agree_with_reconstruction_section_6(numbers):
    runs = {}
    for f in numbers["figures"]:
        for c in ("model", "amfc", "pid"):
            runs[(f["fig"], c)] = f[c]["metrics"]
    bad = []
    for (fig, controller), row in SECTION_6.items():
        got = runs[(fig, controller)]
        for key, want, resolution in zip(KEYS, row, RESOLUTION):
            if fig == "fig4b" and controller == "pid" and key not in ("saturated_fraction", "ripple_pct"):
                continue  # its limit cycle's phase at 0.2 s moves with rounding (§9)
            if want is None:
                assert got[key] is None, (fig, controller, key)
            elif not agree_to_3_significant_digits(got[key], want, resolution):
                bad.append(f"{fig} {controller} {key}: {got[key]} vs §6 {want}")
    assert not bad, "\n".join(bad)


def test_the_verdicts_follow_reconstruction_section_7(numbers):
    verdicts = {c["id"]: c["verdict"] for c in numbers["claims"]}
    matches = ["fig4a_lag", "fig4a_pid", "fig4b_amfc", "fig4b_pid", "fig4c_saturation",
               "slower_with_load", "fig5_amfc"]
    mismatches = ["fig4a_ss_error", "fig4c_pid_error", "fig5_pid", "table2_p", "table2_xi_b",
                  "reference"]
    for claim in matches:
        assert verdicts[claim] == "reproduced", claim
    for claim in mismatches:
        assert verdicts[claim] == "not_reproduced", claim
    s = numbers["summary"]
    assert s["claims"] == len(verdicts)
    assert s["reproduced"] + s["partly"] + s["not_reproduced"] == s["claims"]


def test_the_section_5_family_and_the_accuracy_check(numbers):
    f = numbers["pid_family"]
    assert f["sets"] == 405
    assert f["within_wide"] == 316 and f["within_wide_oscillating"] == 242
    assert f["fig5_ripple_above_amfc"] >= 1 and f["both_claims"] == 0
    t = numbers["tuning"]["rosenbrock"]
    assert abs(t["ise"] / 9.011e-7 - 1) < 0.005
    assert (t["evaluations"], t["stages"]) == (259, 7)
    acc = {(a["fig"], a["controller"]): a for a in numbers["accuracy"]}
    assert all(a["substeps_max_dv_m_per_s"] < 1e-7 for a in acc.values())
    assert 1e-6 < acc[("fig4a", "amfc")]["held_max_dv_m_per_s"] < 1e-5
    assert acc[("fig4b", "pid")]["held_max_dv_m_per_s"] > 0.01


# Numbers the prose states that are not results: the paper's step and the metric windows of
# docs/model.md §9, and references (eqns, sections, figures, tables).
PROSE = [
    r"\b[Ee]qns? \d+(?:-\d+)?(?:, \d+)*(?: and \d+)?",
    r"[Ee]qn-\d+",
    r"§\d+(?:\.\d+)?",
    r"Fig\. \d(?:\(\w\))?(?:-\(\w\))?(?:, \d\(\w\))?",
    r"\b4\(d\)",
    r"Table \d",
    r"docs/model\.md §\d",
    r"\b50 us\b",
    r"last (?:20|50|100) ms",
    r"10-90 %",
    r"\b2 pi\b",
    r"^#+ [\d.]+",
    r"4th-order",
    r"\b1988\b",
]


def json_numbers(value, out):
    if isinstance(value, bool):
        return out
    if isinstance(value, (int, float)):
        out.append(float(value))
    elif isinstance(value, dict):
        for v in value.values():
            json_numbers(v, out)
    elif isinstance(value, list):
        for v in value:
            json_numbers(v, out)
    return out


def rounds_to(token, values):
    """True when some value, printed with the token's digits, gives the token."""
    t = float(token)
    mantissa = token.lstrip("-").split("e")[0]
    exponent = int(token.split("e")[1]) if "e" in token else 0
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    half = 0.5 * 10 ** (exponent - decimals) * (1 + 1e-9)
    for v in values:
        for candidate in (v, v * 100):
            if abs(candidate - t) <= half or abs(abs(candidate) - abs(t)) <= half and t == 0:
                return True
    return False


def test_every_number_in_the_report_is_computed(numbers):
    values = json_numbers(numbers, [])
    text = (COMMITTED / "REPRODUCTION.md").read_text()
    for pattern in PROSE:
        text = re.sub(pattern, " ", text, flags=re.MULTILINE)
    missing = sorted(
        {t for t in NUMBER.findall(text) if not (t.isdigit() and int(t) <= 20) and not rounds_to(t, values)}
    )
    assert not missing, f"numbers in REPRODUCTION.md that numbers.json does not hold: {missing[:40]}"
