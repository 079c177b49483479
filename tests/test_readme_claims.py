"""What README.md says holds: its status names, the files a run writes, its examples, its times.

Each test reads the claim out of README.md itself, so a README edit that drifts from the
software fails here, and so does a change to the software that the README does not follow.
"""

from __future__ import annotations

import contextlib
import io
import re
import shlex
from pathlib import Path

import pytest

from quadctl.cli import main as cli_main
from quadctl.core.status import Status

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()
SHORT_DURATION_S = 0.2  # a whole number of 5 ms log periods


def _paragraph(starting: str) -> str:
    """Return the README paragraph (up to the next blank line) beginning with ``starting``."""
    i = README.index(starting)
    j = README.find("\n\n", i)
    return README[i : j if j >= 0 else len(README)]


def _files_named(text: str) -> set[str]:
    return set(re.findall(r"`([\w-]+\.(?:npz|csv|json|png|html|mcap|toml))`", text))


def _using_it_commands() -> list[list[str]]:
    """Return every ``quadctl ...`` line of the README's "Using it" block, comments removed."""
    block = README.split("## Using it", 1)[1]
    fence = re.search(r"```bash\n(.*?)```", block, re.S)
    assert fence, "README's 'Using it' section has no bash block"
    lines = [shlex.split(line, comments=True) for line in fence.group(1).splitlines()]
    commands = [words[1:] for words in lines if words and words[0] == "quadctl"]
    assert len(commands) >= 5, commands
    return commands


def _with_option(argv: list[str], option: str, value: str) -> list[str]:
    """Return ``argv`` with ``option`` set to ``value`` (replaced if given, else appended)."""
    if option in argv:
        i = argv.index(option)
        return [*argv[: i + 1], value, *argv[i + 2 :]]
    return [*argv, option, value]


def _has_option(command: str, option: str) -> bool:
    """Tell whether ``quadctl COMMAND --help`` lists ``option``."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.suppress(SystemExit):
        cli_main([command, "--help"])
    return option in out.getvalue()


def test_readme_lists_exactly_the_status_names_of_the_enum():
    sentence = re.search(r"the run status \((.*?)\)\.", README, re.S)
    assert sentence, "README does not list the run statuses"
    listed = re.findall(r"`([a-z_]+)`", sentence.group(1))
    assert sorted(listed) == sorted(s.name.lower() for s in Status)
    assert len(listed) == len(set(listed))


@pytest.mark.slow
def test_simulate_writes_the_files_the_readme_names(tmp_path, capsys):
    text = _paragraph("Each `quadctl simulate` run writes")
    claimed = _files_named(text.split("A campaign stores each run", 1)[0])
    assert {"log.npz", "metrics.json", "log.mcap"} <= claimed
    out = tmp_path / "hover"
    argv = ["simulate", "--scenario", "hover", "--duration", str(SHORT_DURATION_S)]
    assert cli_main([*argv, "--mcap", "--out", str(out)]) == 0
    assert {p.name for p in out.iterdir()} == claimed  # a position scenario with --mcap


@pytest.mark.slow
def test_a_campaign_run_stores_the_files_the_readme_names(tmp_path, capsys):
    text = _paragraph("Each `quadctl simulate` run writes")
    claimed = _files_named(text.split("A campaign stores each run", 1)[1])
    assert {"result.npz", "metrics.json", "plots.png"} <= claimed
    spec = tmp_path / "tiny.toml"
    spec.write_text(
        'name = "tiny"\nvehicle = "flyart"\n[[controllers]]\nname = "pid"\n'
        f'[[scenarios]]\nid = "hover"\nscenario = "hover"\nduration_s = {SHORT_DURATION_S}\n'
    )
    out = tmp_path / "campaign"
    assert cli_main(["campaign", str(spec), "--no-progress", "--out", str(out)]) == 0
    runs = [d for d in (out / "runs").iterdir() if d.is_dir()]
    assert len(runs) == 1
    assert {p.name for p in runs[0].iterdir()} == claimed


@pytest.mark.slow
@pytest.mark.parametrize(
    "argv", _using_it_commands(), ids=lambda a: " ".join(a[:3]).replace("/", "_")
)
def test_readme_example_runs(argv, tmp_path, capsys):
    """Each example as written, flown short (`--duration`) and into a temporary `--out`.

    `campaign` has no duration: its line is parsed by the CLI and the named campaign is
    loaded and checked (its runs take minutes; tests/test_campaign.py flies campaigns).
    """
    argv, command = list(argv), argv[0]
    if command == "campaign":
        from quadctl.campaigns.spec import load_campaign
        from quadctl.cli.main import build_parser

        args = build_parser().parse_args(argv)
        assert load_campaign(args.campaign).runs
        return
    if command == "simulate":
        argv = _with_option(argv, "--duration", str(SHORT_DURATION_S))
    if _has_option(command, "--out"):
        argv = _with_option(argv, "--out", str(tmp_path / "out"))
    for i, word in enumerate(argv):  # repository files the example names, from any folder
        if word.startswith("examples/"):
            assert (ROOT / word).is_file(), word
            argv[i] = str(ROOT / word)
    assert cli_main(argv) == 0, argv
    printed = capsys.readouterr().out
    if command == "simulate" and "--gains" not in argv and "--vehicle" not in argv:
        controller = argv[argv.index("--controller") + 1] if "--controller" in argv else None
        assert f"gains {controller or 'backstepping'}-tuned" in printed  # the README's default


def test_the_readme_gains_example_file_is_shipped_and_loads():
    from quadctl.controllers.gains import load_gains

    names = re.findall(r"--gains (examples/\S+\.toml)", README)
    assert names, "README has no gains-file example"
    for name in names:
        text = (ROOT / name).read_text()
        controller = re.search(r'^controller = "([\w-]+)"', text, re.M).group(1)
        assert load_gains(controller, ROOT / name) is not None


def test_readme_times_are_those_of_the_records_it_links():
    para = _paragraph("Set up and run the main job")
    records = re.findall(r"`(benchmarks/results/[\w.-]+\.md)`", para)
    assert records, "README quotes campaign times without a record"
    texts = [(ROOT / r).read_text() for r in records]
    times = re.findall(r"\b(\d+ min \d+ s|\d+(?:\.\d+)? s)\b", para)
    assert times, para
    for t in times:
        assert any(t in text for text in texts), f"README's {t} is in none of {records}"
    assert "2-core" in para and all("2-core" in text for text in texts)


def test_every_record_the_docs_link_exists():
    for f in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for name in re.findall(r"benchmarks/results/(\d{4}-\d\d-\d\d-[\w.-]+)", f.read_text()):
            assert (ROOT / "benchmarks" / "results" / name).is_file(), f"{f.name}: {name}"


def test_every_record_states_its_date_machine_load_commit_and_command():
    records = sorted((ROOT / "benchmarks" / "results").glob("*.md"))
    records = [r for r in records if r.name != "README.md"]
    assert records
    for r in records:
        assert re.fullmatch(r"\d{4}-\d\d-\d\d-[a-z0-9-]+\.md", r.name), r.name
        head = r.read_text().split("---", 1)[0]
        for field in ("Date", "Machine", "Load", "Commit", "Command"):
            assert f"**{field}" in head, f"{r.name} does not state its {field.lower()}"


@pytest.mark.slow
def test_readme_python_example_runs(capsys):
    code = re.search(r"```python\n(.*?)```", README, re.S)
    assert code, "README has no Python example"
    exec(compile(code.group(1), "README.md", "exec"), {})  # the example as written
    printed = capsys.readouterr().out.splitlines()
    assert printed[0].startswith("ok ")  # a 30 deg pitch step of backstepping settles
