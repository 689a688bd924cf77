"""The docs test (ctest `docs`, part of command 2): README.md and docs/*.md stay true.

    /usr/bin/python3 tools/docs_test.py [--build DIR] [--only FILE] [--list] [--update-cli]

1. Every ```sh block runs, in order within its file, with bash -e -o pipefail, in a
   scratch copy of the clone's layout (every top-level entry a symlink into the clone,
   `build` the build directory, `../shared` beside it), so a block's outputs land in
   the scratch directory. A block that cannot run here (it installs packages, takes
   longer than CI allows, or is the test command itself) starts with the line
   `# not run by the docs test: <reason>` and may hold only commands of the scripts in
   HEAVY; the test lists them with their reasons.
2. The clone is unchanged afterwards (`git status`): a block that writes into it fails.
3. docs/cli.md holds `imutext help` verbatim between its `imutext help` markers
   (--update-cli rewrites it from the built CLI), so the reference cannot drift.
4. Every relative link of every page points at a file of the clone.
"""
import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SKIP = "# not run by the docs test:"
# The scripts a skipped block may name: each runs elsewhere (.ci/run, or by hand).
HEAVY = ("bash tools/quickstart.sh", "bash tools/test.sh", "bash tools/sanitize.sh",
         "bash tools/fuzz.sh", "bash tools/arm64.sh", "sudo bash tools/fresh_root.sh",
         "bash tools/fresh_root.sh", "bash .ci/run", "bash bench/peers/run.sh",
         "bash tools/reference/train.sh", "bash tools/web/build.sh", "bash tools/web/test.sh")
HELP_BEGIN, HELP_END = "<!-- imutext help: begin -->", "<!-- imutext help: end -->"
BLOCK_TIMEOUT_S = 600


def pages(only=None):
    files = [ROOT / "README.md"] + sorted((ROOT / "docs").glob("*.md"))
    return [f for f in files if only is None or f.resolve() == Path(only).resolve()]


def blocks(path):
    """(line, language, text) of every fenced block."""
    out, lang, start, buf = [], None, 0, []
    for i, line in enumerate(path.read_text().splitlines(), 1):
        m = re.match(r"^```(\S*)\s*$", line)
        if lang is None and m:
            lang, start, buf = m.group(1), i, []
        elif lang is not None and line.rstrip() == "```":
            out.append((start, lang, "\n".join(buf) + "\n"))
            lang = None
        elif lang is not None:
            buf.append(line)
    if lang is not None:
        raise SystemExit(f"{path.relative_to(ROOT)}:{start}: a ``` block is never closed")
    return out


def commands(text):
    """The block's command lines (comments and continuations folded away)."""
    joined = re.sub(r"\\\n", " ", text)
    return [ln.strip() for ln in joined.splitlines() if ln.strip() and not ln.strip().startswith("#")]


def check_skip(where, text):
    first = text.splitlines()[0]
    reason = first[len(SKIP):].strip()
    if not reason:
        return f"{where}: a skipped block must give its reason after '{SKIP}'"
    for c in commands(text):
        if not c.startswith(HEAVY):
            return f"{where}: a skipped block may only name the scripts run elsewhere ({', '.join(HEAVY)}), not '{c}'"
    return None


def scratch(build):
    top = Path(tempfile.mkdtemp(prefix="imutext-docs."))
    work = top / "imutext"
    work.mkdir()
    for entry in ROOT.iterdir():
        # No build trees: a block must not reconfigure one under the scratch path.
        if entry.name != ".git" and not entry.name.startswith("build"):
            (work / entry.name).symlink_to(entry)
    (work / "build").symlink_to(build)
    shared = ROOT.parent / "shared"
    if shared.exists():
        (top / "shared").symlink_to(shared)
    return top, work


def clone_state():
    r = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=all"],
                       capture_output=True, text=True)
    if r.returncode != 0:
        return None  # not a git checkout: nothing to compare
    return sorted(ln for ln in r.stdout.splitlines() if not re.match(r"^.. build[^/]*/", ln))


def help_text(build):
    r = subprocess.run([str(Path(build) / "imutext"), "help"], capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"imutext help exited {r.returncode}: {r.stderr}")
    return r.stdout + r.stderr


def check_cli(build, update):
    page = ROOT / "docs" / "cli.md"
    text = page.read_text()
    if HELP_BEGIN not in text or HELP_END not in text:
        return [f"docs/cli.md: no '{HELP_BEGIN}' … '{HELP_END}' block"]
    head, rest = text.split(HELP_BEGIN, 1)
    old, tail = rest.split(HELP_END, 1)
    new = "\n```text\n" + help_text(build).rstrip("\n") + "\n```\n"
    if update:
        page.write_text(head + HELP_BEGIN + new + HELP_END + tail)
        print("docs/cli.md: the help block rewritten from imutext help")
        return []
    if old != new:
        return ["docs/cli.md: the help block differs from `imutext help` (regenerate: "
                "/usr/bin/python3 tools/docs_test.py --update-cli)"]
    return []


def check_links(files):
    bad = []
    for f in files:
        prose = re.sub(r"```.*?```", "", f.read_text(), flags=re.S)
        prose = re.sub(r"`[^`\n]*`", "", prose)  # code spans: `a[s](t)` is no link
        for m in re.finditer(r"\]\(([^)#\s]+)(#[^)]*)?\)", prose):
            target = m.group(1)
            if re.match(r"^[a-z]+:", target):
                continue
            if not (f.parent / target).exists():
                bad.append(f"{f.relative_to(ROOT)}: link to {target}, which does not exist")
    return bad


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", default=str(ROOT / "build"), help="the build directory (command 2's)")
    ap.add_argument("--only", help="run only this page's blocks")
    ap.add_argument("--list", action="store_true", help="list the blocks, run nothing")
    ap.add_argument("--update-cli", action="store_true", help="rewrite docs/cli.md's help block")
    a = ap.parse_args()
    build = Path(a.build).resolve()
    if not (build / "imutext").exists():
        raise SystemExit(f"{build}/imutext is missing: build first (bash tools/quickstart.sh)")
    if a.update_cli:
        check_cli(build, update=True)
        return 0
    files = pages(a.only)
    if a.only and not files:
        raise SystemExit(f"--only {a.only!r}: not README.md or a docs/*.md page")
    failures = check_cli(build, update=False) + check_links(files)
    todo, skipped = [], []
    for f in files:
        for line, lang, text in blocks(f):
            where = f"{f.relative_to(ROOT)}:{line}"
            if lang in ("bash", "shell", "console"):
                failures.append(f"{where}: shell blocks are ```sh (so the docs test runs them), not ```{lang}")
            if lang != "sh":
                continue
            if text.startswith(SKIP):
                problem = check_skip(where, text)
                if problem:
                    failures.append(problem)
                skipped.append((where, text.splitlines()[0][len(SKIP):].strip()))
            else:
                todo.append((f, where, text))
    if a.list:
        for _, where, text in todo:
            print(f"run  {where}: {commands(text)[:1]}")
        for where, why in skipped:
            print(f"skip {where}: {why}")
        return 0
    before = clone_state()
    top, work = scratch(build)
    try:
        for f, where, text in todo:
            # One directory for all, in page order: a block may use an earlier one's files.
            t0 = time.monotonic()
            r = subprocess.run(["bash", "-e", "-o", "pipefail", "-c", text], cwd=work,
                               capture_output=True, text=True, timeout=BLOCK_TIMEOUT_S)
            status = "ok" if r.returncode == 0 else f"FAILED (exit {r.returncode})"
            print(f"{status:4} {where} ({time.monotonic() - t0:.1f} s)", flush=True)
            if r.returncode != 0:
                out = (r.stdout + r.stderr).splitlines()
                failures.append(f"{where}: exit {r.returncode}\n--- block\n{text}--- output (last 30 lines)\n"
                                + "\n".join(out[-30:]))
    finally:
        shutil.rmtree(top, ignore_errors=True)
    after = clone_state()
    if before is not None and after != before:
        changed = sorted(set(after) ^ set(before))
        failures.append("a block changed the clone: " + ", ".join(changed[:10]))
    for where, why in skipped:
        print(f"skip {where}: {why}")
    print(f"docs: {len(todo)} blocks run, {len(skipped)} not run (reasons above), "
          f"{len(files)} pages, {len(failures)} failures")
    for msg in failures:
        print("FAIL " + msg, file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
