"""The design document the code cites exists and states the run-status criteria the code applies.

The docs speak of the software, not of how they were written.
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DESIGN = ROOT / "docs" / "design.md"


ISSUE_CITATION = re.compile(r"\bissues? *#? *\d+|\bthe issue\b|\bthe issue's", re.I)
"""A citation of the tracker ("issue 12", "the issue's case") instead of what the code does."""


def test_code_and_benchmarks_cite_no_issue():
    this = Path(__file__).resolve()
    files = [*(ROOT / "src").rglob("*.py"), *(ROOT / "benchmarks").rglob("*.py")]
    files += [*(ROOT / "benchmarks" / "results").glob("*.md"), *(ROOT / "tests").glob("*.py")]
    for f in files:
        if f.resolve() == this:
            continue
        for i, line in enumerate(f.read_text().splitlines(), 1):
            assert not ISSUE_CITATION.search(line), f"{f.relative_to(ROOT)}:{i}: {line.strip()}"


def test_code_cites_the_design_document_in_the_repository():
    assert DESIGN.is_file()
    text = DESIGN.read_text()
    cited = set()
    for f in (ROOT / "src").rglob("*"):
        if f.suffix in (".py", ".toml") and f.is_file():
            body = f.read_text()
            assert not re.search(r"(?<!docs/)DESIGN\.md", body), f  # the old, absent file
            cited |= {int(n) for n in re.findall(r"docs/design\.md, sections? (\d+)", body)}
    assert cited, "the code cites docs/design.md"
    for n in cited | {1, 2, 4, 9, 10}:  # conventions, plant, laws, vehicle, run status
        assert re.search(rf"^## {n}\. ", text, re.M), f"docs/design.md has no section {n}"


def test_design_document_states_the_criteria_the_code_applies():
    from quadctl.sim.assess import DEFAULT_CRITERIA as c

    status = DESIGN.read_text().split("## 10. Run status", 1)[1]
    for value in (
        f"beyond {c.attitude_envelope_deg:g}°",
        f"beyond {c.position_envelope_m:g} m",
        f"beyond {c.tilt_limit_deg:g}° for more than {c.tilt_hold_s:g} s",
        f"more than {c.yaw_rotation_deg:g}°",
        f"vertical error beyond {c.altitude_envelope_m:g} m",
        f"saturated more than {c.saturated_fraction:.0%} of the time",
        f"above {c.saturated_error_deg:g}° / {c.saturated_error_m:g} m",
        f"{c.growth_windows} windows of at least {c.growth_min_window_s:g} s",
        f"grows more than {c.growth_ratio:g} ×",
        f"≥ {c.growth_rank:g}",
        f"last swing above {c.growth_floor_axis_deg:g}°",
        f"{c.growth_floor_deg:g}° / {c.growth_floor_m:g} m",
        f"{c.settle_floor_deg:g}° / {c.settle_floor_m:g} m",
        f"{c.decay_ratio:g} × the largest",
        f"at least {c.periodic_fraction:.0%} of the error's variance",
    ):
        assert value in status, value


def test_docs_are_written_for_a_user():
    # remarks about where and how a page was written (an accelerator "not lent to this task")
    # instead of the machine, the date and the command of its figures
    banned = re.compile(
        r"this task|lent (to|an)|accelerator was|device status|engineers?\b|\bsessions?\b|"
        + ISSUE_CITATION.pattern,
        re.I,
    )
    for f in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for i, line in enumerate(f.read_text().splitlines(), 1):
            assert not banned.search(line), f"{f.name}:{i}: {line.strip()}"
    for name in ("peers.md", "benchmarks.md", "tuning.md"):
        text = (ROOT / "docs" / name).read_text()
        assert re.search(r"2026-\d\d-\d\d", text) and "2-core" in text, (
            name
        )  # date and machine stated
