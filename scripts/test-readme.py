#!/usr/bin/env python3
"""The README's shell blocks run as pasted, with `bsmc` on the PATH the way
the README says to put it there (`cargo install --locked --path .`, into a
scratch root instead of ~/.cargo/bin).

Every line of every ```sh block of README.md is run with bash and must exit
0. The commands run in a scratch directory that holds links to the
repository's tracked top-level entries (scenarios/, scripts/, ...), so the
files they write (run.csv, run.mcap, identified.toml, the excitation CSVs)
land there and never over a user's files of the same names in the
repository; `cargo install` runs from the repository (it builds there), and
`./scripts/reproduce.sh` writes its report into the scratch directory
(`./scripts/reproduce.sh SCRATCH/results`). Exceptions:
  * `./scripts/test.sh`: the suite that runs this test (it would recurse);
  * `pip install ./python`: scripts/test-python.sh runs that step (pip builds
    the wheel from ./python and installs it), and python/tests/test_readme.py
    runs the README's Python blocks against it;
  * bare `bsmc`, which lists the commands and exits 2, as clap does when a
    subcommand is required: its output must list them.
A plain ``` block that starts with `$ COMMAND` is a transcript: the command is
run and every line shown under it must appear in its output, so the README's
excerpts cannot drift from what the program prints.
scripts/root-files.py checks, around the whole suite, that nothing in the
repository changed.
"""
import os
import re
import shutil
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SKIP = {
    "./scripts/test.sh": "the suite running this test",
    "pip install ./python": "run by scripts/test-python.sh (wheel built from ./python, installed)",
    "bsmc run --scenario paper-sim-disturbed --t-end 6 --realtime --live --mcap run.mcap":
        "binds port 8765 for 6 s of real time; --live is tested by python/tests/test_live.py",
}
EXPECT = {"bsmc": (2, "Commands:")}


def blocks(text):
    for m in re.finditer(r"```(\w*)\n(.*?)```", text, re.S):
        yield m.group(1), m.group(2), text[: m.start()].count("\n") + 1


def command_of(line):
    """The command without its trailing comment (` # ...`)."""
    return re.sub(r"\s+#.*$", "", line).strip()


# what a checkout that is not a git clone (a release tarball) has besides
# the sources: build products and caches, never linked into the scratch dir
UNTRACKED = {".git", "target", "__pycache__", ".pytest_cache", ".mypy_cache"}


def top_level_entries():
    """The repository's top-level entries: git's tracked ones, or without git
    (a tarball, no git on the machine) every entry but build products."""
    try:
        tracked = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True,
                                 text=True, check=True).stdout.split()
        if tracked:
            return sorted({path.split("/")[0] for path in tracked})
    except (OSError, subprocess.CalledProcessError):
        pass
    return sorted(e for e in os.listdir(ROOT) if e not in UNTRACKED)


def main():
    text = open(os.path.join(ROOT, "README.md"), encoding="utf-8").read()
    scratch = tempfile.mkdtemp(prefix="bsmc-readme-")
    work = os.path.join(scratch, "work")
    os.mkdir(work)
    for top in top_level_entries():
        os.symlink(os.path.join(ROOT, top), os.path.join(work, top))
    env = dict(os.environ)
    # `cargo install` reuses the release build of the suite instead of
    # building again in a temporary target directory
    env.setdefault("CARGO_TARGET_DIR", os.path.join(ROOT, "target"))
    env["PATH"] = os.path.join(scratch, "bin") + os.pathsep + env.get("PATH", "")
    failures, ran, skipped = [], 0, 0
    try:
        for lang, body, line_no in blocks(text):
            if lang == "sh":
                for k, line in enumerate(body.splitlines()):
                    cmd = command_of(line)
                    if not cmd:
                        continue
                    where = f"README.md:{line_no + 1 + k}"
                    if cmd in SKIP:
                        print(f"  skip {where}: {cmd}  ({SKIP[cmd]})")
                        skipped += 1
                        continue
                    status, needle = EXPECT.get(cmd, (0, None))
                    cwd = work
                    if cmd.startswith("cargo install"):
                        cmd += f" --root {scratch} --quiet"
                        cwd = ROOT
                    elif cmd == "./scripts/reproduce.sh":
                        cmd += f" {os.path.join(scratch, 'results')}"
                        cwd = ROOT
                    p = subprocess.run(["bash", "-c", cmd], cwd=cwd, env=env,
                                       capture_output=True, text=True)
                    ran += 1
                    out = p.stdout + p.stderr
                    ok = p.returncode == status and (needle is None or needle in out)
                    print(f"  {'ok  ' if ok else 'FAIL'} {where}: {cmd}  (exit {p.returncode})")
                    if not ok:
                        failures.append(f"{where}: `{cmd}` exited {p.returncode} "
                                        f"(expected {status}):\n{out[-2000:]}")
                    if cmd.startswith("cargo install") and not shutil.which("bsmc", path=env["PATH"]):
                        failures.append(f"{where}: `bsmc` is not on the PATH after `{cmd}`")
            elif lang == "" and body.startswith("$ "):
                first, *shown = body.splitlines()
                cmd = command_of(first[2:])
                p = subprocess.run(["bash", "-c", cmd], cwd=work, env=env,
                                   capture_output=True, text=True)
                ran += 1
                missing = [s for s in shown if s.strip() and s not in p.stdout]
                where = f"README.md:{line_no + 1}"
                print(f"  {'ok  ' if not missing and p.returncode == 0 else 'FAIL'} {where}: "
                      f"transcript of `{cmd}` ({len(shown)} lines)")
                if p.returncode != 0 or missing:
                    failures.append(f"{where}: `{cmd}` exited {p.returncode}; lines shown in the "
                                    f"README but not printed:\n  " + "\n  ".join(missing))
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    if failures:
        sys.exit("README shell blocks: FAILED\n" + "\n".join(failures))
    if ran < 10:
        sys.exit(f"README shell blocks: only {ran} commands found; the README lost its examples?")
    print(f"README shell blocks: {ran} commands ran as pasted, {skipped} skipped (reasons above)")


if __name__ == "__main__":
    main()
