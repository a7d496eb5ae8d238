"""Mutation check: does the test suite notice a small, plausible mistake in the physics?

    .venv/bin/python benchmarks/mutations.py [--only NAME ...] [--list] [--keep]

Each mutation replaces one piece of text in one file, runs the tests that should see it and
reports caught (the tests went red) or NOT CAUGHT. Nothing in the working tree is touched: the
tree (tracked and untracked, not ignored files) is copied to a temporary folder, each mutation is
applied there and undone before the next, and the copy is removed at the end, also after Ctrl-C
or SIGTERM. The copy is imported first (PYTHONPATH), and a mutation of the compiled plugin builds
into a temporary plugin cache of its own. A mutation whose text or file is not there (someone
changed it) is reported NOT APPLICABLE, never as caught. Exit status 1 when any mutation was not
caught or no longer applies: a stale mutation checks nothing and must be brought up to date.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Mutation:
    name: str
    path: str  #: relative to the repository root
    old: str
    new: str
    tests: tuple[str, ...]
    why: str
    plugin: bool = False  #: needs a fresh plugin build (a temporary cache)


MUTATIONS = (
    Mutation(
        "flip-le-shift-added",
        "bagnoldwf/deck.py",
        '_FLIP = ["change_box      all xy delta -${Lx} units box"]',
        '_FLIP = [\n    "velocity        all set v_vxle NULL NULL units box",\n'
        '    "change_box      all xy delta -${Lx} units box",\n]',
        ("tests/test_flip.py",),
        "a Lees-Edwards velocity shift before the flip's change_box (issue 15, item 3): LAMMPS "
        "2025.7.22's change_box shifts the images by itself, so a second shift is a wrong kick",
    ),
    Mutation(
        "final-le-shift-removed",
        "lammps_inputs/final.lmp",
        "velocity        all set v_vxle NULL NULL units box\n",
        "",
        ("tests/test_flip.py",),
        "the end state of a run (the next rate's start) without the Lees-Edwards shift of the "
        "disks outside the box",
    ),
    Mutation(
        "le-shift-sign",
        "lammps_inputs/shear.lmp",
        "vx-(y>=yhi)*${dxy_dt}+(y<ylo)*${dxy_dt}",
        "vx+(y>=yhi)*${dxy_dt}-(y<ylo)*${dxy_dt}",
        ("tests/test_flip.py",),
        "the Lees-Edwards image velocity with the wrong sign",
    ),
    Mutation(
        "plugin-damping-1pct",
        "bagnoldwf/engine/plugin/pair_bagnold.cpp",
        "const double kdamp = kd;",
        "const double kdamp = 1.01 * kd;",
        ("tests/test_plugin.py",),
        "a 1 % error in the compiled pair style's damping, Eq. (3)",
        plugin=True,
    ),
    Mutation(
        "error-bar-factor-2",
        "bagnoldwf/stats.py",
        "np.sqrt(2.0 * tau * np.var(x, ddof=1) / n)",
        "np.sqrt(tau * np.var(x, ddof=1) / n)",
        ("tests/test_stats.py", "tests/test_accuracy.py"),
        "the error of the mean without the factor 2 of 2 tau_int (err too small by sqrt 2)",
    ),
    Mutation(
        "accuracy-blocking-errors",
        "bagnoldwf/studies/accuracy/study.py",
        "    e = stats.estimate(x)\n    return {",
        "    e = stats.blocking(x)\n    return {",
        ("tests/test_accuracy.py",),
        "the accuracy study on the blocking estimator again, not the run's (issue 15, item 1)",
    ),
    Mutation(
        "accuracy-dt-squared",
        "bagnoldwf/studies/accuracy/study.py",
        'study["order"][q],\n',
        "2.0,\n",
        ("tests/test_accuracy.py",),
        "the unresolved dt bias extrapolated as c dt^2, not with the scheme's first order",
    ),
    Mutation(
        "accuracy-dt-fit-independent",
        "bagnoldwf/studies/accuracy/study.py",
        "vinv = np.linalg.inv(np.diag(e**2 - ref_err**2) + ref_err**2)",
        "vinv = np.diag(1.0 / e**2)",
        ("tests/test_accuracy.py",),
        "the dt biases fitted as independent points, though all share the reference run's noise",
    ),
    Mutation(
        "accuracy-no-throughput-probe",
        "bagnoldwf/studies/accuracy/drive.py",
        "    entry = rescaled(entry, N, row, False)\n",
        "",
        ("tests/test_accuracy_run.py",),
        "the long run planned with the cost model as it is, not the throughput measured at the "
        "study's own state point and sampling",
    ),
    Mutation(
        "accuracy-noise-drives-dt",
        "bagnoldwf/studies/accuracy/recommend.py",
        "        if not resolved:\n            ok |=",
        "        if False:\n            ok |=",
        ("tests/test_accuracy.py",),
        "an unresolved dt bias pushing the recommendation to the smallest dt (the issue's 0.025)",
    ),
    Mutation(
        "accuracy-noise-drives-N",
        "bagnoldwf/studies/accuracy/recommend.py",
        '(status[r["N"]] == "unresolved" and r["N"] >= N_base)',
        "False",
        ("tests/test_accuracy.py",),
        "an unresolved finite-size bias pushing the recommendation to the largest N",
    ),
    Mutation(
        "correlation-affine-sign",
        "bagnoldwf/correlation.py",
        "    u[:, 0] -= rate * pos[:, 1]\n",
        "    u[:, 0] += rate * pos[:, 1]\n",
        ("tests/test_correlation.py",),
        "the non-affine velocities of the correlations with the affine flow added, not subtracted "
        "(issue 42): v + rate y e_x leaves a profile 2 rate y in u_x",
    ),
    Mutation(
        "correlation-le-shift-reversed",
        "bagnoldwf/correlation.py",
        "box[2] * nx / Lx)",
        "-box[2] * nx / Lx)",
        ("tests/test_correlation.py",),
        "the rows past the top of the Lees-Edwards box moved by -xy instead of +xy: the transverse "
        "correlation of a tilted box correlates the wrong images",
    ),
    Mutation(
        "correlation-setup-call-sampled",
        "bagnoldwf/engine/correlate.py",
        "        if step <= self.last:\n            return\n",
        "",
        ("tests/test_correlation_run.py",),
        "fix external's setup call at the first step of a run command (after a flip or a "
        "checkpoint) taken as a sample: a step counted twice, with full-step velocities kicked again",
    ),
    Mutation(
        "bootstrap-keeps-fitted-scatter",
        "analysis/scaling/bootstrap.py",
        "    if term.measured:\n        s_star = term.draw(rng)\n",
        "    if False:\n        s_star = term.draw(rng)\n",
        ("tests/test_analysis_bootstrap.py",),
        "the bootstrap's replicas keep the fitted realisation scatter of each cell instead of "
        "redrawing it from its confidence distribution (issue 39, item 5): intervals too narrow "
        "by the term's own uncertainty",
    ),
    Mutation(
        "needed-gain-halved",
        "analysis/scaling/result.py",
        "NEEDED_GAIN = 1.0\n",
        "NEEDED_GAIN = 0.5\n",
        ("tests/test_analysis_result.py",),
        "the gain a corrections fit needs over the leading form halved (issue 39, item 5): the "
        "weak branches that resolve a wrong omega/z (gains up to 0.9) called needed",
    ),
    Mutation(
        "size-rule-second-pass-replaces",
        "analysis/table/row_rules.py",
        "both = keep & rule.mask(table, amp.A, inv_z)",
        "both = rule.mask(table, amp.A, inv_z)",
        ("tests/test_analysis_finite_size.py",),
        "the finite-size rule's second pass (the fit's own 1/z) replacing the first instead of "
        "narrowing it (issue 39, item 5): rows the paper's 1/z calls unsafe come back",
    ),
)


def _copy_tree(dest: Path) -> None:
    """Tracked and untracked (not ignored) files of the working tree, as they are now."""
    out = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=ROOT,
        check=True,
        capture_output=True,
    ).stdout.decode()
    for rel in filter(None, out.split("\0")):
        src = ROOT / rel
        if not src.exists() and not src.is_symlink():
            continue  # deleted in the working tree
        dst = dest / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        if src.is_symlink():
            os.symlink(os.readlink(src), dst)
        elif src.is_file():
            shutil.copy2(src, dst)


def _pytest(copy: Path, tests, env: dict, timeout: float) -> tuple[int, str]:
    """(pytest exit status, its summary line); a strict xfail that passed reads as XPASS."""
    cmd = [sys.executable, "-m", "pytest", "-q", "-rX", "-p", "no:cacheprovider", *tests]
    try:
        r = subprocess.run(cmd, cwd=copy, env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return -1, "timed out"
    out = r.stdout + r.stderr
    lines = out.strip().splitlines()
    last = lines[-1] if lines else ""
    return r.returncode, ("XPASS(strict) " + last) if "XPASS" in out else last


def _env(copy: Path, tmp: Path, m: Mutation | None = None) -> dict:
    # the folder analysis/ is the import package bagnold_analysis (pyproject's package-dir): a
    # link of that name puts the copy's before the installed one, as the copy's bagnoldwf is
    names = tmp / "import"
    names.mkdir(exist_ok=True)
    if not (names / "bagnold_analysis").is_symlink():
        os.symlink(copy / "analysis", names / "bagnold_analysis")
    path = f"{names}{os.pathsep}{copy}"
    env = {**os.environ, "PYTHONPATH": path, "BAGNOLDWF_COSTMODEL": str(tmp / "none.json")}
    if m is not None and m.plugin:
        env["BAGNOLDWF_CACHE_DIR"] = str(tmp / f"cache-{m.name}")
    return env


def check(m: Mutation, copy: Path, tmp: Path, timeout: float) -> tuple[str, list[str]]:
    """Apply m in the copy, run each of its test files, undo it: (verdict, one line per file)."""
    f = copy / m.path
    if not f.is_file():
        return "NOT APPLICABLE", [f"{m.path} does not exist: the mutation must follow the code"]
    text = f.read_text()
    if text.count(m.old) != 1:
        return "NOT APPLICABLE", [f"text to mutate found {text.count(m.old)} times in {m.path}"]
    lines, caught = [], False
    try:
        f.write_text(text.replace(m.old, m.new))
        for t in m.tests:
            rc, last = _pytest(copy, [t], _env(copy, tmp, m), timeout)
            caught |= rc == 1
            state = "red" if rc == 1 else "green" if rc == 0 else f"error {rc}"
            lines.append(f"{t}: {state}: {last}")
    finally:
        f.write_text(text)
    return ("caught" if caught else "NOT CAUGHT"), lines


def _baseline(copy: Path, tmp: Path, names, timeout: float) -> dict[str, str]:
    """The tests of each mutation on the unmutated copy: they must pass for a verdict to mean
    anything."""
    tests = sorted({t for m in MUTATIONS if m.name in names for t in m.tests})
    out = {}
    for t in tests:
        rc, last = _pytest(copy, [t], _env(copy, tmp), timeout)
        out[t] = "ok" if rc == 0 else f"FAILS UNMUTATED: {last}"
    return out


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", nargs="*", help="names of the mutations to check [all]")
    ap.add_argument("--list", action="store_true", help="list the mutations and exit")
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds per pytest run [900]")
    a = ap.parse_args(argv)
    if a.list:
        for m in MUTATIONS:
            print(f"{m.name:28s} {m.path}: {m.why}")
        return 0
    names = set(a.only or [m.name for m in MUTATIONS])
    unknown = names - {m.name for m in MUTATIONS}
    if unknown:
        ap.error(f"unknown mutations {sorted(unknown)}: see --list")
    signal.signal(signal.SIGTERM, _interrupt)  # as Ctrl-C: the finally below removes the copy
    tmp = Path(tempfile.mkdtemp(prefix="bagnoldwf-mutations-"))
    missed = 0
    try:
        copy = tmp / "tree"
        _copy_tree(copy)
        t0 = time.time()
        for t, state in _baseline(copy, tmp, names, a.timeout).items():
            print(f"baseline {t}: {state}", flush=True)
        for m in MUTATIONS:
            if m.name not in names:
                continue
            verdict, lines = check(m, copy, tmp, a.timeout)
            missed += verdict in ("NOT CAUGHT", "NOT APPLICABLE")  # a stale mutation fails too
            print(f"{verdict:15s} {m.name}: {m.why}", flush=True)
            for ln in lines:
                print(f"{'':15s} {ln}", flush=True)
        print(f"{time.time() - t0:.0f} s; the working tree was not touched")
    except KeyboardInterrupt:
        print("interrupted: the copy is removed, the working tree was not touched")
        return 130
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
