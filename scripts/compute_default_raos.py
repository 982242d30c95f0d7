"""Compute the RAOs of heavecomp's default crane vessel with capytaine (BEM, linear potential flow).

Run from the repository root (needs the optional ``hydro`` extra, i.e. capytaine >= 3)::

    python scripts/compute_default_raos.py            # writes src/heavecomp/data/default_vessel_*
    python scripts/compute_default_raos.py --quick    # coarse check run, writes nothing

The default vessel is a box-shaped heavy-lift crane barge (wall-sided, flat bottom, no bilge
radius) carrying a 200 t offshore crane on its port quarter.

Frames and conventions (the same as :mod:`heavecomp.vessel`)
------------------------------------------------------------
* Body frame, right-handed: x forward, y to port, z up; origin at midships, on the centre line,
  in the calm waterline. Translations are those of the origin; roll and pitch are small
  rotations about the x and y axes through the origin (capytaine ``rigid_body_dofs`` with
  ``rotation_center=(0, 0, 0)``). Positive roll = starboard down, positive pitch = bow down.
  A body point r = (x, y, z) then moves vertically by heave + y * roll - x * pitch.
* Heading beta: the waves *propagate towards* the direction (cos beta, sin beta) of the body
  frame. beta = 0: following seas (waves from astern, travelling towards +x); beta = 180 deg:
  head seas (waves from ahead); 0 < beta < 180 deg: waves coming from the starboard side.
  This is capytaine's ``wave_direction`` (incident elevation exp(i k (x cos b + y sin b)),
  ``capytaine/bem/airy_waves.py``), so heading = wave_direction, no conversion.
* Mirror symmetry (the hull is port/starboard symmetric): heave(2 pi - b) = heave(b),
  pitch(2 pi - b) = pitch(b), roll(2 pi - b) = -roll(b). Only 0..180 deg is computed.
* Phase: a regular wave with elevation eta(t) = Re(a exp(+i w t)) at the origin gives the motion
  xi(t) = Re(RAO a exp(+i w t)). capytaine works with exp(-i w t), hence
  RAO = conj(RAO_capytaine). With this, long waves give heave -> 1, roll -> -i k sin(b) and
  pitch -> +i k cos(b) (the vessel follows the sea surface: roll = d eta/dy, pitch = -d eta/dx);
  the script checks these limits at the lowest frequency.
* Units: heave [m per m wave amplitude], roll and pitch [rad per m wave amplitude].

Mechanics
---------
6-DOF free-floating rigid body (surge, sway and yaw are free: no mooring), solved per
frequency and heading from (-w^2 (M + A(w)) - i w (B(w) + B_visc) + C) X = F_exc with
capytaine's ``post_pro.rao`` (cross-checked against a direct numpy solve). M is built from the
mass, the centre of gravity (KG) and the radii of gyration about G, transferred to the origin.
C is the exact hydrostatic stiffness of the box (checked against capytaine's). Potential flow
alone leaves only wave-radiation roll damping, which for a barge gives an unrealistically high
and narrow roll peak, so an empirical linear viscous roll damping B44_visc is added, sized for
10 % of critical damping of the (sway-coupled) roll mode.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import gc
import json
import logging
import time
from pathlib import Path

import numpy as np

RHO = 1025.0  # [kg/m^3]
G = 9.81  # [m/s^2]
DOFS = ("Surge", "Sway", "Heave", "Roll", "Pitch", "Yaw")
REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "src" / "heavecomp" / "data"


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--length", type=float, default=120.0, help="waterline length L [m]")
    p.add_argument("--beam", type=float, default=32.0, help="beam B [m]")
    p.add_argument("--draft", type=float, default=6.0, help="draft T [m]")
    p.add_argument("--kg", type=float, default=10.0, help="centre of gravity above keel [m]")
    p.add_argument("--rxx", type=float, default=0.35, help="roll radius of gyration / B [-]")
    p.add_argument("--ryy", type=float, default=0.25, help="pitch radius of gyration / L [-]")
    p.add_argument("--rzz", type=float, default=0.25, help="yaw radius of gyration / L [-]")
    p.add_argument("--tip", type=float, nargs=3, default=(-40.0, 22.0, 45.0),
                   metavar=("X", "Y", "Z"), help="crane tip P in the body frame [m]")
    p.add_argument("--roll-damping", type=float, default=0.10,
                   help="added viscous roll damping, fraction of critical [-]")
    p.add_argument("--panel", type=float, default=1.25, help="hull panel size [m]")
    p.add_argument("--lid-radius", type=float, default=1.2, help="lid panel max radius [m]")
    p.add_argument("--quick", action="store_true", help="coarse mesh, few frequencies, no output")
    p.add_argument("--out-dir", type=Path, default=DATA, help="where to write the csv/json")
    return p.parse_args()


def frequency_grid(quick: bool) -> np.ndarray:
    """Frequencies [rad/s]: 0.15..3.0, every 0.02 rad/s through the heave/roll/pitch band."""
    if quick:
        return np.array([0.15, 0.4, 0.6, 0.8, 1.0, 1.2, 1.6, 2.2, 3.0])
    parts = [np.arange(0.15, 0.45, 0.05), np.arange(0.45, 1.30, 0.02), np.arange(1.30, 3.001, 0.05)]
    return np.unique(np.round(np.concatenate(parts), 4))


def box_particulars(L: float, B: float, T: float, KG: float) -> dict:
    """Exact hydrostatics of a box hull [SI]; stiffness about the waterline origin."""
    V = L * B * T
    mass = RHO * V
    KB, BMT, BML = T / 2.0, B**2 / (12.0 * T), L**2 / (12.0 * T)
    GMT, GML = KB + BMT - KG, KB + BML - KG
    C = np.zeros((6, 6))
    C[2, 2] = RHO * G * L * B
    C[3, 3] = RHO * G * V * GMT
    C[4, 4] = RHO * G * V * GML
    return dict(volume=V, mass=mass, KB=KB, BM_T=BMT, BM_L=BML, GM_T=GMT, GM_L=GML, C=C)


def inertia_matrix(mass: float, zg: float, rxx: float, ryy: float, rzz: float) -> np.ndarray:
    """6x6 rigid-body mass matrix about the origin for G = (0, 0, zg) [kg, kg m, kg m^2]."""
    M = np.zeros((6, 6))
    M[0, 0] = M[1, 1] = M[2, 2] = mass
    M[0, 4] = M[4, 0] = mass * zg  # surge-pitch: momentum m (u + zg q)
    M[1, 3] = M[3, 1] = -mass * zg  # sway-roll: momentum m (v - zg p)
    M[3, 3] = mass * (rxx**2 + zg**2)
    M[4, 4] = mass * (ryy**2 + zg**2)
    M[5, 5] = mass * rzz**2
    return M


def natural_frequencies(omega, M, A, C) -> dict:
    """Undamped coupled natural frequencies [rad/s] of the heave-, roll- and pitch-dominated modes.

    For each BEM frequency w solve C v = lam (M + A(w)) v; a mode's natural frequency is the
    fixed point sqrt(lam(w)) = w (linear interpolation between grid frequencies).
    """
    out = {}
    for name, idx in (("heave", 2), ("roll", 3), ("pitch", 4)):
        f, vecs = [], []
        for iw in range(len(omega)):
            lam, v = np.linalg.eig(np.linalg.solve(M + A[iw], C))
            lam, v = lam.real, v.real
            # Mode dominated by this DOF (scale rotations by a length so DOFs compare).
            scale = np.array([1, 1, 1, 30.0, 30.0, 30.0])[:, None]
            share = np.abs(v * scale) / np.abs(v * scale).max(axis=0)
            j = int(np.argmax(np.where(lam > 1e-9, share[idx], -1.0)))
            f.append(np.sqrt(max(lam[j], 0.0)) - omega[iw])
            vecs.append(v[:, j] / v[idx, j])
        f = np.asarray(f)
        k = np.nonzero(np.sign(f[:-1]) != np.sign(f[1:]))[0]
        if len(k) == 0:
            raise RuntimeError(f"no {name} natural frequency inside the BEM frequency range")
        k = int(k[0])
        wn = omega[k] - f[k] * (omega[k + 1] - omega[k]) / (f[k + 1] - f[k])
        out[name] = (float(wn), vecs[k], k)
    return out


def _clear_capytaine_matrix_cache() -> None:
    from capytaine.tools import block_circulant_matrices as bcm

    for cls in vars(bcm).values():
        method = getattr(cls, "to_BlockCirculantMatrix", None) if isinstance(cls, type) else None
        if hasattr(method, "cache_clear"):
            method.cache_clear()


def main() -> None:  # noqa: C901 - a linear script
    args = parse_args()
    t0 = time.perf_counter()
    import capytaine as cpt
    import xarray as xr

    logging.getLogger("capytaine").setLevel(logging.ERROR)
    L, B, T, KG = args.length, args.beam, args.draft, args.kg
    zg = KG - T  # G above the waterline [m]
    rxx, ryy, rzz = args.rxx * B, args.ryy * L, args.rzz * L
    hs = box_particulars(L, B, T, KG)
    mass = hs["mass"]
    print(f"capytaine {cpt.__version__}, numpy {np.__version__}")
    print(f"box barge L={L} B={B} T={T} m: displacement {mass / 1e3:.1f} t, KG={KG} m")
    print(f"  KB={hs['KB']:.3f} BM_T={hs['BM_T']:.3f} BM_L={hs['BM_L']:.3f} m")
    print(f"  GM_T = B^2/(12T) + T/2 - KG = {hs['GM_T']:.3f} m, GM_L = {hs['GM_L']:.2f} m")

    # --- mesh: wetted box (no top), two symmetry planes, plus an interior lid -------------------
    panel = 3.0 if args.quick else args.panel
    nx = 2 * max(1, round(L / panel / 2))
    ny = 2 * max(1, round(B / panel / 2))
    nz = max(2, round(T / panel))
    omega = frequency_grid(args.quick)
    hull = cpt.mesh_parallelepiped(
        size=(L, B, T), center=(0.0, 0.0, -T / 2.0), resolution=(nx, ny, nz),
        missing_sides={"top"}, reflection_symmetry=True, name="crane_barge",
    )
    # Irregular frequencies of the box start near 1.35 rad/s; capytaine's lowest_lid_position
    # gives the lid depth that pushes them above omega_max.
    z_lid = float(hull.lowest_lid_position(omega_max=float(omega.max()), g=G))
    lid = hull.generate_lid(z=z_lid, faces_max_radius=3.0 if args.quick else args.lid_radius)
    body = cpt.FloatingBody(
        mesh=hull, lid_mesh=lid, dofs=cpt.rigid_body_dofs(rotation_center=(0.0, 0.0, 0.0)),
        center_of_mass=(0.0, 0.0, zg), mass=mass, name="crane_barge",
    )
    print(f"mesh: hull {hull.nb_faces} panels ({nx} x {ny} x {nz}), lid {lid.nb_faces} panels "
          f"at z = {z_lid:.3f} m, symmetric about xOz and yOz")

    # --- hydrostatics and inertia ---------------------------------------------------------------
    C_cpt = body.compute_hydrostatic_stiffness(rho=RHO, g=G).values
    for i, n in ((2, "C33"), (3, "C44"), (4, "C55")):
        print(f"  {n}: exact {hs['C'][i, i]:.4e}, capytaine mesh {C_cpt[i, i]:.4e} "
              f"({100 * (C_cpt[i, i] / hs['C'][i, i] - 1):+.2f} %)")
    M = inertia_matrix(mass, zg, rxx, ryy, rzz)
    label = cpt.bodies.dofs.add_dofs_labels_to_matrix
    body.inertia_matrix = label(DOFS, M)
    body.hydrostatic_stiffness = label(DOFS, hs["C"])

    # --- BEM: 6 radiation + 13 diffraction problems per frequency -------------------------------
    # Solved one frequency at a time. capytaine 3.0.0 memoises
    # NestedBlockCirculantMatrix.to_BlockCirculantMatrix with functools.lru_cache, which keeps
    # every frequency's influence matrices alive (~0.6 GB per frequency for this mesh, out of
    # memory after ~40 frequencies); the cache is cleared after each frequency.
    headings_deg = np.arange(0.0, 180.1, 15.0)
    solver = cpt.BEMSolver()
    t_bem = time.perf_counter()
    parts = []
    for iw, w in enumerate(omega):
        problems = [cpt.RadiationProblem(body=body, omega=float(w), radiating_dof=d,
                                         rho=RHO, g=G, water_depth=np.inf) for d in DOFS]
        problems += [cpt.DiffractionProblem(body=body, omega=float(w), wave_direction=float(b),
                                            rho=RHO, g=G, water_depth=np.inf)
                     for b in np.radians(headings_deg)]
        results = solver.solve_all(problems, keep_details=False, progress_bar=False)
        parts.append(cpt.assemble_dataset(results, hydrostatics=False))
        del problems, results
        _clear_capytaine_matrix_cache()
        gc.collect()
        if iw % 10 == 0 or iw == len(omega) - 1:
            print(f"  BEM {iw + 1}/{len(omega)} omega = {w:.3f} rad/s, "
                  f"{time.perf_counter() - t_bem:.0f} s", flush=True)
    t_bem = time.perf_counter() - t_bem
    ds = xr.concat(parts, dim="omega")
    ds["inertia_matrix"] = body.inertia_matrix
    ds["hydrostatic_stiffness"] = body.hydrostatic_stiffness
    print(f"BEM: {len(omega) * (len(DOFS) + len(headings_deg))} problems, {len(omega)} "
          f"frequencies in {t_bem:.1f} s")
    ds = ds.sel(radiating_dof=list(DOFS), influenced_dof=list(DOFS))
    A = ds["added_mass"].transpose("omega", "influenced_dof", "radiating_dof").values
    Bp = ds["radiation_damping"].transpose("omega", "influenced_dof", "radiating_dof").values
    assert np.allclose(ds["inertia_matrix"].values, M) and np.allclose(
        ds["hydrostatic_stiffness"].values, hs["C"])

    # --- natural frequencies and the added viscous roll damping ---------------------------------
    wn = natural_frequencies(omega, M, A, hs["C"])

    def at_wn(arr, w, k):  # linear interpolation of a (n_omega, 6, 6) array at w
        return arr[k] + (arr[k + 1] - arr[k]) * (w - omega[k]) / (omega[k + 1] - omega[k])

    modal = {}  # modal mass, stiffness and radiation damping ratio at each natural frequency
    for n, (w, v, k) in wn.items():
        m_n, c_n = v @ (M + at_wn(A, w, k)) @ v, v @ hs["C"] @ v
        modal[n] = (m_n, c_n, float(v @ at_wn(Bp, w, k) @ v / (2.0 * np.sqrt(m_n * c_n))))
        print(f"  natural {n}: omega_n = {w:.4f} rad/s, T_n = {2 * np.pi / w:.2f} s, "
              f"radiation damping {100 * modal[n][2]:.1f} % of critical")
    w_r, v_r, k_r = wn["roll"]
    m_modal, c_modal, _ = modal["roll"]
    zeta = args.roll_damping
    b44 = 2.0 * zeta * np.sqrt(m_modal * c_modal) / v_r[3] ** 2  # modal: v_r[3] = 1
    b44_uncoupled = 2.0 * zeta * np.sqrt((M[3, 3] + at_wn(A, w_r, k_r)[3, 3]) * hs["C"][3, 3])
    print(f"  added roll damping B44_visc = {b44:.4e} N m s/rad: {100 * zeta:.0f} % of critical "
          "of the sway-coupled roll mode (the uncoupled 2 zeta sqrt((I44 + A44) C44) about the "
          f"origin would be {b44_uncoupled:.4e})")
    Bv = np.zeros((6, 6))
    Bv[3, 3] = b44

    # --- RAOs: capytaine post_pro.rao, checked against a direct solve ---------------------------
    rao_cpt = cpt.post_pro.rao(ds, dissipation=label(DOFS, Bv))
    rao_cpt = rao_cpt.sel(radiating_dof=list(DOFS)).transpose("wave_direction", "omega",
                                                              "radiating_dof").values
    F = ds["excitation_force"].sel(influenced_dof=list(DOFS)).transpose(
        "wave_direction", "omega", "influenced_dof").values
    Hm = (-omega[:, None, None] ** 2 * (M + A) - 1j * omega[:, None, None] * (Bp + Bv) + hs["C"])
    X_direct = np.linalg.solve(Hm[None], F[..., None])[..., 0]
    assert np.allclose(rao_cpt, X_direct, rtol=1e-8, atol=1e-12), "capytaine rao != direct solve"
    X = np.conj(rao_cpt)  # exp(-i w t) -> our exp(+i w t)
    heave, roll, pitch = X[..., 2], X[..., 3], X[..., 4]
    assert np.all(np.isfinite(X))

    # --- sanity checks of the conventions at the lowest frequency -------------------------------
    k0 = omega[0] ** 2 / G
    beta = np.radians(headings_deg)
    print(f"long-wave check at omega = {omega[0]} rad/s (k L = {k0 * L:.3f}):")
    print(f"  heave(head) = {heave[-1, 0]:.4f} (expect ~1+0j)")
    print(f"  pitch(head) / (+i k cos b) = {pitch[-1, 0] / (1j * k0 * np.cos(beta[-1])):.4f}, "
          f"roll(beam) / (-i k sin b) = {roll[6, 0] / (-1j * k0 * np.sin(beta[6])):.4f} "
          "(expect ~1 with a small phase)")
    assert abs(heave[:, 0] - 1.0).max() < 0.1
    assert (pitch[-1, 0] / (1j * k0 * np.cos(beta[-1]))).real > 0.5
    assert (roll[6, 0] / (-1j * k0 * np.sin(beta[6]))).real > 0.5
    print(f"  |heave| at omega_max = {np.abs(heave[:, -1]).max():.4f} (expect ~0)")
    i150 = int(np.argmin(abs(headings_deg - 150.0)))
    xp, yp, _ = args.tip
    tip = heave[i150] + yp * roll[i150] - xp * pitch[i150]
    print(f"  heading 150 deg: peak |H_tip| = {np.abs(tip).max():.3f} m/m at "
          f"omega = {omega[np.argmax(np.abs(tip))]:.2f} rad/s")

    t_total = time.perf_counter() - t0
    print(f"total run time {t_total:.1f} s")
    if args.quick:
        return

    # --- write the package data -----------------------------------------------------------------
    today = _dt.date.today().isoformat()
    prov = {
        "hull": "box-shaped heavy-lift crane barge (wall-sided, flat bottom, no bilge radius)",
        "length_m": L, "beam_m": B, "draft_m": T,
        "displacement_m3": hs["volume"], "mass_kg": mass,
        "KG_m": KG, "KB_m": hs["KB"], "BM_T_m": hs["BM_T"], "BM_L_m": hs["BM_L"],
        "GM_T_m": hs["GM_T"], "GM_L_m": hs["GM_L"],
        "radii_of_gyration_m": {"r_xx": rxx, "r_yy": ryy, "r_zz": rzz},
        "radii_of_gyration_note": f"about G: r_xx = {args.rxx} B, r_yy = {args.ryy} L, "
                                  f"r_zz = {args.rzz} L",
        "center_of_gravity_m": [0.0, 0.0, zg],
        "natural_periods_s": {n: 2 * np.pi / w for n, (w, _, _) in wn.items()},
        "natural_periods_note": "undamped coupled modes of the free-floating body, from "
                                "C v = w^2 (M + A(w)) v",
        "radiation_damping_ratios": {n: v[2] for n, v in modal.items()},
        "mesh": f"capytaine mesh_parallelepiped, reflection symmetric (xOz, yOz); hull "
                f"{hull.nb_faces} panels ({nx} x {ny} x {nz}), irregular-frequency lid "
                f"{lid.nb_faces} panels at z = {z_lid:.3f} m",
        "mesh_panels_hull": int(hull.nb_faces), "mesh_panels_lid": int(lid.nb_faces),
        "solver": f"capytaine {cpt.__version__} BEMSolver (default engine, Delhommeau Green "
                  "function), 6 free rigid-body DOFs about the waterline origin",
        "capytaine_version": cpt.__version__, "numpy_version": np.__version__,
        "xarray_version": xr.__version__, "date": today,
        "rho_kg_m3": RHO, "g_m_s2": G, "water_depth": "infinite",
        "added_roll_damping": f"linear viscous B44 = {b44:.6e} N m s/rad, {100 * zeta:.0f} % of "
                              "critical damping of the sway-coupled roll mode (empirical, "
                              "potential flow alone gives an unrealistic roll peak)",
        "frame": "x forward, y to port, z up; origin midships on the centre line in the calm "
                 "waterline; roll positive starboard down, pitch positive bow down",
        "heading_convention": "waves propagate towards (cos b, sin b) in the body frame: 0 deg "
                              "following seas, 180 deg head seas, 0..180 deg waves from "
                              "starboard (= capytaine wave_direction); heading 360 - b mirrors: "
                              "same heave and pitch, roll sign flipped",
        "phase_convention": "eta(t) = Re(a exp(+i w t)) at the origin gives xi(t) = Re(RAO a "
                            "exp(+i w t)); RAO = conj(capytaine RAO, which uses exp(-i w t))",
        "units": "heave m/m, roll rad/m, pitch rad/m",
        "script": "scripts/compute_default_raos.py",
    }
    args.out_dir.mkdir(parents=True, exist_ok=True)
    csv_path = args.out_dir / "default_vessel_raos.csv"
    lines = [f"# heavecomp default crane vessel RAOs, computed {today} by {prov['script']}"]
    for key, val in prov.items():
        if key not in ("script",):
            lines.append(f"# {key}: {json.dumps(val) if isinstance(val, dict) else val}")
    lines.append(f"# total script run time: {t_total:.0f} s")
    lines.append("omega_rad_s,heading_deg,heave_re,heave_im,roll_re,roll_im,pitch_re,pitch_im")
    for ih, hdg in enumerate(headings_deg):
        for iw, w in enumerate(omega):
            vals = (heave[ih, iw], roll[ih, iw], pitch[ih, iw])
            lines.append(f"{w:.4f},{hdg:.1f}," + ",".join(f"{v.real:.9e},{v.imag:.9e}"
                                                          for v in vals))
    csv_path.write_text("\n".join(lines) + "\n")
    vessel = {
        "name": "heavecomp default crane barge",
        "description": "Box-shaped heavy-lift crane barge with a 200 t offshore crane on the "
                       "port quarter; crane tip P is the compensated point (AHC-Bench).",
        "tip_position_m": [float(v) for v in args.tip],
        "tip_position_note": "crane tip P in the body frame: aft of midships (x < 0), to port "
                             "(y > 0, outboard of the side: boom over the side), z above the "
                             "waterline (z does not enter the small-angle vertical motion)",
        "rao_file": csv_path.name,
        **prov,
    }
    (args.out_dir / "default_vessel.json").write_text(json.dumps(vessel, indent=2) + "\n")
    print(f"wrote {csv_path} ({len(headings_deg)} headings x {len(omega)} frequencies) and "
          f"{args.out_dir / 'default_vessel.json'}")


if __name__ == "__main__":
    main()
