"""How close each QP back-end brings the HQP to the lexicographic optimum (docs/solvers.md).

Runs the seeded stack families of tests/lexicographic.py (the same the test suite runs:
binding inequalities on top with far targets, a slacked inequality level in the middle
over a rank-deficient level, conflicting and rank-deficient equality levels between
inequality levels; damping 0 and 0.05) through ``HQP(solver)`` for every required
back-end and compares each with the independent full-space reference. Prints the table
and rewrites its section of docs/solvers.md (between the markers below).

    .venv/bin/python benchmarks/backend_accuracy.py [--out docs/solvers.md]
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from usm_qp.resolutions import HQP

ROOT = Path(__file__).resolve().parents[1]
BEGIN = "<!-- benchmarks/backend_accuracy.py: begin -->"
END = "<!-- benchmarks/backend_accuracy.py: end -->"


def _lexicographic():
    spec = importlib.util.spec_from_file_location("lexicographic",
                                                  ROOT / "tests" / "lexicographic.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def measure(lx, solver: str, cases, references) -> dict:
    """Worst residual and zeta errors, first-try failures and time for one back-end."""
    worst_res, worst_zeta, retries, other, t = 0.0, 0.0, 0, 0, 0.0
    HQP(solver=solver).solve(cases[0].stack, None)  # warm-up: kernels loaded, back-end too
    for case in cases:
        residuals, zeta = references[case.name]
        t0 = time.perf_counter()
        sol = HQP(solver=solver, damping=case.damping).solve(case.stack, None)
        t += time.perf_counter() - t0
        err = lx.errors(sol.residuals, residuals, lx.level_scales(case.stack))
        worst_res = max(worst_res, float(err.max()))
        if case.unique:
            gap = np.abs(sol.zeta - zeta).max() / (1.0 + np.abs(zeta).max())
            worst_zeta = max(worst_zeta, float(gap))
        retries += sum(d.recovery == "cold retry" for d in sol.degraded)
        other += sum(d.recovery != "cold retry" for d in sol.degraded)
    return {"residual": worst_res, "zeta": worst_zeta, "retries": retries,
            "recovered": other, "ms": 1e3 * t / len(cases)}


def table(lx, results: dict, n_cases: int) -> str:
    """The Markdown table of docs/solvers.md, with its explanation."""
    lines = [f"Worst errors over {n_cases} seeded stacks (tests/lexicographic.py), against "
             "the independent full-space reference. Residual: per level, relative to the "
             "level's scale; zeta: where it is unique (damping > 0 or a full-rank last "
             "level), relative to 1 + |zeta|. 'cold retries': level QPs the back-end "
             "answered only with its retry settings; 'recovered': levels another "
             "back-end or the activation rule answered (must be 0).", "",
             "| back-end | worst residual error | tolerance | worst zeta error | tolerance "
             "| cold retries | recovered | mean solve [ms] |",
             "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for solver, r in results.items():
        res_tol, zeta_tol = lx.TOLERANCES[solver]
        lines.append(f"| {solver} | {r['residual']:.1e} | {res_tol:.0e} | {r['zeta']:.1e} | "
                     f"{zeta_tol:.0e} | {r['retries']} | {r['recovered']} | {r['ms']:.2f} |")
    return "\n".join(lines)


def write_section(path: Path, text: str) -> None:
    """Replace the text between BEGIN and END in ``path`` (appended the first time)."""
    old = path.read_text()
    block = f"{BEGIN}\n{text}\n{END}"
    if BEGIN in old and END in old:
        head, rest = old.split(BEGIN, 1)
        new = head + block + rest.split(END, 1)[1]
    else:
        new = old.rstrip("\n") + "\n\n" + block + "\n"
    path.write_text(new)


def main(argv: list[str] | None = None) -> None:
    """Measure every back-end and rewrite the table of docs/solvers.md."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "solvers.md")
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore")  # back-ends warn about the failures counted here
    lx = _lexicographic()
    cases = lx.cases()
    references = {c.name: lx.lexicographic_reference(c.stack, c.damping) for c in cases}
    results = {s: measure(lx, s, cases, references) for s in lx.SOLVERS}
    text = table(lx, results, len(cases))
    print(text)
    write_section(args.out, text + "\n\nRegenerate with `.venv/bin/python "
                  "benchmarks/backend_accuracy.py`.")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
