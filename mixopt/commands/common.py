"""Paths shared by the benchmark commands (the writers live in :mod:`mixopt.harness.io`)."""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from mixopt.harness.cluster import SchedulerLost
from mixopt.harness.io import atomic_write, markdown_table, write_json
from mixopt.harness.study_lock import StudyBusy

#: the checkout this package runs from (mixopt/commands/common.py -> the root), else the working
#: directory: an installed package writes into ./results
_CHECKOUT = Path(__file__).resolve().parents[2]
ROOT = _CHECKOUT if (_CHECKOUT / "pyproject.toml").exists() else Path.cwd()
RESULTS = ROOT / "results"
#: where ``--quick`` (smoke-test) studies go by default: never over the committed full studies
QUICK_RESULTS = RESULTS / "quick"

__all__ = ["PROBLEMS", "QUICK_RESULTS", "RESULTS", "ROOT", "OneLineParser", "add_design_study_options", "add_json",
           "add_no_progress", "add_problem", "add_timestep", "atomic_write", "best_time", "check_out",
           "check_scheduler", "check_timestep", "counts_error", "default_jobs", "design_study_inputs", "input_file",
           "markdown_table", "missing_runs_error", "other_problem_error", "output_folder", "problem_file",
           "quick_input_error", "run_interruptible", "run_study_command", "seeded_study_error", "study_input",
           "timing_fields", "write_json", "write_json_option"]

#: the sub-folder of the results that holds the studies of other problem files, one folder per
#: file (named by the file's stem): never over the default problem's results
PROBLEMS = "problems"


def default_jobs() -> int:
    """Worker processes by default: the CPUs this process may run on (its affinity mask), not
    every CPU of the machine."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # no sched_getaffinity (macOS, Windows)
        return os.cpu_count() or 1


def output_folder(out: str | None, quick: bool, problem: Path | None = None) -> Path:
    """``--out`` if given, else ``results/`` (``results/quick/`` for a ``--quick`` run); for a
    ``--problem`` file without ``--out``, its own folder ``<that>/problems/<file stem>/``."""
    if out:
        return Path(out)
    base = QUICK_RESULTS if quick else RESULTS
    return base if problem is None else base / PROBLEMS / Path(problem).stem


def add_problem(parser: argparse.ArgumentParser, refused: str | None = None, note: str = "") -> None:
    """The one ``--problem FILE`` option (dest ``problem``). ``refused``: the study cannot
    serve another problem, and the help says why (:func:`problem_file` then refuses it);
    ``note``: what else the help must say of this study."""
    if refused is None:
        text = ("a problem file (TOML, see mixopt/spec/problem.py) instead of the default problem; output goes to "
                "results/problems/<file name>/ (--quick: results/quick/problems/<file name>/) unless --out is given"
                + (f"; {note}" if note else ""))
    else:
        text = f"a problem file: refused by this study, because {refused}"
    parser.add_argument("--problem", default=None, metavar="FILE", help=text)
    parser.set_defaults(problem_refused=refused)


def problem_file(command: str, args: argparse.Namespace) -> Path | None:
    """The ``--problem`` file of ``args``, every check of it run now, before any work (None:
    the default problem). A missing or bad file, or a study that cannot serve another problem
    (:func:`add_problem` ``refused``), prints one line naming the reason and exits 2."""
    value = getattr(args, "problem", None)
    if value is None:
        return None
    refused = getattr(args, "problem_refused", None)
    if refused is not None:
        err = f"--problem: this study serves the default problem only: {refused}"
    elif not Path(value).is_file():
        err = f"--problem {value!r} is not a file"
    else:
        # the whole problem, as the runs will build it (the metric names, the model overrides):
        # milliseconds, nothing is evaluated or compiled yet
        from mixopt.problem import load_problem

        try:
            load_problem(value)
            return Path(value)
        except ValueError as e:  # SpecError: the message names the file and the field
            err = f"--problem {e}" if str(e).startswith(f"{value}: ") else f"--problem {value}: {e}"
    print(f"{command}: error: {err}", file=sys.stderr)
    sys.exit(2)


def other_problem_error(path: Path, problem: Path | None) -> str | None:
    """One line if the study document ``path`` (e.g. a ``compare.json``) is of another problem
    than ``problem`` (None: the default one), judged by the problem file's SHA-256 it records
    (``problem_file``, in its settings or at its top); None if it is of the same problem, or absent."""
    if not Path(path).is_file():
        return None
    try:
        doc = json.loads(Path(path).read_text())
    except ValueError as e:
        return f"{path} is not valid JSON ({e})"
    doc = doc if isinstance(doc, dict) else {}
    settings = doc.get("settings")
    theirs = doc.get("problem_file") or (settings.get("problem_file") if isinstance(settings, dict) else None)
    # reference.json records the problem file at its top, the run studies in their settings
    mine = None if problem is None else hashlib.sha256(Path(problem).read_bytes()).hexdigest()
    if (theirs or {}).get("sha256") == mine:
        return None
    what = [f"problem file {theirs['path']}" if theirs else "the default problem",
            f"problem file {problem}" if problem is not None else "the default problem"]
    return f"{path} is a study of {what[0]}, this one is of {what[1]}: give that problem's own study document"


def check_scheduler(address: str) -> str | None:
    """Why the Dask scheduler at ``address`` cannot take the runs (one line), or None."""
    try:
        from distributed import Client
    except ImportError:
        return "--scheduler needs dask.distributed (pip install 'dask[distributed]')"
    try:
        Client(address, timeout="5s").close()
    except MemoryError:  # a server that answers, but not in Dask's protocol: its reply read as a message length
        return f"{address!r} answers, but it is not a Dask scheduler (its reply is not Dask's protocol)"
    except Exception as e:  # noqa: BLE001 - unreachable, refused, bad address: each is one error line
        return f"cannot reach Dask scheduler {address!r}: {type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"
    return None


def seeded_study_error(seeds: int, budget: int, population: int, args: argparse.Namespace, out: Path,
                       extra: str | None = None) -> str | None:
    """The first error (one line) of a study of seeded runs (``pareto``, ``sensitivity``), in
    order: ``--seeds``, ``--budget`` (two generations of ``population`` at least), ``--jobs``,
    ``--seed``, the study's own check ``extra``, ``out`` (:func:`check_out`), ``--scheduler``;
    None if there is none."""
    if seeds < 1:
        return f"--seeds must be >= 1, got {seeds}"
    if budget < 2 * population:
        return f"--budget must allow at least 2 generations of {population}, got {budget}"
    if args.jobs < 1:
        return f"--jobs must be >= 1, got {args.jobs}"
    if args.seed < 0:
        return f"--seed must be >= 0, got {args.seed}"
    return extra or check_out(out) or (check_scheduler(args.scheduler) if args.scheduler else None)


def add_design_study_options(parser: argparse.ArgumentParser, quick_help: str) -> None:
    """``--quick``, ``--out``, ``--allow-quick`` and ``--optimised``: the options of the studies
    that set the optimised design against the baseline (``before_after``, ``surfaces``,
    ``validate``); read back by :func:`design_study_inputs`."""
    parser.add_argument("--quick", action="store_true", help=quick_help)
    parser.add_argument("--out", default=None, help="output folder (default: results/; --quick: results/quick/)")
    parser.add_argument("--allow-quick", action="store_true",
                        help="accept a quick (smoke-test) compare.json / validation.json as input (implied by --quick)")
    parser.add_argument("--optimised", default="auto", choices=("auto", "compare", "lhs"),
                        help="the optimised design: best GA run of compare.json ('compare'), the fittest feasible "
                             "design of a Latin hypercube sample ('lhs'), or compare if available else lhs ('auto', "
                             "default)")


def add_timestep(parser: argparse.ArgumentParser) -> None:
    """``--timestep`` of the MuJoCo studies (checked by :func:`check_timestep`)."""
    parser.add_argument("--timestep", type=float, default=None,
                        help="MuJoCo step (s); default: the converged step of validation.json, else 0.001")


def design_study_inputs(command: str, args: argparse.Namespace,
                        names: tuple[str, ...] = ("compare.json", "validation.json")) -> tuple[Path, dict]:
    """The output folder of a study given :func:`add_design_study_options`, and its settings'
    keyword arguments: ``optimised``, ``<name>_path`` for each input ``names`` (:func:`study_input`:
    a quick one is refused unless allowed) and ``timestep_s`` when ``--timestep`` was given."""
    out = output_folder(args.out, args.quick)
    allow = args.allow_quick or args.quick  # a quick run writes to the quick folder
    kw: dict = {"optimised": args.optimised}
    for name in names:
        kw[f"{Path(name).stem}_path"] = str(study_input(command, out, name, allow))
    if getattr(args, "timestep", None) is not None:
        kw["timestep_s"] = args.timestep
    return out, kw


def check_timestep(command: str, timestep: float | None) -> None:
    """``--timestep`` of the MuJoCo studies: None (the default) or in (0, 0.01] s; else one
    line and exit 2."""
    if timestep is not None and not 0 < timestep <= 0.01:
        print(f"{command}: error: --timestep must be in (0, 0.01] s, got {timestep}", file=sys.stderr)
        sys.exit(2)


def check_out(out: str | Path) -> str | None:
    """Why ``out`` cannot take a study's outputs (one line), or None: it is created if
    missing, must be a folder and must accept a file. Called before any run, so a bad
    ``--out`` fails in a second, not after the study."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        return f"--out {str(out)!r} is a file, not a folder"
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as e:
        return f"--out {str(out)!r} is not a writable folder ({e.strerror or type(e).__name__})"
    return None


def quick_input_error(path: Path, allow_quick: bool) -> str | None:
    """One line if the study document ``path`` records a quick (smoke-test) study and
    ``allow_quick`` is false; None if it is a full study, absent, or allowed."""
    if allow_quick or not Path(path).is_file():
        return None
    try:
        doc = json.loads(Path(path).read_text())
    except ValueError as e:
        return f"{path} is not valid JSON ({e})"
    settings = doc.get("settings") if isinstance(doc, dict) else None
    if isinstance(doc, dict) and (doc.get("quick") or (isinstance(settings, dict) and settings.get("quick"))):
        return (f"{path} is a quick (smoke-test) study, not the full one; pass --allow-quick to use it anyway, "
                "or run the full study")
    return None


def add_no_progress(parser: argparse.ArgumentParser) -> None:
    """The one spelling of "no progress output", ``--no-progress`` (dest ``no_progress``);
    ``--quiet``, its old name in ``reference`` and ``sizing_front``, stays as a hidden alias
    so that existing scripts keep working."""
    parser.add_argument("--no-progress", dest="no_progress", action="store_true",
                        help="no progress bar or progress lines")
    parser.add_argument("--quiet", dest="no_progress", action="store_true", help=argparse.SUPPRESS)


class OneLineParser(argparse.ArgumentParser):
    """argparse that reports a bad option in one line on stderr and exits with status 2."""

    def error(self, message):
        name = (self.prog or "command").split()[-1].rsplit(".", 1)[-1]
        print(f"{name}: error: {message}", file=sys.stderr)
        sys.exit(2)


def add_json(parser: argparse.ArgumentParser) -> None:
    """``--json PATH`` of the measurement commands (``perf_*``, ``scale_dynamics``): written by
    :func:`write_json_option`."""
    parser.add_argument("--json", help="also write the figures to this JSON file")


def write_json_option(path: str | None, doc) -> None:
    """Write ``doc`` to the ``--json`` file ``path`` (atomically, indented), if one was given."""
    if path:
        write_json(path, doc)


def counts_error(command: str, args: argparse.Namespace, *names: str) -> bool:
    """If any of the options ``names`` (dests) is below 1, say so in one line on stderr and
    return True (the command then exits 2): ``"<command>: --a and --b must be >= 1"``."""
    if all(getattr(args, n) >= 1 for n in names):
        return False
    print(f"{command}: {' and '.join('--' + n.replace('_', '-') for n in names)} must be >= 1", file=sys.stderr)
    return True


def best_time(fn, repeats: int) -> float:
    """Best wall time of ``repeats`` calls of ``fn`` (s): the least disturbed measurement."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def run_study_command(name: str, run, write_outputs, out: Path) -> int:
    """Run a study (``run(progress) -> doc``), write its outputs, print what was written and
    the claim verdicts; a missing input, a bad setting or an unusable ``out`` exits 2 with one
    line (``out`` is checked before the study runs)."""
    err = check_out(out)
    if err:
        print(f"{name}: error: {err}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    try:
        doc = run(lambda m: print(m, flush=True))
    except (FileNotFoundError, ValueError) as e:
        print(f"{name}: error: {e}", file=sys.stderr)
        return 2
    paths = write_outputs(doc, out)
    print(f"{name} finished in {time.perf_counter() - t0:.1f} s; wrote:")
    for p in paths:
        print(f"  {p}")
    for k, c in doc["claims"].items():
        print(f"  {k}: {c['verdict']}")
    return 0


def run_interruptible(command: str, study, args: argparse.Namespace, *, note: str = "",
                      what: str = "runs") -> tuple[list, float] | int:
    """``study.run`` with the command's ``--jobs``, ``--scheduler`` and ``--no-progress``:
    ``(records, wall time s)``, or the command's exit status: 130 after Ctrl-C (the finished
    runs are kept, and a line says how many and where: ``"<command>: interrupted; <note><done>
    of <n> <what> are saved in ..."``), 1 if some runs have no result (:func:`missing_runs_error`)
    or a file of the study cannot be written (a full disk: one line, the saved runs kept)."""
    t0 = time.perf_counter()
    try:
        records = study.run(jobs=args.jobs, scheduler=args.scheduler, progress=not args.no_progress)
    except KeyboardInterrupt:
        done = len(study.tasks) - len(study.pending())
        print(f"\n{command}: interrupted; {note}{done} of {len(study.tasks)} {what} are saved in {study.folder}; "
              "rerun the same command to finish", file=sys.stderr)
        return 130
    except (StudyBusy, SchedulerLost) as e:  # another process on --out; the cluster gone: finished runs kept
        more = "; the finished runs are saved: rerun the same command to finish" if isinstance(e, SchedulerLost) else ""
        print(f"{command}: error: {e}{more}", file=sys.stderr)
        return 1
    except OSError as e:  # a full disk, a folder gone read-only: the runs written so far are kept
        where = f" {e.filename}" if e.filename else ""
        try:
            saved = f"{len(study.tasks) - len(study.pending())} of {len(study.tasks)}"
        except OSError:
            saved = "the"
        print(f"{command}: error: cannot write{where} ({e.strerror or e}); {saved} {what} are saved in "
              f"{study.folder}; free the space (or fix the folder) and rerun the same command", file=sys.stderr)
        return 1
    wall = time.perf_counter() - t0
    return 1 if missing_runs_error(command, study) else (records, wall)


def timing_fields(study, wall: float, previous: Path) -> dict:
    """The timing a study document records: this invocation's wall time (``study_wall_time_s``)
    and the runs it computed, the summed compute time of all the runs, and the wall time of
    the invocations that computed them (:meth:`mixopt.harness.runner.Study.timing`).

    Runs computed before invocations were logged have no such record; then the previous
    document ``previous`` of the same study (same ``study_key``) supplies it: its own
    ``computing_wall_time_s``, or, for a document written before these fields existed, its
    ``study_wall_time_s`` (the wall time of the invocation that wrote it). Otherwise None."""
    t = study.timing()
    inv = study.invocations()
    out = {"study_wall_time_s": wall, "runs_computed": inv[-1]["runs_computed"] if inv else None,
           "compute_time_s": t["compute_time_s"], "runs_on_disk": t["runs"],
           "computing_wall_time_s": t["computing_wall_time_s"],
           "computing_wall_time_source": "invocations.jsonl of the runs folder"}
    if out["computing_wall_time_s"] is None and Path(previous).is_file():
        try:
            doc = json.loads(Path(previous).read_text())
        except ValueError:
            doc = None
        if isinstance(doc, dict) and doc.get("study_key") == study.key:
            if doc.get("computing_wall_time_s") is not None:
                out["computing_wall_time_s"] = doc["computing_wall_time_s"]
                out["computing_wall_time_source"] = doc.get("computing_wall_time_source", f"the previous {previous.name}")
            elif "runs_computed" not in doc and doc.get("study_wall_time_s") is not None:
                out["computing_wall_time_s"] = doc["study_wall_time_s"]
                out["computing_wall_time_source"] = f"the {previous.name} written before invocations were logged"
    if out["computing_wall_time_s"] is None:
        out["computing_wall_time_source"] = "not recorded (the runs predate invocations.jsonl)"
    return out


def input_file(out: Path, name: str) -> Path:
    """An input a study reads (e.g. ``compare.json``): the one in the output folder if it
    exists, else the committed one in ``results/`` (which may not exist either)."""
    return next((p for p in (Path(out) / name, RESULTS / name) if p.exists()), RESULTS / name)


def study_input(command: str, out: Path, name: str, allow_quick: bool) -> Path:
    """:func:`input_file`, refusing a quick (smoke-test) study document unless
    ``allow_quick``: one line on stderr and exit status 2."""
    path = input_file(out, name)
    err = quick_input_error(path, allow_quick)
    if err:
        print(f"{command}: error: {err}", file=sys.stderr)
        sys.exit(2)
    return path


def missing_runs_error(command: str, study) -> bool:
    """If some runs of ``study`` have no finished result, list them on stderr and return
    True (the caller then exits 1 without analysing: no statistic from missing data)."""
    missing = study.missing()
    if not missing:
        return False
    print(f"{command}: {len(missing)} of {len(study.tasks)} runs have no result, so nothing is analysed (no "
          "statistic, no verdict); rerun the same command to retry them:", file=sys.stderr)
    for name, why in missing.items():
        print(f"  {name}: {why.splitlines()[0] if why else ''}", file=sys.stderr)
    return True
