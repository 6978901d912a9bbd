"""Results out: the identified aircraft file (the input file with the estimates substituted
and each standard error recorded beside it), the report JSON, and the figures."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np

from ..aero.derivatives import COEFFICIENT_KEYS
from ..aircraft.loader import read_toml
from ..aircraft.schema import key_lines
from ..errors import InputError
from ..linear.derivatives import FORCES, KEYS, VARIABLES, angle_gradient, prime, unprime
from .output_error import INCREMENT
from .result import Estimate

_ANGLE_VARIABLES = ("alpha", "beta", "da", "de", "dr")
_HEADER = re.compile(r"^\s*\[")


def _file_factor(aero_table: dict, key: str) -> float:
    """File value = SI value * factor: per-degree data and textbook sign conventions (the
    inverse of the loader's conversion, ``aero/derivatives.py``)."""
    var = key.split("_", 1)[1] if "_" in key else ""
    factor = 1.0
    if var in _ANGLE_VARIABLES and aero_table.get("derivative_unit") == "per_deg":
        factor *= math.pi / 180.0
    both = aero_table.get("convention", "document")
    if var == "da" and aero_table.get("aileron_convention", both) == "textbook":
        factor = -factor
    if var == "dr" and aero_table.get("rudder_convention", both) == "textbook":
        factor = -factor
    return factor


def _substitute(path, text: str, table: str, entries, exact: bool = False) -> str:
    """``text`` with each ``(key, value, note, old value)`` of ``entries`` written into
    ``[table]`` (12 significant digits, or every digit when ``exact``): the key's line
    replaced (indent kept) as
    ``key = value    # note (was <old>)``, keys the file did not list added at the table's
    end; every other line kept as it was."""
    lines = text.splitlines()
    where = key_lines(text)
    if table not in where:
        raise InputError(f"no [{table}] table to write the estimates into", file=str(path))
    header = where[table] - 1
    end = next((i for i in range(header + 1, len(lines)) if _HEADER.match(lines[i])),
               len(lines))
    while end > header + 1 and not lines[end - 1].strip():
        end -= 1
    added = []
    for key, number, note, was in entries:
        value = repr(number) if exact else f"{number:.12g}"
        line_no = where.get(f"{table}.{key}")
        if line_no is not None and line_no - 1 <= header:
            raise InputError(f"'{key}' of [{table}] is not on a line of its own; the "
                             "identified file cannot be written", file=str(path))
        if line_no is not None:
            old = lines[line_no - 1]
            indent = old[:len(old) - len(old.lstrip())]
            lines[line_no - 1] = f"{indent}{key} = {value}    {note} (was {was})"
        else:
            added.append(f"{key} = {value}    {note} (not in the input file)")
    lines[end:end] = added
    return "\n".join(lines) + "\n"


def identified_aircraft_text(path, estimate: Estimate) -> str:
    """The text of aircraft file ``path`` with every estimated coefficient of its ``[aero]``
    table replaced by the estimate (in the file's units and conventions) and a comment
    beside it: ``Cm_alpha = -0.7012  # identified, std error 0.0031 (was -0.683)``.
    Coefficients the file did not list are added at the end of ``[aero]``; everything else
    (comments, other tables) is kept as it was."""
    data, text = read_toml(path, what="aircraft file")
    aero = data.get("aero")
    if not isinstance(aero, dict) or aero.get("model") != "derivatives":
        raise InputError("an identified aircraft file needs an [aero] table with model = "
                         "\"derivatives\"", file=str(path))
    entries = []
    for name, value, se in zip(estimate.names, estimate.values, estimate.std_errors):
        if name not in COEFFICIENT_KEYS:
            continue
        f = _file_factor(aero, name)
        entries.append((name, float(value * f),
                        f"# identified ({estimate.method}), std error {se * abs(f):.4g}",
                        aero.get(name)))
    return _substitute(path, text, "aero", entries)


INCREMENTS_TABLE = "aero.increments"


def identified_increments_text(path, estimate: Estimate, reference_alpha: float) -> str:
    """The text of aircraft file ``path`` with the ``delta.<coefficient>`` estimates written
    as its ``[aero.increments]`` (docs/aircraft-format.md), each with its standard error
    beside it: added to the entries of the file's own table (in its units and conventions;
    ``reference_alpha`` is then that table's), or as a new table at the end of the file
    about ``reference_alpha`` (rad, the angle of attack the estimates refer to).  Values
    are written to the last digit, so the identified file flies the identified model."""
    data, text = read_toml(path, what="aircraft file")
    aero = data.get("aero")
    if not isinstance(aero, dict):
        raise InputError("an identified aircraft file needs an [aero] table", file=str(path))
    given = aero.get("increments")
    note = f"# identified ({estimate.method}), std error "
    entries = []
    for name, value, se in zip(estimate.names, estimate.values, estimate.std_errors):
        if not name.startswith(INCREMENT):
            continue
        key = name[len(INCREMENT):]
        f = _file_factor(given or {}, key)
        old = (given or {}).get(key)
        entries.append((key, float((old or 0.0) + value * f), f"{note}{se * abs(f):.4g}", old))
    if given is not None:
        return _substitute(path, text, INCREMENTS_TABLE, entries, exact=True)
    lines = [text.rstrip("\n"), "",
             f"[{INCREMENTS_TABLE}]    # identified ({estimate.method}): added to the "
             "[aero] model's coefficients",
             f"reference_alpha = {float(reference_alpha)!r}    # rad: the angle of attack "
             "the increments refer to"]
    lines += [f"{key} = {value!r}    {note_text}" for key, value, note_text, _ in entries]
    return "\n".join(lines) + "\n"


# Velocity columns whose effect a velocity-form file may state as a flow-angle derivative.
_ANGLE_OF = {"w": "alpha", "v": "beta", "wdot": "alphadot", "vdot": "betadot"}


def identified_linear_text(path, estimate: Estimate) -> str:
    """The text of file ``path`` with the estimated dimensional derivatives (SI, in the
    form :func:`~flightdyn.load_linear_model` gives) written into its
    ``[linear_model.derivatives]`` in the file's own terms: its unit system, sign
    conventions and primed moment rows, and, for ``angles_at = "cg"``, a velocity
    derivative the file states as its flow-angle derivative (``Y_beta`` for an estimated
    ``Y_v``) written as that one.  Every written value carries its standard error
    (propagated through these exact linear changes); reading the file back gives the
    estimates.  With primed rows, L'_k and N'_k each hold L_k and N_k, so estimating one
    changes both lines."""
    from ..linear import load_linear_model
    from ..linear.file import file_factors
    data, text = read_toml(path, what="aircraft file")
    d = load_linear_model(path)
    lm = data["linear_model"]
    table = lm.get("derivatives", {})
    units = data.get("aircraft", {}).get("units", "SI")
    factors = file_factors(units, {k: lm.get(f"{k}_convention", "document")
                                   for k in ("aileron", "rudder")})
    primed = lm.get("primed", False)
    mass = d.reference.mass
    n_var = len(VARIABLES)
    given = np.zeros((len(FORCES), n_var))
    for key, value in table.items():
        given[divmod(KEYS.index(key), n_var)] = value
    raw = given * factors                       # SI, unprimed, before any folding
    if primed:
        raw[[3, 5]] = unprime(raw[3], raw[5], mass)
    free = [(n, divmod(KEYS.index(n), n_var), k) for k, n in enumerate(estimate.names)
            if n in KEYS]
    if not free:
        raise InputError("no derivative of the [linear_model] was estimated", file=str(path))
    fold = d.form == "velocity"
    g = angle_gradient(d.reference, (0.0, 0.0, 0.0))
    targets = []     # (file entry, estimated entry, its angle gradient when the file folds)
    for name, (i, j), _ in free:
        var = VARIABLES[j]
        angle = _ANGLE_OF.get(var)
        if fold and angle and name not in table and f"{FORCES[i]}_{angle}" in table:
            a = VARIABLES.index(angle)
            row = g[(a - 12) % 2, :]
            spill = [VARIABLES[c + (j // 6) * 6] for c in range(6)
                     if c != j % 6 and abs(row[c]) > 1e-12 * abs(row[j % 6])]
            if spill:
                raise InputError(
                    f"{name} was estimated, but the file states that effect as "
                    f"{FORCES[i]}_{angle}, which at this trim in {d.axes} axes also enters "
                    + ", ".join(f"{FORCES[i]}_{s}" for s in spill) + f"; give {name} in "
                    f"place of {FORCES[i]}_{angle} in the file (the same effect) to write "
                    "the identified file", file=str(path))
            targets.append(((i, a), (i, j), row[j % 6]))
        else:
            targets.append(((i, j), (i, j), None))

    def file_values(theta):
        new = raw.copy()
        for ((fi, fj), (i, j), gain), (_, _, k) in zip(targets, free):
            if gain is not None:               # angle entries first: they fold
                other = new[fi, fj ^ 1] * g[(fj - 11) % 2, j % 6]
                new[fi, fj] = (theta[k] - raw[i, j] - other) / gain
        for ((fi, fj), (i, j), gain), (_, _, k) in zip(targets, free):
            if gain is None:
                folded = 0.0
                if fold and j < 12:
                    block = 12 if j < 6 else 14
                    folded = new[i, block:block + 2] @ g[:, j % 6]
                new[fi, fj] = theta[k] - folded
        if primed:
            new[[3, 5]] = prime(new[3], new[5], mass)
        return new / factors

    theta = np.asarray(estimate.values, float)
    base = file_values(theta)
    back = base * factors                      # read back as the loader does
    if primed:
        back[[3, 5]] = unprime(back[3], back[5], mass)
    if fold:
        back[:, :6] += back[:, 12:14] @ g
        back[:, 6:12] += back[:, 14:16] @ g
    for name, ij, k in free:
        if not abs(back[ij] - theta[k]) <= 1e-9 * max(abs(theta[k]), 1e-300):
            raise InputError(f"{name}: the file's form of this derivative (its flow-angle "
                             "terms at this trim) cannot hold the estimate exactly; give "
                             f"{name} itself in the file", file=str(path))
    jac = []
    for k in range(len(theta)):
        h = max(abs(theta[k]), float(estimate.std_errors[k]), 1e-300)
        step = theta.copy()
        step[k] += h
        jac.append((file_values(step) - base) / h)
    jac = np.stack(jac, axis=-1)               # (6, 20, n): the map is affine
    cov = np.asarray(estimate.covariance, float)
    var = np.einsum("ijk,kl,ijl->ij", jac, cov, jac)
    estimated = {targets[n][0]: name for n, (name, _, _) in enumerate(free)}
    changed = {ij for ij in zip(*np.nonzero(np.any(jac != 0.0, axis=-1)))}
    entries = []
    for ij in sorted(set(estimated) | changed):
        key = KEYS[ij[0] * n_var + ij[1]]
        se = f"std error {math.sqrt(max(var[ij], 0.0)):.4g}"
        if ij in estimated:
            note = f"# identified ({estimate.method}), {se}"
        else:
            partner = f"{FORCES[3 if ij[0] == 5 else 5]}_{VARIABLES[ij[1]]}"
            note = f"# primed: changed with the identified {partner}, {se}"
        entries.append((key, float(base[ij]), note, table.get(key)))
    return _substitute(path, text, "linear_model.derivatives", entries)


def _rebase_files(text: str, source, dest_dir) -> str:
    """``text`` (aircraft file ``source`` with estimates substituted) with every string
    value that names a file relative to ``source``'s folder (table CSVs, DAVE-ML files, an
    AVL geometry) written as that file's absolute path, so the file written into
    ``dest_dir`` reads the same files; ``text`` itself when the folder is the same."""
    source_dir = Path(source).resolve().parent
    if source_dir == Path(dest_dir).resolve():
        return text
    data, _ = read_toml(source, what="aircraft file")
    where = key_lines(text)
    lines = text.splitlines()

    def rebase(value, dotted):
        if isinstance(value, dict):
            for key, item in value.items():
                rebase(item, f"{dotted}.{key}" if dotted else key)
        elif isinstance(value, list):
            for item in value:
                rebase(item, dotted)
        elif (isinstance(value, str) and value and not Path(value).is_absolute()
              and (source_dir / value).is_file() and dotted in where):
            new = json.dumps(str((source_dir / value).resolve()))
            for n in range(where[dotted] - 1, len(lines)):
                for quoted in (json.dumps(value), f"'{value}'"):
                    if quoted in lines[n]:
                        lines[n] = lines[n].replace(quoted, new, 1)
                        return

    rebase(data, "")
    return "\n".join(lines) + "\n"


def write_results(out_dir, estimate: Estimate, *, aircraft_path=None, plots: bool = True,
                  stem: str = "identified") -> list[Path]:
    """Write ``report.json``, the identified aircraft file (when ``aircraft_path`` is given
    and an aero coefficient of its derivative model, an increment ``delta.<coefficient>``
    of another model, or a derivative of its ``[linear_model]`` was estimated) and the
    figures (``fit.png``, ``residuals.png``, ``estimates.png``) into ``out_dir``; each file
    appears whole or not at all.  Returns the paths written."""
    from ..io.files import write_json, write_text
    out = Path(out_dir)
    written = [write_json(out / "report.json", estimate.as_dict())]
    increments = estimate.metadata.get("increments_reference_alpha")
    text = None
    if aircraft_path is not None and increments is not None:
        text = identified_increments_text(aircraft_path, estimate, increments)
    elif aircraft_path is not None and any(n in COEFFICIENT_KEYS for n in estimate.names):
        text = identified_aircraft_text(aircraft_path, estimate)
    elif aircraft_path is not None and any(n in KEYS for n in estimate.names):
        text = identified_linear_text(aircraft_path, estimate)
    if text is not None:
        written.append(write_text(out / f"{stem}.toml",
                                  _rebase_files(text, aircraft_path, out)))
    if plots:
        from ..io.identify_plots import plot_estimates, plot_fit, plot_residuals
        written += [plot_fit(estimate, out / "fit.png"),
                    plot_residuals(estimate, out / "residuals.png"),
                    plot_estimates(estimate, out / "estimates.png")]
    return written
