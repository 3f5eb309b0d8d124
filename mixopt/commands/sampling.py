"""Latin hypercube sample of the design space: ``python3 tasks.py run sampling``.

Writes ``results/sampling.{json,md}`` in the form of the paper's Tables 2 and 3 (min, max,
mean, std of every gene and metric, beside the paper's values), and with
``--write-normalisation`` the min-max normalisation the fitness uses
(``mixopt/fitness/data/normalisation.json``). ``--convergence`` also runs the
time-sampling convergence study (metrics at 8..128 samples per cycle; the model uses the
smallest resolution whose metrics change by < 0.5 % when it is doubled).
"""

from __future__ import annotations

import argparse
import sys
import time

from mixopt.commands.common import RESULTS, check_out, markdown_table, write_json
from mixopt.fitness.fitness import default_settings, stored_normalisation_path
from mixopt.problem import load_problem
from mixopt.problem.normalisation import cache_path
from mixopt.problem.problem import default_fingerprint
from mixopt.studies import envelope_convergence, sampling

#: the study's sampler, under the name tests/test_fitness.py reads it by
sample = sampling.sample

def problem_sample(path: str) -> int:
    """Make sure a problem's normalisation sample exists (computed once, cached outside the
    package, keyed by the problem's fingerprint) and print where it is."""
    try:
        problem = load_problem(path)
        fp = problem.fingerprint()
        t0 = time.perf_counter()
        norm = problem.normalisation
    except (ValueError, OSError) as e:
        print(f"sampling: error: {e}", file=sys.stderr)
        return 2
    where = "shipped with the package" if fp == default_fingerprint() else str(cache_path(fp))
    print(f"problem {problem.spec.name!r} (fingerprint {fp}): {problem.settings.samples} designs, "
          f"{time.perf_counter() - t0:.1f} s; sample {where}")
    print(markdown_table(["objective", "min", "max"], [[k, lo, hi] for k, lo, hi in
                                                        zip(norm.objectives, norm.minimum, norm.maximum)]))
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="mixopt sampling", description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=None, help="sample size (default: the problem file's)")
    ap.add_argument("--seed", type=int, default=None, help="seed (default: the problem file's)")
    ap.add_argument("--write-normalisation", action="store_true", help="store the sample's min/max for the fitness")
    ap.add_argument("--convergence", action="store_true", help="also run the time-sampling convergence study")
    ap.add_argument("--envelope-convergence", action="store_true",
                    help="also run the envelope-grid convergence study (results/envelope_convergence.md)")
    ap.add_argument("--out", default=str(RESULTS), help="output folder (default: results/)")
    ap.add_argument("--problem", default=None,
                    help="a problem file: compute (or check) its normalisation sample in the user cache and stop")
    args = ap.parse_args(argv)
    if args.problem is not None:
        return problem_sample(args.problem)
    settings = default_settings()
    n = settings.samples if args.samples is None else args.samples
    seed = settings.seed if args.seed is None else args.seed
    err = None
    if n < 2:
        err = f"--samples must be >= 2, got {n}"
    elif seed < 0:
        err = f"--seed must be >= 0, got {seed}"
    elif args.write_normalisation and (n, seed) != (settings.samples, settings.seed):
        # the shipped sample is the default problem's, keyed by its fingerprint (which holds its
        # problem file's sample size and seed): another sample would be stored under a false key
        err = (f"--write-normalisation stores the default problem's sample: its size and seed are the problem "
               f"file's ({settings.samples}, {settings.seed}), got ({n}, {seed})")
    else:
        err = check_out(args.out)
    if err:
        print(f"sampling: error: {err}", file=sys.stderr)
        return 2
    body, norm = sampling.sampling_study(n, seed, convergence=args.convergence)
    if args.write_normalisation:
        write_json(stored_normalisation_path(), norm.to_json())
        print(f"wrote {stored_normalisation_path()}")
    doc = sampling.document(body)
    sampling.write_outputs(doc, args.out)
    if args.envelope_convergence:
        conv = envelope_convergence.document(envelope_convergence.envelope_convergence_study())
        envelope_convergence.write_outputs(conv, args.out)
        print(envelope_convergence.report(conv))
    print(sampling.report(doc))
    return 0


if __name__ == "__main__":
    sys.exit(main())
