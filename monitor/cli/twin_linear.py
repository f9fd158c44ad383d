"""``gearwatch twin modes|response|sweep|runup|thermal``: the 8-DOF twin of a gearbox."""

from __future__ import annotations

import argparse
import functools
from typing import Any

from ._common import (
    UsageError,
    add_gearbox_argument,
    err,
    gearbox,
    non_negative_float,
    positive_float,
    positive_int,
    print_json,
    sweep_range,
    write_png,
)

__all__ = ["register"]


def register(tsub: Any) -> None:
    m = tsub.add_parser(
        "modes",
        help="modes of the linear 8-DOF model of a gearbox (Campbell diagram)",
        description="Undamped modes of the 8-DOF lumped model at the ISO 10300 mean mesh stiffness: "
        "frequencies, the mesh's share of each mode's strain energy, and the pinion "
        "speeds where a mesh harmonic meets a mode.",
    )
    add_gearbox_argument(m)
    m.add_argument(
        "--torque-nm",
        type=positive_float,
        default=None,
        help="load torque on the gear (N·m; default: the config's rated torque, as the gear's) for the ISO load factor",
    )
    m.add_argument("--plot", metavar="FILE", help="write the Campbell diagram as PNG")
    m.add_argument("--json", action="store_true", help="print the modes as JSON on stdout")
    m.set_defaults(func=modes)
    _register_pair_commands(tsub)
    _register_thermal(tsub)


def _register_pair_commands(tsub: Any) -> None:
    rs = tsub.add_parser(
        "response",
        help="steady-state response of the 8-DOF twin at one speed and load",
        description="Integrate the 8-DOF model (compiled RK4) until the motion repeats every mesh "
        "period (detected), then report mesh force, Kv, DTE, tooth separation and the "
        "housing acceleration; --plot draws force, DTE and the housing spectrum.",
    )
    _pair_args(rs)
    rs.add_argument("--periods", type=positive_int, default=32, help="mesh periods recorded (default %(default)s)")
    rs.set_defaults(func=response, compiles="twin")
    sw = tsub.add_parser(
        "sweep",
        help="dynamic load factor Kv over a speed range",
        description="Kv = max dynamic / static mesh force at each speed (steady state), against the mesh mode's critical speeds.",
    )
    _pair_args(sw, speed=False)
    sw.add_argument(
        "--range",
        type=functools.partial(sweep_range, example="300:3000:100 (rpm)"),
        default=(50.0, 5000.0, 100),
        metavar="A:B:N",
        help="N pinion speeds from A to B rpm, A > 0 (default 50:5000:100)",
    )
    sw.set_defaults(func=sweep, steps_per_mesh=32, compiles="twin")
    ru = tsub.add_parser(
        "runup",
        help="a linear run-up of the pinion (paper a section 4.3)",
        description="The pinion speed rises linearly; mesh force, DTE and housing acceleration.",
    )
    _pair_args(ru, speed=False)
    ru.add_argument("--from-rpm", type=non_negative_float, default=0.0, help="start speed (default %(default)s)")
    ru.add_argument("--to-rpm", type=positive_float, default=5000.0, help="end speed (default %(default)s)")
    ru.add_argument("--duration-s", type=positive_float, default=0.5, help="run-up time (default %(default)s)")
    ru.set_defaults(func=runup, steps_per_mesh=32, compiles="twin")


def _register_thermal(tsub: Any) -> None:
    th = tsub.add_parser(
        "thermal",
        help="vibration rise with body temperature, the twin beside paper b",
        description="Thermal mesh stiffness (paper b section 3) in the 8-DOF twin: housing "
        "acceleration RMS and SD at two oil temperatures per torque, beside paper b's "
        "measured rises.",
    )
    add_gearbox_argument(th, default="scuffing-rig")
    th.add_argument("--speed-rpm", type=positive_float, default=1200.0, help="pinion speed (default: %(default)s)")
    th.add_argument(
        "--torques",
        type=positive_float,
        nargs="+",
        default=None,
        help="load torques on the gear (N·m; default: the config's test torques, as the gear's)",
    )
    th.add_argument(
        "--oil-temp-c",
        type=float,
        nargs=2,
        default=(40.0, 80.0),
        metavar=("COLD", "HOT"),
        help="oil spray temperatures (default: 40 80)",
    )
    th.add_argument(
        "--e-t",
        type=positive_float,
        default=None,
        help="paper b's thermal-elastic contact coefficient E_t (default: the config's [thermal] e_t)",
    )
    th.add_argument(
        "--film-damping-share",
        type=float,
        default=None,
        help="the oil film's share of the mesh damping at 40 °C oil, 0-0.9 (default: the config's [thermal] film_damping_share)",
    )
    th.add_argument(
        "--fit-ratio",
        type=positive_float,
        default=None,
        metavar="R",
        help="first fit E_t and the film's damping share (inside their ranges) so that the lightest torque's RMS "
        "rise over the heaviest's comes nearest R (paper b: 5.61 at 1200 rpm, 5.77 at 800 rpm), then print the "
        "table at the fitted values",
    )
    th.add_argument("--model", choices=("secant", "geometry"), default="secant",
                    help="secant: paper b's k_T as the mesh stiffness; geometry: the bodies' growth as geometry in the loaded "
                    "contact (twin.thermal_geometry; docs/twin-thermal.md). Default: %(default)s")  # fmt: skip
    th.add_argument("--gear-excess-share", type=float, default=None, metavar="S",
                    help="--model geometry: the gear's excess over the oil, as a share of the pinion's (z1/z2)")  # fmt: skip
    th.add_argument("--plot", metavar="FILE", help="write a PNG of the rises against the torque beside paper b's")
    th.add_argument("--json", action="store_true", help="print the table as JSON on stdout")
    th.set_defaults(func=thermal, compiles=True)


def _pair_args(p: Any, *, speed: bool = True) -> None:
    add_gearbox_argument(p)
    if speed:
        p.add_argument("--speed-rpm", type=positive_float, required=True, help="pinion speed (rpm)")
    p.add_argument("--torque-nm", type=positive_float, required=True, help="load torque on the gear (N·m)")
    p.add_argument(
        "--te-um",
        type=non_negative_float,
        default=0.0,
        help="a once-per-mesh manufacturing transmission error on top of the tooth contact (µm; default "
        "%(default)s: paper a's excitation is the loaded contact alone)",
    )
    p.add_argument(
        "--backlash-um",
        type=non_negative_float,
        default=100.0,
        help="backlash along the line of action (µm, default %(default)s)",
    )
    p.add_argument("--steps-per-mesh", type=positive_int, default=64, help="RK4 steps per mesh period (default %(default)s)")
    p.add_argument("--plot", metavar="FILE", help="write a PNG")
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")


def _torque_words(report: dict[str, Any]) -> str:
    """Both shafts' torques as every twin command's text says them (the flags take the gear's)."""
    return f"gear torque {report['gear_torque_nm']:g} N·m (pinion {report['pinion_torque_nm']:.4g} N·m)"


def _torques(gear_torque_nm: float, model: Any) -> dict[str, float]:
    """Both shafts' torques for the JSON (every twin command takes the gear's)."""
    g = model.linear.geometry
    return {"gear_torque_nm": gear_torque_nm, "pinion_torque_nm": gear_torque_nm * g.pinion_teeth / g.gear_teeth}


def _pair(args: argparse.Namespace) -> tuple[Any, Any]:
    from twin.studies import loaded_pair

    config = gearbox(args.gearbox)
    geometry, _, _, dynamics = config.twin_parts()  # exit 2 naming what the config lacks
    model = loaded_pair(geometry, dynamics, gear_torque_nm=args.torque_nm, te_um=args.te_um, backlash_um=args.backlash_um)
    return config, model


def modes(args: argparse.Namespace) -> int:
    from twin.plots import campbell_png
    from twin.studies import modes_study

    config = gearbox(args.gearbox)
    geometry, material, operating, dynamics = config.twin_parts()  # exit 2 naming what the config lacks
    gear_torque = (
        operating.gear_torque_nm(operating.rated_torque_nm, geometry.ratio) if args.torque_nm is None else args.torque_nm
    )
    lo_hi, n_h = operating.speed_range_rpm, config.analysis.n_harmonics
    report, freqs, energy = modes_study(
        geometry,
        dynamics,
        torque_nm=gear_torque / geometry.ratio,
        speed_range_rpm=lo_hi,
        n_harmonics=n_h,
        density_kg_m3=material.density_kg_m3,
    )
    report = {"gearbox": config.id, "gear_torque_nm": gear_torque, "pinion_torque_nm": gear_torque / geometry.ratio, **report}
    if args.plot:
        title = f"{config.id}: 8-DOF modes (red: mesh mode) and mesh harmonics"
        write_png(
            args.plot,
            campbell_png(freqs, energy, pinion_teeth=geometry.pinion_teeth, speed_range_rpm=lo_hi, n_harmonics=n_h, title=title),
        )
    if args.json:
        print_json(report)
        return 0
    print(
        f"{config.id} at {_torque_words(report)}: k_mesh {report['mesh_stiffness_n_m']:.3g} N/m "
        f"(ISO 10300 c_gamma {report['c_gamma_n_mm_um']:.3g}), "
        f"torsional 2-DOF {report['torsional_two_dof_hz']:.1f} Hz, ISO 10300 n_E1 {report['iso10300_resonance_rpm']:.0f} rpm"
    )
    for r in report["modes"]:
        crit = ", ".join(f"{c['harmonic']}x at {c['pinion_rpm']:.0f} rpm" for c in r["critical_speeds"])
        mark = "  <- mesh mode" if r["mode"] == report["mesh_mode"] else ""
        print(
            f"  mode {r['mode']}: {r['frequency_hz']:9.1f} Hz  mesh energy {r['mesh_energy_fraction']:5.1%}  "
            f"({r['dominant_dof']}){'  critical: ' + crit if crit else ''}{mark}"
        )
    return 0


def response(args: argparse.Namespace) -> int:
    from twin.plots import response_png
    from twin.studies import response_study

    config, model = _pair(args)
    study = response_study(model, speed_rpm=args.speed_rpm, periods=args.periods, steps_per_mesh=args.steps_per_mesh)
    report = {"gearbox": config.id, **_torques(args.torque_nm, model), **study.report}
    report["excitation"] = f"the loaded tooth contact{f' with {args.te_um:g} µm of TE' if args.te_um else ''}"
    report["iso10300_kv"] = _iso_kv(config, args.torque_nm, [args.speed_rpm])[0]
    report["rig_simulator"] = _rig_simulator_response(config, report["pinion_torque_nm"], args)
    if args.plot:
        write_png(args.plot, response_png(study, f"{config.id}: {args.speed_rpm:g} rpm, {args.torque_nm:g} N·m on the gear"))
    if args.json:
        print_json(report)
        return 0
    print(
        f"{config.id} at pinion {args.speed_rpm:g} rpm, {_torque_words(report)}: mesh {report['mesh_hz']:.1f} Hz, steady after "
        f"{report['transient_mesh_periods']} mesh periods{'' if report['converged'] else ' (NOT converged)'}"
    )
    print(
        f"  mesh force {report['mesh_force_min_n']:.0f} .. {report['mesh_force_max_n']:.0f} N (static "
        f"{report['static_mesh_force_n']:.0f} N), Kv {report['kv']:.3f}, "
        f"tooth separation: {'yes' if report['tooth_separation'] else 'no'}"
    )
    print("  mesh-force harmonics (N): " + ", ".join(f"{k + 1}x {v:.1f}" for k, v in enumerate(report["mesh_force_harmonics_n"])))
    print(
        f"  DTE {report['dte_pp_um']:.3f} um peak to peak; housing acceleration {report['housing_accel_rms_m_s2']:.3f} m/s² RMS"
    )
    iso = report["iso10300_kv"]
    print(f"  ISO 10300-1 Method B: K_v {iso['kv']:.3f} ({iso['sector']}, N = {iso['reference_speed_n']:.3f})")
    rig = report["rig_simulator"]
    print(
        f"  excitation: {report['excitation']}; the rig simulator (simulate --model twin) and the Kalman twin run "
        f"{rig['excitation']}: housing acceleration {rig['housing_accel_rms_m_s2']:.3f} m/s² RMS here"
    )
    return 0


def _rig_simulator_response(config: Any, pinion_torque_nm: float, args: argparse.Namespace) -> dict[str, Any]:
    """The same operating point on the pair the rig simulator and the Kalman twin's response surface
    run (:func:`twin.rig_twin.rig_pair`: the smooth mesh of contact-ratio stiffness with 2 µm of TE,
    at the thermal path's reference stiffness): why `twin response` and a simulated log's RMS differ."""
    from twin.rig_twin import rig_pair
    from twin.studies import response_study

    geometry, _, _, dynamics = config.twin_parts()
    pair, _ = rig_pair(geometry, dynamics, pinion_torque_nm=pinion_torque_nm)
    got = response_study(pair, speed_rpm=args.speed_rpm, periods=args.periods, steps_per_mesh=args.steps_per_mesh).report
    return {
        "excitation": "the smooth mesh (contact-ratio stiffness series, 2 µm of TE, the reference mesh stiffness)",
        "housing_accel_rms_m_s2": got["housing_accel_rms_m_s2"],
        "kv": got["kv"],
        "dte_pp_um": got["dte_pp_um"],
    }


def _iso_kv(config: Any, gear_torque_nm: float, speeds: list[float]) -> list[dict[str, Any]]:
    from twin.studies import iso_dynamic_factors

    geometry, material, _, _ = config.twin_parts()
    return iso_dynamic_factors(geometry, density_kg_m3=material.density_kg_m3, gear_torque_nm=gear_torque_nm, speeds_rpm=speeds)


def sweep(args: argparse.Namespace) -> int:
    from twin.plots import sweep_png
    from twin.studies import speeds_rpm, sweep_study

    lo, hi, n = args.range
    if not lo > 0:
        raise UsageError(f"--range {lo:g}:{hi:g}:{n}: the speeds must be > 0 rpm (the twin has no steady state at rest)")
    config, model = _pair(args)
    study = sweep_study(model, speeds_rpm=speeds_rpm(lo, hi, n), steps_per_mesh=args.steps_per_mesh)
    report = {"gearbox": config.id, **_torques(args.torque_nm, model), **study}
    report["iso10300_kv"] = [row["kv"] for row in _iso_kv(config, args.torque_nm, report["speeds_rpm"])]
    report["iso10300_pitch_deviation_um"] = config.twin_parts()[0].single_pitch_deviation_um
    if args.plot:
        write_png(args.plot, sweep_png(report, f"{config.id}: dynamic load factor"))
    if args.json:
        print_json(report)
        return 0
    kv, speeds = report["kv"], report["speeds_rpm"]
    i = max(range(len(kv)), key=kv.__getitem__)
    crit = ", ".join(f"{k}x {rpm:.0f} rpm" for k, rpm in report["critical_rpm"].items())
    print(
        f"{config.id} at {_torque_words(report)}: {n} pinion speeds in {report['seconds']:.1f} s; Kv max {kv[i]:.3f} at "
        f"{speeds[i]:.0f} rpm; "
        f"mesh mode {report['mesh_mode_hz']:.0f} Hz (critical: {crit})"
    )
    chance = report["explained_against_chance"]
    print(
        f"  {chance['peaks_explained']} of {chance['peaks_found']} Kv peaks lie within 3 % of a mode x mesh harmonic "
        f"crossing; so do {100 * chance['chance_explained_fraction']:.0f} % of all the swept speeds "
        f"(as many or more by chance alone: p = {chance['p_value']:.2f})"
    )
    return 0


def runup(args: argparse.Namespace) -> int:
    from twin.plots import response_png
    from twin.studies import runup_study

    if args.to_rpm <= args.from_rpm:
        raise UsageError(f"--to-rpm {args.to_rpm:g} must be above --from-rpm {args.from_rpm:g} for a run-up")
    config, model = _pair(args)
    study = runup_study(
        model, from_rpm=args.from_rpm, to_rpm=args.to_rpm, duration_s=args.duration_s, steps_per_mesh=args.steps_per_mesh
    )
    report = {"gearbox": config.id, **_torques(args.torque_nm, model), **study.report}
    title = (
        f"{config.id}: run-up {args.from_rpm:g} -> {args.to_rpm:g} rpm (pinion) in {args.duration_s:g} s, {_torque_words(report)}"
    )
    if args.plot:
        write_png(args.plot, response_png(study, title))
    if args.json:
        print_json(report)
        return 0
    print(
        f"{title}: mesh force {report['mesh_force_min_n']:.0f} .. {report['mesh_force_max_n']:.0f} N, "
        f"tooth separation: {'yes' if report['tooth_separation'] else 'no'}"
    )
    print(
        f"  mean force {report['mean_force_rise_n']:+.1f} N over the static {report['static_mesh_force_n']:.0f} N "
        f"(the gear's inertia torque: {report['inertia_force_n']:+.1f} N)"
    )
    largest = report["largest_fluctuation"]
    if largest is not None:
        crossing = largest.get("nearest_crossing")
        near = (f"; nearest crossing {crossing['harmonic']} x mesh = {crossing['mode_hz']:.0f} Hz at "
                f"{crossing['crossing_rpm']:.0f} rpm" if crossing else "")  # fmt: skip
        print(
            f"  fluctuation about the running mean (SD per {report['fluctuation_bin_rpm']:g} rpm): median "
            f"{report['median_fluctuation_sd_n']:.1f} N, largest {largest['sd_n']:.1f} N at {largest['speed_rpm']:.0f} rpm{near}"
        )
    return 0


def thermal(args: argparse.Namespace) -> int:
    import dataclasses
    import itertools

    from twin.studies import thermal_fit, thermal_study

    config = gearbox(args.gearbox, args.gearbox_default)
    geometry, material, operating, dynamics = config.twin_parts()  # exit 2 naming what the config lacks
    gear_torques = (
        tuple(args.torques)
        if args.torques
        else tuple(operating.gear_torque_nm(t, geometry.ratio) for t in operating.test_torques_nm)
    )
    from twin.thermal import THERMAL_RANGES

    given = {k: v for k, v in (("e_t", args.e_t), ("film_damping_share", args.film_damping_share)) if v is not None}
    for key, value in given.items():
        lo, hi, _ = THERMAL_RANGES[key]
        if not lo <= value <= hi:
            raise UsageError(f"--{key.replace('_', '-')} {value:g}: must lie in its calibration range [{lo:g}, {hi:g}]")
    path = dataclasses.replace(config.thermal, **given)
    pinion_torques = tuple(t / geometry.ratio for t in gear_torques)  # the thermal study speaks pinion torque, as paper b
    if args.model == "geometry" or args.gear_excess_share is not None:
        return _thermal_geometry(args, config, path, pinion_torques)
    fit = None
    if args.fit_ratio is not None:
        if given or len(pinion_torques) < 2:
            raise UsageError("--fit-ratio fits E_t and the film share itself, over at least two torques: leave out "
                             "--e-t and --film-damping-share")  # fmt: skip
        err(f"fitting E_t and the film's damping share to a ratio of {args.fit_ratio:g} (about 30 twin runs) ...")
        path, ratio = thermal_fit(geometry, dynamics, speed_rpm=args.speed_rpm, oil_temps_c=tuple(args.oil_temp_c),
                                  torques_nm=(min(pinion_torques), max(pinion_torques)), target_ratio=args.fit_ratio,
                                  path=path, expansion_per_k=material.thermal_expansion_per_k)  # fmt: skip
        fit = {"target_ratio": args.fit_ratio, "ratio": ratio, "e_t": path.e_t, "film_damping_share": path.film_damping_share}
    accels = config.sensors_of("accelerometer")
    rows = thermal_study(
        geometry, dynamics, speed_rpm=args.speed_rpm, oil_temps_c=tuple(args.oil_temp_c), path=path,
        torques_nm=pinion_torques, chain=accels[0].chain() if accels else None, expansion_per_k=material.thermal_expansion_per_k,
    )  # fmt: skip
    report = {"gearbox": config.id, "speed_rpm": args.speed_rpm, "oil_temp_c": list(args.oil_temp_c),
              "thermal_path": dataclasses.asdict(path), "fit": fit, "rows": rows,
              "rises_fall_with_torque": all(a["rms_rise"] > b["rms_rise"] for a, b in itertools.pairwise(rows))}  # fmt: skip
    if args.plot:
        from twin.plots import thermal_png

        write_png(args.plot, thermal_png(report, title=f"{config.id} at {args.speed_rpm:g} rpm"))
    if args.json:
        print_json(report)
        return 0
    _print_thermal(config.id, args, report)
    return 0


def _print_thermal(gearbox_id: str, args: argparse.Namespace, report: dict[str, Any]) -> None:
    path, rows, fit = report["thermal_path"], report["rows"], report["fit"]
    if fit is not None:
        print(
            f"fitted to a light/heavy RMS rise ratio of {fit['target_ratio']:g}: E_t = {fit['e_t']:.4g}, film damping "
            f"share {fit['film_damping_share']:.3g}, ratio {fit['ratio']:.3g}"
        )
    print(
        f"{gearbox_id} at {args.speed_rpm:g} rpm, oil {args.oil_temp_c[0]:g} -> {args.oil_temp_c[1]:g} degC "
        f"(E_t = {path['e_t']:g}, film damping share {path['film_damping_share']:g}, set up at "
        f"{path['setup_temp_c']:g} degC; dE/dT/E = {path['youngs_modulus_slope_per_k']:g} /K): twin beside paper b section 4"
    )
    if rows:
        z0, z1 = rows[0]["mesh_damping_cold"], rows[0]["mesh_damping_hot"]
        print(f"  mesh damping ratio {z0:.4g} -> {z1:.4g} (the oil film's share thins with the oil)")
    print(
        "  torque gear / pinion (N·m)   k_mesh cold -> hot (MN/m)   mesh mode (Hz)    "
        "RMS rise: twin / paper   SD rise: twin / paper"
    )
    for r in rows:
        pr = f"{100 * r['paper_b_rms_rise']:.2f} %" if r["paper_b_rms_rise"] is not None else "-"
        ps = f"{100 * r['paper_b_sd_rise']:.2f} %" if r["paper_b_sd_rise"] is not None else "-"
        print(
            f"  {r['gear_torque_nm']:8.1f} / {r['pinion_torque_nm']:5.0f}        {r['k_mesh_cold_n_m'] / 1e6:8.1f} -> "
            f"{r['k_mesh_hot_n_m'] / 1e6:6.1f}        {r['mesh_mode_cold_hz']:6.0f} -> {r['mesh_mode_hot_hz']:6.0f}   "
            f"{100 * r['rms_rise']:8.2f} % / {pr:>8}    {100 * r['sd_rise']:8.2f} % / {ps:>8}"
        )
    if not report["rises_fall_with_torque"]:
        print("  note: the rise does not fall with the torque here as paper b's does: the oil film's damping outweighs "
              "E_t's softening (docs/twin-thermal.md has the map)")  # fmt: skip


def _thermal_geometry(args: argparse.Namespace, config: Any, path: Any, pinion_torques: tuple[float, ...]) -> int:
    """``twin thermal --model geometry``: the bodies' growth as geometry (twin.thermal_geometry)."""
    import dataclasses

    from twin.errors import TwinError
    from twin.thermal_geometry import geometric_thermal_study

    if args.model != "geometry":
        raise UsageError("--gear-excess-share belongs to --model geometry")
    if args.fit_ratio is not None or args.e_t is not None:
        raise UsageError("--model geometry has no E_t: leave out --e-t and --fit-ratio")
    geometry, material, _, dynamics = config.twin_parts()
    accels = config.sensors_of("accelerometer")
    try:
        rows = geometric_thermal_study(geometry, dynamics, speed_rpm=args.speed_rpm, torques_nm=pinion_torques,
                                       oil_temps_c=tuple(args.oil_temp_c), path=path,
                                       chain=accels[0].chain() if accels else None,
                                       expansion_per_k=material.thermal_expansion_per_k,
                                       gear_excess_share=args.gear_excess_share)  # fmt: skip
    except TwinError as exc:
        raise UsageError(str(exc)) from None
    report = {"gearbox": config.id, "model": "geometry", "speed_rpm": args.speed_rpm, "oil_temp_c": list(args.oil_temp_c),
              "thermal_path": dataclasses.asdict(path), "fit": None, "rows": rows}  # fmt: skip
    if args.plot:
        from twin.plots import thermal_png

        write_png(args.plot, thermal_png(report, title=f"{config.id} at {args.speed_rpm:g} rpm, growth as geometry"))
    if args.json:
        print_json(report)
        return 0
    print(f"{config.id} at {args.speed_rpm:g} rpm, oil {args.oil_temp_c[0]:g} -> {args.oil_temp_c[1]:g} degC: the bodies' "
          f"growth as geometry in the loaded contact (set up at {path.setup_temp_c:g} degC; twin.thermal_geometry), "
          "beside paper b section 4")  # fmt: skip
    print("  torque gear / pinion (N·m)   bodies hot (degC)   pitch mismatch (um)   backlash hot (um)   "
          "RMS rise: twin / paper   SD rise: twin / paper")  # fmt: skip
    for r in rows:
        pr = f"{100 * r['paper_b_rms_rise']:.2f} %" if r["paper_b_rms_rise"] is not None else "-"
        ps = f"{100 * r['paper_b_sd_rise']:.2f} %" if r["paper_b_sd_rise"] is not None else "-"
        print(f"  {r['gear_torque_nm']:8.1f} / {r['pinion_torque_nm']:5.0f}        {r['pinion_body_c'][1]:5.1f} / "
              f"{r['gear_body_c'][1]:5.1f}       {r['pitch_mismatch_cold_um']:.3f} -> {r['pitch_mismatch_hot_um']:.3f}"
              f"         {r['backlash_hot_um']:6.1f}          {100 * r['rms_rise']:8.2f} % / {pr:>8}    "
              f"{100 * r['sd_rise']:8.2f} % / {ps:>8}")  # fmt: skip
    return 0
