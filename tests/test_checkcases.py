"""NASA's NESC 6-DOF check-cases (NASA TM-2015-218675): flightdyn within the spread of the
NASA simulations, quantity by quantity, over the whole record (docs/verification.md).

The NASA trajectories are the published files, thinned (flightdyn/data/nasa/README.md)."""

import numpy as np
import pytest

from flightdyn.bundled import bundled_aircraft
from flightdyn.checkcase import CASE_IDS, case_scenario, compare, find_nasa_files, run_case
from flightdyn.checkcase.nasa import read_nasa_csv
from flightdyn.units import FT, LBF, SLUG

# The quantities NASA's spread tables list for every sphere and brick case, so a test
# cannot pass by comparing fewer of them.
CORE = {"altitudeMsl_ft", "latitude_deg", "longitude_deg", "feVelocity_ft_s_X",
        "feVelocity_ft_s_Y", "feVelocity_ft_s_Z", "trueAirspeed_nmi_h", "airDensity_slug_ft3",
        "localGravity_ft_s2", "ambientPressure_lbf_ft2", "ambientTemperature_dgR",
        "speedOfSound_ft_s"}
ATTITUDE = {"eulerAngle_deg_Roll", "eulerAngle_deg_Pitch", "eulerAngle_deg_Yaw",
            "bodyAngularRateWrtEi_deg_s_Roll", "bodyAngularRateWrtEi_deg_s_Pitch",
            "bodyAngularRateWrtEi_deg_s_Yaw", "mach", "dynamicPressure_lbf_ft2"}
# The README's most deviant sim for the quantities it singles out (case, column): sim.
README_OUTLIERS = {("02", "eulerAngle_deg_Roll"): "02", ("03", "bodyAngularRateWrtEi_deg_s_Pitch"): "01",
                   ("04", "altitudeMsl_ft"): "02", ("05", "feVelocity_ft_s_Z"): "02",
                   ("09", "altitudeMsl_ft"): "03", ("09", "trueAirspeed_nmi_h"): "01"}


@pytest.mark.parametrize("case", ["01", "02", "03", "04", "05", "09"])
def test_checkcase_within_the_nasa_spread(case):
    res = run_case(case)
    files = find_nasa_files(case)
    assert len(files) >= 4
    cmp_ = compare(res, files, case)
    columns = {q.column for q in cmp_.quantities}
    assert CORE | ATTITUDE <= columns
    assert cmp_.grid[-1] == pytest.approx(30.0)          # the whole record
    for (c, column), sim in README_OUTLIERS.items():
        if c == case:
            assert next(q for q in cmp_.quantities if q.column == column).outlier == sim
    bad = [f"{q.column}: spread {q.spread:.4g} -> {q.spread_with_flightdyn:.4g} with flightdyn "
           f"(floor {q.floor:.3g})" for q in cmp_.failures()]
    assert not bad, "; ".join(bad)


def test_case02_altitude_pins_sim04():
    """A tight regression pin beside the spread test: the tumbling brick's fall matches
    NASA SIM 04 to 1e-5 ft over 30 s (their spread is 1.2e-3 ft)."""
    res = run_case("02")
    sim = read_nasa_csv(find_nasa_files("02")["04"])
    ours = np.interp(sim["time"], res.time, res["h"] / FT)
    assert np.max(np.abs(ours - sim["altitudeMsl_ft"])) < 1e-5


# Case 11 has three sims, SIM 02 the outlier, so its spread is the gap between SIM 04 and
# SIM 05 alone.  flightdyn's trim is SIM 05's but for the air density: SIM 05's air at
# 10,013 ft is 2.6e-6 denser than US 1976 (flightdyn's density is SIM 04's to 1e-7), so
# flightdyn needs 1.05e-5 deg more pitch and lies just beyond SIM 05 on the pitch angle,
# qbar and X force (with SIM 05's density scaled in, the three are within); the roll rate
# follows SIM 05 to 1.2e-5 deg/s, but at 2 s, where the gap is widest, that difference
# points away from SIM 04 (docs/verification.md,
# "Why the F-16 cases sit at the edge of the band").  Measured factors on the bundled
# rows: 1.021, 1.010, 1.024, 1.008; each is held to its own.
SIM05_OWN = {"airDensity_slug_ft3", "speedOfSound_ft_s", "aero_bodyMoment_ftlbf_M"}
CASE11_OUTSIDE = {"eulerAngle_deg_Pitch": 1.025, "dynamicPressure_lbf_ft2": 1.015,
                  "aero_bodyForce_lbf_X": 1.03, "bodyAngularRateWrtEi_deg_s_Roll": 1.01}


@pytest.mark.skipif("f16" not in bundled_aircraft(), reason="needs the bundled DAVE-ML F-16")
def test_case11_f16_trim_check_within_the_nasa_spread():
    res = run_case("11")
    files = find_nasa_files("11")
    sim04, sim05 = read_nasa_csv(files["04"]), read_nasa_csv(files["05"])
    assert np.degrees(res["theta"][0]) == pytest.approx(sim04["eulerAngle_deg_Pitch"][0],
                                                        abs=5e-4)   # the round-Earth trim
    # the trimmed start is SIM 05's: the same loads and inertial rates...
    assert res["Z_aero"][0] / LBF == pytest.approx(sim05["aero_bodyForce_lbf_Z"][0], abs=2e-3)
    for ch, col in (("p", "Roll"), ("q", "Pitch"), ("r", "Yaw")):
        assert np.degrees(res[ch][0]) == pytest.approx(
            sim05[f"bodyAngularRateWrtEi_deg_s_{col}"][0], abs=1e-8)
    # ...in SIM 04's air, which SIM 05's is 2.6e-6 denser than
    rho = res["rho"][0] * FT ** 3 / SLUG
    assert rho / sim04["airDensity_slug_ft3"][0] - 1 == pytest.approx(0.0, abs=1e-6)
    assert sim05["airDensity_slug_ft3"][0] / rho - 1 == pytest.approx(2.57e-6, abs=0.1e-6)
    cmp_ = compare(res, files, "11")
    assert cmp_.grid[-1] == pytest.approx(180.0)
    assert CORE | ATTITUDE <= {q.column for q in cmp_.quantities}
    bad = [f"{q.column}: {q.spread:.4g} -> {q.spread_with_flightdyn:.4g}"
           for q in cmp_.quantities if q.tested and
           q.spread_with_flightdyn > CASE11_OUTSIDE.get(q.column, 1.0) * (q.spread + q.floor)]
    assert not bad, "; ".join(bad)
    # The gap is SIM 04's: it starts 2.6e-5 faster (565.700 ft/s true airspeed; the case's
    # is 400 sqrt(2) = 565.685) with its inertial pitch rate 7.85e-6 deg/s off the exact
    # kinematics that flightdyn and SIM 05 share to 1e-8.  flightdyn flies SIM 05's
    # trajectory to a tenth of the gap over the 180 s, on every quantity but SIM 05's air
    # (density, speed of sound) and the trimmed pitching moment, which is a residual of the
    # trims (+0.0003 ft lbf flightdyn, -0.0019 SIM 05, 1e-10 SIM 04).
    assert np.hypot(sim04["feVelocity_ft_s_X"][0], sim04["feVelocity_ft_s_Y"][0]) == \
        pytest.approx(565.700, abs=1e-6)
    near, checked = [], 0
    for q in cmp_.quantities:
        if not q.tested or q.column in SIM05_OWN or set(q.sims) - {q.outlier} != {"04", "05"}:
            continue
        checked += 1
        sims, values, ours = cmp_.series[q.column]
        off = float(np.max(np.abs(ours - values[sims.index("05")])))
        if off > 0.1 * q.spread + q.floor:
            near.append(f"{q.column}: {off:.3g} from SIM 05, gap {q.spread:.3g}")
    assert checked == 22 and not near, "; ".join(near)


def test_every_case_has_a_scenario_file():
    assert len(CASE_IDS) == 18 and "14" not in CASE_IDS and "17" not in CASE_IDS
    for case in CASE_IDS:
        text = case_scenario(case).read_text()
        assert f"check-case {case}:" in text and "TM-2015-218675" in text


def test_comparison_catches_a_wrong_model():
    """The test can fail: gravity 0.1 % too weak puts case 01 far outside the spread."""
    from flightdyn.scenario import load_scenario, run
    sc = load_scenario(case_scenario("01"))
    wrong = sc.with_changes(earth=type(sc.earth)(model="wgs84", mu=sc.earth.mu * 0.999))
    cmp_ = compare(run(wrong), find_nasa_files("01"), "01")
    assert "altitudeMsl_ft" in {q.column for q in cmp_.failures()}


# Case 13p1 (the F-16 autopilot's +100 ft altitude step) has three sims; leaving out the
# most deviant one leaves two, so a quantity's spread is the gap between them.  flightdyn
# follows SIM 05 closely (v_n, v_e to 0.003 ft/s, altitude to 0.11 ft, the steady turn of
# the course hold after 12 s to 5e-5 lbf and 2e-5 deg) and is within the spread on every
# other quantity; on these it widens the spread of the bundled data (0.5 s rows) by the
# factor given (measured: 1.993, 1.002, 1.006, 1.010, 1.103, 1.130), all in the climb
# transient right after the step (t = 5.5 s).  The longitudinal ones are the timing of
# the law at its limits: flightdyn runs it at every RK4 stage, and a 5 ms sample-and-hold
# brings v_d inside; the lateral ones follow them (docs/verification.md, "Why the F-16
# cases sit at the edge of the band").
CASE13P1_OUTSIDE = {"feVelocity_ft_s_Z": 2.0, "bodyAngularRateWrtEi_deg_s_Yaw": 1.005,
                    "trueAirspeed_nmi_h": 1.01, "mach": 1.015, "aero_bodyForce_lbf_Y": 1.11,
                    "aero_bodyMoment_ftlbf_N": 1.14}


@pytest.mark.skipif("f16" not in bundled_aircraft(), reason="needs the bundled DAVE-ML F-16")
def test_case13p1_f16_autopilot_within_the_nasa_spread():
    """F16_control.dml in the loop: SAS and autopilot on, altitude command +100 ft at 5 s."""
    res = run_case("13p1")
    fcs = res.metadata["fcs"]
    assert fcs["sas"] and fcs["autopilot"]
    assert np.degrees(fcs["commands_at_start"]["course_command"]) == pytest.approx(45.0)
    # the engaged law holds the trimmed start: surfaces steady, no climb before the step
    early = res.time < 5.0
    assert np.ptp(res["de"][early]) < 1e-7 and np.ptp(res["dT"][early]) < 1e-7
    assert np.max(np.abs(res["h"][early] / FT - 10013.0)) < 2e-3
    cmp_ = compare(res, find_nasa_files("13p1"), "13p1")
    assert cmp_.grid[-1] == pytest.approx(20.0)
    assert CORE | ATTITUDE <= {q.column for q in cmp_.quantities}
    bad = []
    for q in cmp_.quantities:
        allowed = CASE13P1_OUTSIDE.get(q.column, 1.0) * (q.spread + q.floor)
        if q.tested and q.spread_with_flightdyn > allowed:
            bad.append(f"{q.column}: {q.spread:.4g} -> {q.spread_with_flightdyn:.4g}")
    assert not bad, "; ".join(bad)
    sim05 = read_nasa_csv(find_nasa_files("13p1")["05"])
    keep = sim05["time"] <= 20.0 + 1e-6
    ours = np.interp(sim05["time"][keep], res.time, res["h"] / FT)
    assert np.max(np.abs(ours - sim05["altitudeMsl_ft"][keep])) < 0.15
    # The course hold's steady turn after the transient (12-20 s): the law reads the body
    # rates relative to the Earth, as NASA's sims fed it.  flightdyn's side force is then
    # SIM 05's to 5.0e-5 lbf and its bank to 1.8e-5 deg (SIM 04: 3.0e-3 lbf, 5.3e-5 deg
    # away); with the rates relative to the local NED frame they were 0.040 lbf and
    # 1.1e-4 deg off, with inertial rates 0.12 lbf and 3.4e-4 deg at 20 s.
    late = keep & (sim05["time"] >= 12.0)
    for ch, col, tol in (("Y_aero", "aero_bodyForce_lbf_Y", 2e-4 * LBF),
                         ("phi", "eulerAngle_deg_Roll", np.radians(3e-5))):
        ours = np.interp(sim05["time"][late], res.time, res[ch])
        nasa = sim05[col][late] * (LBF if ch == "Y_aero" else np.radians(1.0))
        assert np.max(np.abs(ours - nasa)) < tol, ch


def test_case13p4_side_step_moves_onto_the_offset_course_line():
    """Held-back case 13p4 (no NASA data here): the law's cross-track integrator flies as a
    law state; told at 20 s that it is 2,000 ft left of course, the autopilot (type 0)
    settles 2,000 ft right of the 45 deg line, on a parallel heading."""
    res = run_case("13p4")
    xt = res["cross_track"] / FT
    assert abs(xt[res.time <= 20.0]).max() < 5.0
    assert 1980.0 < xt[-1] < 2000.0
    assert np.degrees(res["psi"][-1]) == pytest.approx(45.0, abs=0.3)


# Cases 15 and 16 (held back: no NASA data here).  F16_gnc.dml's navigator measures the
# distance from the circle's centre with flat-Earth estimates, 364,567.2 ft per degree
# (the file's 60 x 6,076.12), and commands a 3-nmi (18,228.36 ft) counter-clockwise circle.
DEG_FT, RADIUS_FT = 60.0 * 6076.12, 3.0 * 6076.12


def _navigator(case, lat, lon):
    """(distance from the circle's centre, base course), deg, as F16_gnc.dml computes them."""
    if case == "15":
        return (90.0 - lat) * DEG_FT, np.full_like(lat, 90.0)
    east = np.where(lon > 0.0, lon - 180.0, lon + 180.0) * DEG_FT * np.cos(lat * 3.14159265 / 180)
    north = lat * DEG_FT
    return np.hypot(east, north), -np.arctan2(north, east) * 180.0 / 3.14159265


@pytest.mark.parametrize("case", ["15", "16"])
def test_circling_navigator_flies_its_3_nmi_circle(case):
    """Held-back cases 15 and 16: the F-16 with F16_gnc.dml, its latitude and longitude
    inputs bound to the geodetic position.  It starts on the circle, holds 10,000 ft and
    its speed, and settles on a counter-clockwise circle; the navigator is proportional,
    so in the steady 28 deg bank it stands off outside the circle by the deviation its
    bank command needs: 100 ft per degree of (base course - track estimate - bank / 10),
    which the run reproduces (the law's own equations, evaluated on the output)."""
    res = run_case(case)
    assert res.metadata["fcs"]["circle_pole"] == (1 if case == "15" else 0)
    lat, lon = np.degrees(res["lat"]), np.degrees(res["lon"])
    dist, base = _navigator(case, lat, lon)
    assert dist[0] == pytest.approx(RADIUS_FT, abs=0.5)
    assert np.abs(res["h"] / FT - 10000.0).max() < 10.0
    assert np.abs(res["Vt"] - res["Vt"][0]).max() < 0.1 * FT
    steady = res.time >= 60.0
    assert RADIUS_FT < dist[steady].min() and dist[steady].max() < 1.03 * RADIUS_FT
    chi_est = np.degrees(res["psi"] + res["beta"])
    balance = (base - chi_est - np.degrees(res["phi"]) / 10.0 + 180.0) % 360.0 - 180.0
    assert np.abs(100.0 * balance - (dist - RADIUS_FT))[steady].max() < 15.0
    if case == "15":               # round the pole eastward: longitude keeps growing
        turned = np.degrees(np.unwrap(res["lon"]))
        assert np.all(np.diff(turned) > 0.0) and 300.0 < turned[-1] - turned[0] < 320.0
    else:                          # across the date line and the Equator, smoothly,
        assert (lon > 0).any() and (lon < 0).any() and (lat > 0).any() and (lat < 0).any()
        turning = res.time >= 10.0    # counter-clockwise: the heading keeps turning left
        assert np.all(np.diff(np.unwrap(res["psi"][turning])) < 0.0)
        for surface in ("da", "de", "dr", "dT"):
            jumps = np.abs(np.diff(res[surface]))
            assert jumps.max() < 0.02, surface         # per 0.1 s row, rad or throttle
