"""AVL (Mark Drela's vortex-lattice code) through the ``optvl`` package.

:class:`AvlGeometry` describes a ``.avl`` geometry file (and an optional ``.mass`` file);
:class:`AvlSession` wraps one ``optvl.OVLSolver`` for it and returns force and moment
coefficients and AVL's own stability and control derivatives.

Frames and signs
----------------
Everything returned follows the flightdyn convention: stability axes x forward (the
projection of the relative wind on the aircraft symmetry plane), y right, z down; body
axes x forward, y right, z down.  AVL's *geometry* axes (x aft, y right, z up) appear
only in the geometry description (``xyz_ref``, :attr:`MassProperties.cg`).  optvl runs
AVL with its default "standard" axis orientation (``LNASA_SA``: X forward, Z down), in
which AVL reports

======  =====================  =================================================
key     AVL quantity           meaning
======  =====================  =================================================
CL      ``CLtot``              force along -z_stability (lift)
CD      ``CDtot``              force along -x_stability (drag, incl. ``CDp``)
CY      ``CYtot``              force along +y (same axis in body and stability)
Cl      ``Cl'tot``             rolling moment about +x_stability (right wing down)
Cm      ``Cmtot``              pitching moment about +y (nose up)
Cn      ``Cn'tot``             yawing moment about +z_stability (nose right)
======  =====================  =================================================

and the body-axis set ``CX_body, CY_body, CZ_body, Cl_body, Cm_body, Cn_body`` (AVL's
``CXtot ... Cntot`` in the standard orientation).  AVL's stability axes are rotated from
the body axes by alpha only, never by beta: at beta != 0, CD and CL are *not* the
wind-axis drag and lift (use the body-axis set, or rotate, when beta matters).  The two
sets are exact rotations of each other by alpha, except that AVL adds the constant
``CDp`` to CD in full but resolves it along the wind in the body set and in CY
(``CY`` contains ``-CDp sin(beta)``): they differ by ``CDp (1 - cos beta)``.

The rates are stability-axis rates, ``phat = p_s b / (2 V)``, ``qhat = q c / (2 V)``,
``rhat = r_s b / (2 V)``, exactly AVL's ``p'b/2V``, ``qc/2V``, ``r'b/2V`` constraints.
The signs were checked against physics on the bundled :func:`lightplane`: roll, pitch
and yaw damping (``Cl_p, Cm_q, Cn_r < 0``), ``Cl_r > 0`` and ``CY_r > 0`` (yaw to the
right speeds up the left wing and pushes the fin to the right), weathercock stability
``Cn_beta > 0`` with beta > 0 for wind from the right, dihedral effect ``Cl_beta < 0``.

Angles and control deflections are radians at this interface (AVL works in degrees;
the conversion happens inside).  Derivatives are AVL's own (computed with the solution,
not by differencing), per radian; ``CY_beta`` is corrected by ``-CDp cos(beta)``, the
profile-drag side force that optvl 2.5.0's derivative leaves out but ``CY`` contains.
A control's sign is the one its ``.avl`` file gives it (AVL: positive deflection rotates
the surface about its hinge vector by the right-hand rule, times the CONTROL gain).

Moments are taken about ``AvlSession.moment_ref``, by default the ``Xref Yref Zref`` of
the ``.avl`` file -- also when a ``.mass`` file is loaded (AVL itself would switch to the
mass file's CG), so the coefficients depend on the ``.avl`` content only and
:attr:`AvlGeometry.sha256` identifies them.  AVL applies the constant ``CDp`` drag at
the moment reference, so it adds no moment wherever that is.

Lengths are meters: a ``.avl`` file carries no unit, so its lengths are taken as meters
unless the ``.mass`` file declares another ``Lunit``.
"""

from __future__ import annotations

import hashlib
import math
import os
import sys
import tempfile
from collections.abc import Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import FlightdynError, InputError, closest

__all__ = ["AvlError", "AvlGeometry", "AvlSession", "LIGHTPLANE_AVL", "LIGHTPLANE_MASS",
           "MassProperties", "lightplane", "read_mass_file"]

DEG = math.pi / 180.0

DATA_DIR = Path(__file__).resolve().parent.parent / "data"
LIGHTPLANE_AVL = DATA_DIR / "lightplane.avl"
LIGHTPLANE_MASS = DATA_DIR / "lightplane.mass"

# flightdyn coefficient name -> optvl total-force key (stability axes, then body axes)
_STABILITY_KEYS = {"CL": "CL", "CD": "CD", "CY": "CY", "Cl": "Cl'", "Cm": "Cm", "Cn": "Cn'"}
_BODY_KEYS = {"CX_body": "CX", "CY_body": "CY", "CZ_body": "CZ",
              "Cl_body": "Cl", "Cm_body": "Cm", "Cn_body": "Cn"}
# flightdyn variable name -> optvl stability-derivative variable name
_STATE_VARS = {"alpha": "alpha", "beta": "beta", "p": "p'", "q": "q'", "r": "r'"}

# keywords whose next significant line is data (AVL matches the first 4 characters)
_ONE_DATA_LINE = {"YDUP", "INDE", "COMP", "SCAL", "TRAN", "ANGL", "SECT", "BSEC", "NACA",
                  "AFIL", "BFIL", "CDCL", "CLAF", "CONT", "DESI"}
_TWO_DATA_LINES = {"SURF", "BODY"}


class AvlError(FlightdynError):
    """AVL produced no solution, or read a file differently from flightdyn."""


# --------------------------------------------------------------------------- geometry


@dataclass(frozen=True)
class AvlGeometry:
    """An AVL geometry file and what flightdyn needs to know about it.

    Build it with :meth:`from_file`.

    Attributes
    ----------
    avl_path : Path
        Absolute path of the ``.avl`` file.
    mass_path : Path or None
        Absolute path of the ``.mass`` file, if any.
    sha256 : str
        Hex SHA-256 of the ``.avl`` file bytes; when the file references airfoil or body
        files (``AFILE``/``BFILE``) their bytes are hashed after it, in file order.  For
        a self-contained file it is exactly ``sha256(file bytes)``.  Coefficients from
        :class:`AvlSession` (default moment reference) depend on nothing else.
    title : str
        First line of the file.
    sref, bref, cref : float
        Reference area (m^2), span (m) and chord (m) from the file header.
    xyz_ref : tuple of float
        Moment reference point ``Xref, Yref, Zref`` (m) in AVL geometry axes (x aft,
        y right, z up).
    cdp : float
        Constant profile drag coefficient ``CDp`` of the header (0 when absent).
    mach : float
        Default Mach number of the header (:class:`AvlSession` uses its ``mach``
        argument instead).
    control_names : tuple of str
        Control variables in AVL's order (order of first declaration).
    length_unit : float
        Meters per AVL length unit: the mass file's ``Lunit``, else 1.
    """

    avl_path: Path
    mass_path: Path | None
    sha256: str
    title: str
    sref: float
    bref: float
    cref: float
    xyz_ref: tuple[float, float, float]
    cdp: float
    mach: float
    control_names: tuple[str, ...]
    length_unit: float = 1.0

    @classmethod
    def from_file(cls, avl_path: str | os.PathLike, mass_path: str | os.PathLike | None = None,
                  ) -> AvlGeometry:
        """Read the header and control declarations of an AVL geometry file.

        Parameters
        ----------
        avl_path : path-like
            The ``.avl`` file.
        mass_path : path-like, optional
            The matching ``.mass`` file (used for its ``Lunit`` and loaded into AVL).

        Raises
        ------
        InputError
            The file is missing, its header is malformed, a CONTROL line would stop AVL,
            or a referenced AFILE/BFILE does not exist (AVL would silently use a flat
            plate or drop the body instead).
        """
        path = Path(avl_path).expanduser().resolve()
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise InputError(f"cannot read AVL geometry file: {exc.strerror}", file=str(path))
        parsed = _parse_avl(data.decode("utf-8", errors="replace"), str(path))
        digest = hashlib.sha256(data)
        for ref in parsed["files"]:
            ref_path = _resolve_reference(ref, path.parent)
            if ref_path is None:
                raise InputError(f"referenced file '{ref}' not found (looked next to the "
                                 f"geometry file and in the working directory)", file=str(path))
            digest.update(ref_path.read_bytes())

        mpath, lunit = None, 1.0
        if mass_path is not None:
            mpath = Path(mass_path).expanduser().resolve()
            lunit = read_mass_file(mpath).length_unit
        sref, cref, bref = parsed["sref"], parsed["cref"], parsed["bref"]
        return cls(avl_path=path, mass_path=mpath, sha256=digest.hexdigest(),
                   title=parsed["title"], sref=sref * lunit**2, bref=bref * lunit,
                   cref=cref * lunit, xyz_ref=tuple(v * lunit for v in parsed["xyz_ref"]),
                   cdp=parsed["cdp"], mach=parsed["mach"],
                   control_names=tuple(parsed["controls"]), length_unit=lunit)


def lightplane(with_mass: bool = True) -> AvlGeometry:
    """The bundled original four-seat light airplane (``data/lightplane.avl``).

    Controls in flightdyn's sign convention: ``aileron`` (+: left trailing edge down,
    rolls right, Cl_da > 0), ``elevator`` (+: trailing edge down, Cm_de < 0), ``rudder``
    (+: trailing edge right, nose right, Cn_dr > 0).
    """
    return AvlGeometry.from_file(LIGHTPLANE_AVL, LIGHTPLANE_MASS if with_mass else None)


def _significant_lines(text: str):
    """(line number, line) of what AVL's RDLINE returns: comments (``#`` or ``!`` in
    column 1) and blank lines skipped, leading blanks stripped, ``!`` comments cut."""
    for number, raw in enumerate(text.splitlines(), start=1):
        if raw[:1] in ("#", "!") or not raw.strip():
            continue
        line = raw.lstrip()
        cut = line.find("!")
        if cut > 0:
            line = line[:cut]
        yield number, line.rstrip()


def _numbers(line: str, count: int, what: str, file: str, number: int) -> list[float]:
    """The first ``count`` numbers of a line (Fortran list-directed style)."""
    tokens = line.replace(",", " ").split()
    try:
        values = [float(t.replace("d", "e").replace("D", "e")) for t in tokens[:count]]
    except ValueError:
        values = []
    if len(values) < count or not all(math.isfinite(v) for v in values):
        raise InputError(f"expected {count} number(s) for {what}, got '{line}'",
                         file=file, line=number)
    return values


def _parse_avl(text: str, file: str) -> dict:
    """Header, control names and referenced files of an AVL geometry file."""
    lines = list(_significant_lines(text))
    if len(lines) < 5:
        raise InputError("not an AVL geometry file: the header needs title, Mach, "
                         "symmetry, Sref/Cref/Bref and Xref/Yref/Zref lines", file=file)
    title = lines[0][1]
    mach = _numbers(lines[1][1], 1, "Mach", file, lines[1][0])[0]
    sym_tokens = lines[2][1].replace(",", " ").split()
    try:
        iysym = int(sym_tokens[0])
        int(sym_tokens[1]), float(sym_tokens[2])
    except (ValueError, IndexError):
        raise InputError(f"expected 'iYsym iZsym Zsym' (two integers and a number), got "
                         f"'{lines[2][1]}'", file=file, line=lines[2][0])
    sref, cref, bref = _numbers(lines[3][1], 3, "Sref Cref Bref", file, lines[3][0])
    xyz_ref = tuple(_numbers(lines[4][1], 3, "Xref Yref Zref", file, lines[4][0]))
    for name, value in (("Sref", sref), ("Cref", cref), ("Bref", bref)):
        if value <= 0.0:
            raise InputError(f"{name} must be positive, got {value}", file=file,
                             line=lines[3][0])
    rest = lines[5:]
    cdp = 0.0
    if rest:
        try:
            cdp = float(rest[0][1].replace(",", " ").split()[0])
            rest = rest[1:]
        except ValueError:
            pass

    controls: list[str] = []
    files: list[str] = []
    i = 0
    while i < len(rest):
        number, line = rest[i]
        key = line[:4].upper().ljust(4)
        if key == "EOF ":
            break
        if key == "AIRF":                 # coordinates follow until a non-number line
            i += 1
            while i < len(rest) and _is_pair(rest[i][1]):
                i += 1
            continue
        if key in _TWO_DATA_LINES:
            i += 3
            continue
        if key not in _ONE_DATA_LINE:
            i += 1
            continue
        if i + 1 >= len(rest):
            raise InputError(f"keyword '{line}' is missing its data line", file=file,
                             line=number)
        dnum, data = rest[i + 1]
        if key == "CONT":
            name, _, tail = data.partition(" ")
            tokens = tail.replace(",", " ").split()[:6]
            try:
                [float(t) for t in tokens]
            except ValueError:
                raise InputError(f"bad CONTROL line '{data}': expected 'name gain Xhinge "
                                 f"hx hy hz SgnDup'", file=file, line=dnum)
            if name not in controls:
                controls.append(name)
        elif key in ("AFIL", "BFIL"):
            ref = data.split('"')[1] if data.count('"') >= 2 else data.strip()
            files.append(ref)
        elif key == "YDUP" and iysym != 0:
            ydup = _numbers(data, 1, "YDUPLICATE", file, dnum)[0]
            if ydup == 0.0:
                raise InputError("YDUPLICATE 0.0 together with iYsym != 0 (AVL stops on "
                                 "this redundant symmetry)", file=file, line=dnum)
        i += 2
    return {"title": title, "mach": mach, "sref": sref, "cref": cref, "bref": bref,
            "xyz_ref": xyz_ref, "cdp": cdp, "controls": controls, "files": files}


def _is_pair(line: str) -> bool:
    tokens = line.replace(",", " ").split()
    try:
        float(tokens[0]), float(tokens[1])
    except (ValueError, IndexError):
        return False
    return True


def _resolve_reference(name: str, base: Path) -> Path | None:
    for candidate in (base / name, Path(name)):
        if candidate.is_file():
            return candidate.resolve()
    return None


# ------------------------------------------------------------------------------ mass


@dataclass(frozen=True, eq=False)
class MassProperties:
    """Total mass properties of an AVL ``.mass`` file, in SI.

    Attributes
    ----------
    mass : float
        Total mass (kg).
    cg : tuple of float
        Centre of gravity (m) in AVL geometry axes (x aft, y right, z up), comparable
        with :attr:`AvlGeometry.xyz_ref`.
    inertia : numpy.ndarray
        3x3 inertia tensor about the CG (kg m^2) in flightdyn body axes (x forward,
        y right, z down): ``[[Ixx, -Ixy, -Ixz], [-Ixy, Iyy, -Iyz], [-Ixz, -Iyz, Izz]]``
        with the products ``Ixy = int(x y dm)`` etc.
    g, rho : float or None
        Gravity (m/s^2) and air density (kg/m^3) declared in the file, if any (AVL's
        eigenmode and trim menus use them; flightdyn does not).
    length_unit : float
        The file's ``Lunit`` (m per file length unit).
    """

    mass: float
    cg: tuple[float, float, float]
    inertia: np.ndarray
    g: float | None = None
    rho: float | None = None
    length_unit: float = 1.0

    @property
    def Ixx(self) -> float:                       # noqa: N802  (aeronautical symbol)
        return float(self.inertia[0, 0])

    @property
    def Iyy(self) -> float:                       # noqa: N802
        return float(self.inertia[1, 1])

    @property
    def Izz(self) -> float:                       # noqa: N802
        return float(self.inertia[2, 2])

    @property
    def Ixz(self) -> float:                       # noqa: N802
        """Body-axis product of inertia ``int(x z dm)`` (x forward, z down)."""
        return float(-self.inertia[0, 2])


def read_mass_file(path: str | os.PathLike) -> MassProperties:
    """Total mass, CG and inertia of an AVL ``.mass`` file, as AVL's MASGET computes them.

    Lines starting with ``#`` or ``!`` are comments; ``Lunit/Munit/Tunit/g/rho = value``
    set units and constants; a ``*`` line sets column multipliers and a ``+`` line column
    adders for the following lines; every other line is
    ``mass x y z [Ixx Iyy Izz [Ixy Ixz Iyz]]`` (own inertias about the item's CG, in AVL
    geometry axes), with ``!`` starting an end-of-line comment.

    Raises
    ------
    InputError
        Missing file, a bad line (which AVL would skip with only a printed warning), or
        no mass at all.
    """
    path = Path(path).expanduser()
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise InputError(f"cannot read AVL mass file: {exc.strerror}", file=str(path))
    fac, add = [1.0] * 10, [0.0] * 10
    units = {"Lunit": 1.0, "Munit": 1.0, "Tunit": 1.0}
    consts: dict[str, float] = {}
    rows = []
    for number, raw in enumerate(text.splitlines(), start=1):
        if raw[:1] in ("#", "!") or not raw.strip():
            continue
        line = raw.split("!", 1)[0]
        if raw[:1] in ("*", "+"):
            values = _floats(line[1:], str(path), number)
            target = fac if raw[:1] == "*" else add
            target[:len(values)] = values[:10]
            continue
        eq = line.find("=")
        if eq > 0:
            head, value = line[:eq], line[eq + 1:].split()
            # AVL's order of tests: 'Lunit', 'Munit', 'Tunit', then any 'g', then 'rho'
            key = next((k for k in ("Lunit", "Munit", "Tunit", "g", "rho") if k in head), None)
            if key is None or not value:
                raise InputError(f"unknown setting '{line.strip()}'", file=str(path),
                                 line=number)
            v = _floats(value[0], str(path), number)[0]
            (units if key in units else consts)[key] = v
            continue
        values = (_floats(line, str(path), number) + [0.0] * 10)[:10]
        rows.append([f * v + a for f, v, a in zip(fac, values, add)])
    if not rows:
        raise InputError("no mass lines", file=str(path))
    r = np.array(rows)
    m = r[:, 0]
    total = float(m.sum())
    if total <= 0.0:
        raise InputError(f"total mass must be positive, got {total}", file=str(path))
    cg = (m[:, None] * r[:, 1:4]).sum(axis=0) / total
    d = r[:, 1:4] - cg
    ixx = r[:, 4].sum() + (m * (d[:, 1]**2 + d[:, 2]**2)).sum()
    iyy = r[:, 5].sum() + (m * (d[:, 0]**2 + d[:, 2]**2)).sum()
    izz = r[:, 6].sum() + (m * (d[:, 0]**2 + d[:, 1]**2)).sum()
    pxy = r[:, 7].sum() + (m * d[:, 0] * d[:, 1]).sum()
    pxz = r[:, 8].sum() + (m * d[:, 0] * d[:, 2]).sum()
    pyz = r[:, 9].sum() + (m * d[:, 1] * d[:, 2]).sum()
    # AVL geometry axes -> body axes: x_b = -x, y_b = y, z_b = -z
    bxy, bxz, byz = -pxy, pxz, -pyz
    lu, mu, tu = units["Lunit"], units["Munit"], units["Tunit"]
    inertia = np.array([[ixx, -bxy, -bxz], [-bxy, iyy, -byz], [-bxz, -byz, izz]]) * mu * lu**2
    inertia.setflags(write=False)
    g, rho = consts.get("g"), consts.get("rho")
    return MassProperties(mass=total * mu, cg=tuple(float(c) * lu for c in cg),
                          inertia=inertia,
                          g=None if g is None else g * lu / tu**2,
                          rho=None if rho is None else rho * mu / lu**3,
                          length_unit=lu)


def _floats(text: str, file: str, number: int) -> list[float]:
    tokens = text.replace(",", " ").split()
    try:
        return [float(t.replace("d", "e").replace("D", "e")) for t in tokens]
    except ValueError:
        raise InputError(f"bad number in '{text.strip()}'", file=file, line=number)


# ---------------------------------------------------------------------------- session


class AvlSession:
    """One AVL solver instance (an ``optvl.OVLSolver``) for one geometry.

    Parameters
    ----------
    geometry : AvlGeometry or path-like
        The geometry (a path is read with :meth:`AvlGeometry.from_file`, no mass file).
    moment_ref : sequence of 3 float, optional
        Moment reference point (m, AVL geometry axes); default ``geometry.xyz_ref``.

    Raises
    ------
    InputError
        AVL could not read the geometry, or it has no lifting surface.

    Notes
    -----
    optvl is silent by default (``OVLSolver(debug=False)`` keeps AVL's verbose output
    off), and the flow conditions are checked against AVL's limits before AVL sees them,
    so AVL prints only when it cannot read a file.  A session is not thread-safe;
    separate sessions are independent (optvl loads a private copy of the Fortran library
    per solver).  Each call costs one AVL solve (it rebuilds the influence matrix);
    ``solve_count`` counts them (how callers tell a cached result from a fresh one).
    """

    def __init__(self, geometry: AvlGeometry | str | os.PathLike, *,
                 moment_ref: tuple[float, float, float] | None = None):
        from optvl import OVLSolver

        if not isinstance(geometry, AvlGeometry):
            geometry = AvlGeometry.from_file(geometry)
        self.geometry = geometry
        # AVL opens AFILE/BFILE names relative to the working directory: load from the
        # geometry's folder so that they resolve next to the .avl file.
        cwd = os.getcwd()
        try:
            os.chdir(geometry.avl_path.parent)
            mass = str(geometry.mass_path) if geometry.mass_path is not None else None
            with _temp_dir_off_path():
                solver = OVLSolver(geo_file=str(geometry.avl_path), mass_file=mass)
        finally:
            os.chdir(cwd)
        if not solver.get_avl_fort_arr("CASE_L", "LGEO"):
            raise InputError("AVL could not read this geometry (AVL names the bad line on "
                             "the console)", file=str(geometry.avl_path))
        if solver.get_mesh_size() == 0:
            raise InputError("the geometry has no lifting surface", file=str(geometry.avl_path))
        names = tuple(solver.get_control_names())
        if names != geometry.control_names:
            raise AvlError(f"AVL read controls {names} from {geometry.avl_path}, "
                           f"flightdyn read {geometry.control_names}")
        ref = solver.get_reference_data()
        lu = geometry.length_unit
        expect = (geometry.sref / lu**2, geometry.cref / lu, geometry.bref / lu)
        if not np.allclose((ref["Sref"], ref["Cref"], ref["Bref"]), expect, rtol=1e-9):
            raise AvlError(f"AVL read a different header from {geometry.avl_path}")
        ref_point = geometry.xyz_ref if moment_ref is None else moment_ref
        self.moment_ref = tuple(float(v) for v in ref_point)
        if len(self.moment_ref) != 3 or not all(map(math.isfinite, self.moment_ref)):
            raise InputError(f"moment_ref must be 3 finite numbers, got {moment_ref}")
        for key, value in zip(("X cg", "Y cg", "Z cg"), self.moment_ref):
            solver.set_parameter(key, value / lu)
        self._solver = solver
        self._mach: float | None = None
        self.solve_count = 0

    @property
    def vortex_count(self) -> int:
        """Number of horseshoe vortices in AVL's lattice."""
        return int(self._solver.get_mesh_size())

    # ----------------------------------------------------------------- public API

    def coefficients(self, alpha: float, beta: float = 0.0, phat: float = 0.0,
                     qhat: float = 0.0, rhat: float = 0.0,
                     controls: Mapping[str, float] | None = None,
                     mach: float = 0.0) -> dict[str, float]:
        """Total force and moment coefficients at one flow condition.

        Parameters
        ----------
        alpha, beta : float
            Angle of attack and sideslip (rad); beta > 0 is wind from the right.
        phat, qhat, rhat : float
            Stability-axis rates ``p b/(2V)``, ``q c/(2V)``, ``r b/(2V)``.
        controls : mapping of str to float, optional
            Deflections (rad) keyed by AVL control name; missing controls are zero.
        mach : float
            Mach number for AVL's Prandtl-Glauert correction (0 <= mach < 1).

        Returns
        -------
        dict of str to float
            ``CL, CD, CY, Cl, Cm, Cn`` in stability axes and ``CX_body, CY_body,
            CZ_body, Cl_body, Cm_body, Cn_body`` in body axes (module docstring).

        Raises
        ------
        InputError
            Non-finite input, unknown control name, Mach outside [0, 1), or a condition
            beyond AVL's limits: |alpha|, |beta| > 1 rad, a body-axis rate component
            above ``5 V / Bref``.
        AvlError
            AVL produced no solution anyway.
        """
        self._solve(alpha, beta, phat, qhat, rhat, controls, mach)
        return self._totals()

    def stability_derivatives(self, alpha: float, beta: float = 0.0,
                              controls: Mapping[str, float] | None = None,
                              mach: float = 0.0) -> dict[str, float]:
        """AVL's own stability and control derivatives at zero rates.

        Parameters are those of :meth:`coefficients`.

        Returns
        -------
        dict of str to float
            The coefficients of :meth:`coefficients` at that point, plus
            ``"<C>_<v>"`` for C in CL, CD, CY, Cl, Cm, Cn and v in alpha, beta (per rad)
            and p, q, r (per unit phat, qhat, rhat), all stability axes; ``"<C>_d:<name>"``
            per control (per rad), one key per AVL control; ``static_margin``
            (``-Cm_alpha/CL_alpha``, fraction of cref) and ``x_np`` (neutral point, m,
            AVL geometry x, aft positive).
        """
        self._solve(alpha, beta, 0.0, 0.0, 0.0, controls, mach)
        s = self._solver
        out = self._totals()
        sd = s.get_stab_derivs()
        for coef, avl_coef in _STABILITY_KEYS.items():
            for var, avl_var in _STATE_VARS.items():
                out[f"{coef}_{var}"] = float(sd[f"d{avl_coef}/d{avl_var}"])
        # optvl 2.5.0's CY_beta leaves out the side force of the constant profile drag
        # (CYtot contains -CDp*sin(beta), AVL's derivative misses its -CDp*cos(beta)).
        cdp = float(s.get_avl_fort_arr("CASE_R", "CDREF"))
        out["CY_beta"] -= cdp * math.cos(float(beta))
        cd = s.get_control_stab_derivs()
        for name in self.geometry.control_names:
            for coef, avl_coef in _STABILITY_KEYS.items():
                # AVL's control derivatives are per degree of deflection
                out[f"{coef}_d:{name}"] = float(cd[f"d{avl_coef}/d{name}"]) / DEG
        out["static_margin"] = float(sd["static margin"])
        out["x_np"] = float(sd["neutral point"]) * self.geometry.length_unit
        return out

    # ------------------------------------------------------------------ internals

    def _solve(self, alpha, beta, phat, qhat, rhat, controls, mach) -> None:
        names = ("alpha", "beta", "phat", "qhat", "rhat", "mach")
        values = []
        for name, value in zip(names, (alpha, beta, phat, qhat, rhat, mach)):
            values.append(_finite(value, name))
        alpha, beta, phat, qhat, rhat, mach = values
        if not 0.0 <= mach < 1.0:
            raise InputError(f"mach must be in [0, 1) for AVL, got {mach}")
        # AVL's own limits (EXEC): |alpha|, |beta| <= 1 rad and each body-axis rate
        # component |omega_i| <= 5/Bref (per unit speed); checked here so that AVL never
        # has to refuse (it would print to the console and leave no solution).
        for name, angle in (("alpha", alpha), ("beta", beta)):
            if abs(angle) > 1.0:
                raise InputError(f"|{name}| must not exceed 1 rad (57.3 deg) for AVL, "
                                 f"got {angle / DEG:.6g} deg")
        ca, sa = math.cos(alpha), math.sin(alpha)
        b, c = self.geometry.bref, self.geometry.cref
        body_rates = (2 * (phat * ca - rhat * sa) / b, 2 * qhat / c,
                      2 * (phat * sa + rhat * ca) / b)
        if max(abs(w) for w in body_rates) > 5.0 / b:
            raise InputError(f"rates (phat, qhat, rhat) = ({phat:.6g}, {qhat:.6g}, "
                             f"{rhat:.6g}) exceed AVL's limit |omega_body| Bref / V <= 5")
        deflections = dict.fromkeys(self.geometry.control_names, 0.0)
        for name, value in (controls or {}).items():
            if name not in deflections:
                raise InputError(f"unknown control '{name}'" + closest(name, deflections)
                                 + f"; {self.geometry.avl_path.name} has "
                                 f"{', '.join(deflections) or 'no controls'}")
            deflections[name] = _finite(value, f"deflection of '{name}'")

        s = self._solver
        if mach != self._mach:
            s.set_parameter("Mach", mach)
            self._mach = mach
        s.set_variable("alpha", alpha / DEG)
        s.set_variable("beta", beta / DEG)
        s.set_variable("roll rate", phat)
        s.set_variable("pitch rate", qhat)
        s.set_variable("yaw rate", rhat)
        for name, value in deflections.items():
            s.set_control_deflection(name, value / DEG)
        s.set_avl_fort_arr("CASE_L", "LSOL", False)
        s.execute_run()
        self.solve_count += 1
        if not s.get_avl_fort_arr("CASE_L", "LSOL"):
            raise AvlError(f"AVL found no solution at alpha={alpha / DEG:.6g} deg, "
                           f"beta={beta / DEG:.6g} deg, rates=({phat:.6g}, {qhat:.6g}, "
                           f"{rhat:.6g}), controls={controls or {}}, mach={mach}")

    def _totals(self) -> dict[str, float]:
        f = self._solver.get_total_forces()
        out = {key: float(f[avl]) for key, avl in _STABILITY_KEYS.items()}
        out.update({key: float(f[avl]) for key, avl in _BODY_KEYS.items()})
        return out


@contextmanager
def _temp_dir_off_path():
    """Hide the temporary-files folder from ``sys.path`` while optvl loads its private copy
    of AVL: optvl creates a package folder there and refuses ("tmp directory collision")
    when that folder is already importable, as it is for a script run from the
    temporary-files folder."""
    tmp = os.path.realpath(tempfile.gettempdir())
    saved = list(sys.path)
    sys.path[:] = [p for p in saved if os.path.realpath(p or os.getcwd()) != tmp]
    try:
        yield
    finally:
        sys.path[:] = saved


def _finite(value, what: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a number, got {value!r}")
    if not math.isfinite(v):
        raise InputError(f"{what} must be finite, got {value}")
    return v
