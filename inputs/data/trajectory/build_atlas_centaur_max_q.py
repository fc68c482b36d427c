"""Build ``atlas_centaur_max_q.csv``: an ASSUMED nominal trajectory around S66 Table 5.4's
t = 60 s point (rerun to regenerate the shipped file bit for bit).

Anchors (S66 Table 5.4, t = 60 s): V = 1128 ft/s, q = 674 psf, T = T_B + T_S = 425,076 lb,
sensed axial acceleration 58.7 ft/s^2. ASSUMPTIONS: flight-path angle 55 deg from the
horizontal at t = 60 s, gravity turn (gamma' = -g cos(gamma)/V), dV/dt = 58.7 ft/s^2 -
g sin(gamma) (constant sensed acceleration), 1962 U.S. Standard Atmosphere below 36,089 ft
and isothermal above, altitude at 60 s chosen so that q = 674 psf exactly; thrust constant;
mass, cg and pitch inertia from the library's flight masses (Atlas propellant burned by the
burn fraction ``b``; b(60 s) = BURN_FRACTION of the vehicle folder's make_flight_weights.py, propellant flow T/(Isp g0) with
Isp = 290 s, ASSUMPTION).
Usage: python build_atlas_centaur_max_q.py  (writes next to this file)
"""
import importlib.util
from pathlib import Path

import numpy as np
import pandas as pd

from mcloads.models.library import get_vehicle

_FOLDER = get_vehicle("atlas-centaur-surveyor").path.parent
_spec = importlib.util.spec_from_file_location("make_flight_weights", _FOLDER / "make_flight_weights.py")
mfw = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(mfw)


def node_table():
    return pd.read_csv(_FOLDER / "atlas_centaur_surveyor_nodes.csv", dtype={"node": str})

G = 32.174  # ft/s^2
T_LB = 352900.0 + 72176.0
A_SENSED = 58.7
V60, Q60, GAMMA60 = 1128.0, 674.0, np.radians(55.0)
ISP = 290.0


def atmosphere(h_ft):
    h = np.asarray(h_ft, float)
    t_trop = 518.67 - 0.00356616 * np.minimum(h, 36089.0)
    rho = 0.0023769 * (t_trop / 518.67) ** 4.2559
    above = h > 36089.0
    rho = np.where(above, rho * np.exp(-(h - 36089.0) / 20806.0), rho)
    return rho, np.sqrt(1.4 * 1716.49 * t_trop)


def altitude_for_density(rho):
    lo, hi = 0.0, 36000.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if atmosphere(mid)[0] > rho else (lo, mid)
    return 0.5 * (lo + hi)


def integrate(t_end, h0, v0, g0, dt=0.01):
    n = int(round(abs(t_end - 60.0) / dt))
    s = np.sign(t_end - 60.0) * dt
    h, v, g, out = h0, v0, g0, [(60.0, h0, v0, g0)]
    for k in range(n):
        for _ in range(1):
            dh, dv, dg = v * np.sin(g), A_SENSED - G * np.sin(g), -G * np.cos(g) / v
            h, v, g = h + s * dh, v + s * dv, g + s * dg
        out.append((60.0 + (k + 1) * s, h, v, g))
    return out


def mass_properties(b):
    nodes = node_table()
    w = mfw.flight_weights(b)  # lbf
    x = nodes.set_index("node")["station_in"].astype(float)
    inertia = nodes.set_index("node")["moment_of_inertia_lb_in2"].fillna(0.0).astype(float)
    wt = sum(w.values())
    cg = sum(w[n] * x[n] for n in w) / wt
    i_lb_in2 = sum(w[n] * (x[n] - cg) ** 2 for n in w) + float(inertia.sum())
    return wt, cg, i_lb_in2 / 32.174 / 144.0  # slug-ft^2


def main():
    h60 = altitude_for_density(2 * Q60 / V60**2)
    rows = integrate(40.0, h60, V60, GAMMA60)[::-1] + integrate(80.0, h60, V60, GAMMA60)[1:]
    rows = [r for r in rows if abs(round(r[0] * 2) - r[0] * 2) < 1e-6]  # every 0.5 s
    nodes = node_table()
    w_full = sum(100.0 * nodes["weight_hundreds_lb"])
    w0, _, _ = mass_properties(0.0)
    w1, _, _ = mass_properties(1.0)
    prop = w0 - w1  # burnable Atlas propellant in the model [lb]
    flow = T_LB / ISP  # lb/s
    lines = ["# ASSUMED nominal trajectory around S66 Table 5.4 (t = 60 s); see build_atlas_centaur_max_q.py",
             "time_s,altitude_ft,velocity_ft_s,mach,q_psf,thrust_lbf,weight_lbf,cg_station_in,"
             "pitch_inertia_slug_ft2,flight_path_angle_deg"]
    for t, h, v, g in rows:
        rho, a = atmosphere(h)
        b = mfw.BURN_FRACTION + flow * (t - 60.0) / prop
        wt, cg, iy = mass_properties(b)
        lines.append(f"{t:.1f},{h:.1f},{v:.2f},{v / a:.4f},{0.5 * rho * v * v:.2f},{T_LB:.0f},"
                     f"{wt:.1f},{cg:.2f},{iy:.5g},{np.degrees(g):.3f}")
    Path(__file__).with_name("atlas_centaur_max_q.csv").write_text("\n".join(lines) + "\n")
    print(f"h(60) = {h60:.0f} ft; liftoff model weight {w_full:.0f} lb; burnable {prop:.0f} lb")


if __name__ == "__main__":
    main()
