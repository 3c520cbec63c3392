#!/usr/bin/env python3
"""Copy the README's generated blocks from docs/REPORT.md (run by
scripts/figures.sh after the report is regenerated): each block of the
README between

    <!-- from REPORT.md: NAME -->
    ...
    <!-- end NAME -->

is replaced by the REPORT.md text NAME selects (see BLOCKS). tests/reproduce.rs
checks that the committed README equals what this script would write, so a
number in these blocks is always the report's.

    python3 scripts/readme_from_report.py [--check]
"""
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent


def section(report: str, heading: str) -> str:
    """The body of the section `heading` (a full heading line), up to the next heading of any level."""
    start = report.index(heading + "\n") + len(heading) + 1
    m = re.compile(r"^#{2,4} ", re.M).search(report, start)
    return report[start:m.start() if m else len(report)].strip("\n")


def blocks(report: str) -> dict:
    enc = section(report, "## Which encoder? Error and chatter against encoder bits")
    sentences = "\n".join(l for l in enc.splitlines() if l.startswith("- "))
    return {
        "encoder-sentences": sentences,
        "sensors-motor-link": section(report, "#### motor-link (n = 3, 5 kHz)"),
        "sensors-flexible-joint": section(report, "#### flexible-joint (n = 4, 2 kHz)"),
        "observer-gains": "\n".join(
            l for l in section(
                report, "### Observer gains: placed poles against steady-state Kalman gains").splitlines()
            if l.startswith("|")),
        "tuned-verdicts": "\n".join(
            l for l in section(report, "## Does it pay off? PID, linear ADRC and BSDFC, each tuned").splitlines()
            if l.startswith("- ")),
    }


def render(readme: str, report: str) -> str:
    for name, text in blocks(report).items():
        pat = re.compile(
            rf"(<!-- from REPORT.md: {re.escape(name)} -->\n)(?:.*?\n)?(<!-- end {re.escape(name)} -->)", re.S)
        readme, n = pat.subn(lambda m: m.group(1) + text + "\n" + m.group(2), readme)
        if n != 1:
            sys.exit(f"readme_from_report: README.md has {n} blocks `{name}`, expected 1")
    return readme


def main() -> None:
    readme_path = ROOT / "README.md"
    readme = readme_path.read_text()
    new = render(readme, (ROOT / "docs/REPORT.md").read_text())
    if "--check" in sys.argv:
        if new != readme:
            sys.exit("readme_from_report: README.md is out of date with docs/REPORT.md: "
                     "run python3 scripts/readme_from_report.py")
        print("readme_from_report: README.md blocks equal docs/REPORT.md")
        return
    readme_path.write_text(new)


if __name__ == "__main__":
    main()
