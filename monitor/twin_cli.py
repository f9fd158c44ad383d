"""``gearwatch twin ...``: the nonlinear twin from the command line (bifurcation, lyapunov, orbit)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from typing import Any

import numpy as np

from .config import load_config, resolve_config_path

__all__ = ["TwinUsageError", "add_twin_parser"]

MODELS = ("bevel", "sdof", "lorenz", "duffing")
# names a user may say for the SDOF oscillator's parameters, as paper c names the bevel's
SDOF_ALIASES = {"epsilon": "alt_force", "mean_load": "mean_force", "F": "mean_force"}


class TwinUsageError(ValueError):
    """A twin command asked for something the model does not have (exit 2, like a usage error)."""


def _err(*args: object) -> None:
    print(*args, file=sys.stderr)


def _sweep_range(text: str) -> tuple[float, float, int]:
    try:
        a, b, n = text.split(":")
        lo, hi, count = float(a), float(b), int(n)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected A:B:N, for example 0.5:3.0:400") from None
    if count < 1 or not (math.isfinite(lo) and math.isfinite(hi)):
        raise argparse.ArgumentTypeError(f"{text!r}: N must be >= 1 and A, B finite numbers")
    return lo, hi, count


def _setting(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"{text!r}: expected NAME=VALUE, for example omega=1.6")
    try:
        return name.strip(), float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: {value!r} is not a number") from None


def _param_name(model: str, name: str) -> str:
    return SDOF_ALIASES.get(name, name) if model == "sdof" else name


def _build_system(args: argparse.Namespace) -> Any:
    from twin import nonlinear as nl

    if args.model == "bevel":
        if args.gearbox:
            g = load_config(resolve_config_path(args.gearbox)).geometry
            geometry = bevel_geometry(g)
            if g.contact_ratio is None:
                _err(f"note: {args.gearbox} gives no [geometry] contact_ratio; k(t) uses paper c's 1.353")
            system: Any = nl.MultistateBevel.from_geometry(geometry, contact_ratio=g.contact_ratio or 1.353)
        else:
            system = nl.example_differential_bevel()
    elif args.gearbox:
        raise TwinUsageError(f"--gearbox applies to --model bevel, not {args.model}")
    else:
        system = {"sdof": nl.BacklashOscillator, "lorenz": nl.Lorenz, "duffing": nl.DuffingOscillator}[args.model]()
    numeric = {f.name for f in dataclasses.fields(system) if isinstance(getattr(system, f.name), int | float)}
    changes: dict[str, Any] = {}
    for name, value in args.set or []:
        key = _param_name(args.model, name)
        if key not in numeric:
            raise TwinUsageError(f"--set {name}={value:g}: {args.model} has no numeric parameter {key!r}; "
                             f"choose one of {', '.join(sorted(numeric))}")
        changes[key] = bool(value) if isinstance(getattr(system, key), bool) else value
    return dataclasses.replace(system, **changes)


def _common(p: argparse.ArgumentParser, *, default_model: str, models: tuple[str, ...] = MODELS) -> None:
    p.add_argument("--model", choices=models, default=default_model,
                   help="bevel: paper c's multi-state bevel model; sdof: the Kahraman-Singh backlash oscillator; "
                        "lorenz, duffing: Lyapunov benchmarks (default: %(default)s)")
    p.add_argument("--gearbox", metavar="CFG", default=None,
                   help="for --model bevel: take the line of action and contact ratio from this gearbox config "
                        "(default: paper c's 10/16 differential pair)")
    p.add_argument("--set", action="append", type=_setting, metavar="NAME=VALUE",
                   help="set a model parameter, for example --set epsilon=0.3 (repeatable)")
    p.add_argument("--transient", type=int, default=300, help="forcing periods discarded (default: %(default)s)")
    p.add_argument("--record", type=int, default=100, help="forcing periods recorded (default: %(default)s)")
    p.add_argument("--steps", type=int, default=128,
                   help="RK4 steps per forcing period; switches are located inside steps (default: %(default)s)")
    p.add_argument("--json", action="store_true", help="print the result as one JSON document on stdout")


def _cmd_bifurcation(args: argparse.Namespace) -> int:
    from twin import nonlinear as nl

    system = _build_system(args)
    lo, hi, n = args.range
    directions = tuple(d.strip() for d in args.directions.split(","))
    param = _param_name(args.model, args.param)
    bad = [d for d in directions if d not in ("up", "down")]
    if bad:
        raise TwinUsageError(f"--directions {args.directions!r}: {bad[0]!r} is not up or down")
    floats = {f.name for f in dataclasses.fields(system) if type(getattr(system, f.name)) is float}
    if param not in floats:
        raise TwinUsageError(f"--param {args.param}: {args.model} has no such parameter; choose one of "
                             f"{', '.join(sorted(floats))}")
    t0 = time.perf_counter()
    b = nl.bifurcation_diagram(system, param, np.linspace(lo, hi, n), n_transient=args.transient,
                               n_record=args.record, steps_per_period=args.steps, directions=directions,
                               continuation=not args.no_continuation, lyapunov=args.lyapunov)
    elapsed = time.perf_counter() - t0
    _err(f"{n} values x {len(directions)} direction(s) x {args.transient + args.record} periods in {elapsed:.2f} s")
    if args.plot:
        from twin.nonlinear_plots import plot_bifurcation

        gap = getattr(system, "backlash", getattr(system, "gap", None))
        _err(f"plot: {plot_bifurcation(b, args.plot, backlash=gap)}")
    if args.json:
        doc = b.to_dict()
        doc.update(model=args.model, elapsed_s=elapsed, settings=_settings(system))
        print(json.dumps(doc))
        return 0
    heads = "  ".join(f"{d:>30s}" for d in directions)
    print(f"{param:>10s}  {heads}")
    for j, v in enumerate(b.values):
        cells = []
        for d in range(len(directions)):
            c = b.classes[d][j]
            lam = b.lyapunov_max[d][j]
            extra = f" λ={lam:+.3f}" if math.isfinite(lam) else ""
            cells.append(f"{c.label:>9s} sep {c.separations_per_period:4.2f} back {c.back_contacts_per_period:4.2f}{extra}")
        print(f"{v:10.4f}  " + "  ".join(f"{c:>30s}" for c in cells))
    return 0


def _settings(system: Any) -> dict[str, Any]:
    return {f.name: getattr(system, f.name) for f in dataclasses.fields(system)}


def _cmd_lyapunov(args: argparse.Namespace) -> int:
    from twin import nonlinear as nl

    system = _build_system(args)
    k = args.exponents if args.exponents else system.dimension
    t0 = time.perf_counter()
    orbit = nl.simulate(system, n_transient=args.transient, n_record=args.record, steps_per_period=args.steps,
                        n_lyapunov=k)
    elapsed = time.perf_counter() - t0
    lyap = orbit.lyapunov
    cls = orbit.classify() if hasattr(system, "mesh_switch_index") else None
    if args.json:
        print(json.dumps({
            "model": args.model, "exponents": lyap.tolist(), "sum": float(lyap.sum()),
            "includes_time_direction": False, "motion": cls.label if cls else None,
            "periods": args.record, "elapsed_s": elapsed, "settings": _settings(system),
        }))
        return 0
    span = "renormalisation intervals of" if system.autonomous else "forcing periods of"
    print(f"{args.model}: {k} Lyapunov exponent(s) over {args.record} {span} {system.period:.4g} ({elapsed:.2f} s)")
    for i, v in enumerate(lyap, 1):
        print(f"  λ{i} = {v:+.5f}")
    print(f"  sum = {lyap.sum():+.5f}" + ("" if system.autonomous else "  (the time direction adds a 0)"))
    if cls:
        print(f"motion: {cls.label}")
    return 0


def _cmd_orbit(args: argparse.Namespace) -> int:
    from twin import nonlinear as nl

    system = _build_system(args)
    orbit = nl.simulate(system, n_transient=args.transient, n_record=args.record, steps_per_period=args.steps,
                        n_lyapunov=1, trajectory_stride=max(1, args.steps // 64))
    cls = orbit.classify()
    if args.plot:
        from twin.nonlinear_plots import plot_orbit

        _err(f"plot: {plot_orbit(orbit, args.plot)}")
    doc = {
        "model": args.model, "motion": cls.label, "period": cls.period,
        "separations_per_period": cls.separations_per_period, "back_contacts_per_period": cls.back_contacts_per_period,
        "lyapunov_max": float(orbit.lyapunov[0]), "switches": orbit.switches, "grazing": orbit.grazing,
        "poincare_time_section": orbit.strobe[:, orbit.mesh_coordinate].tolist(), "settings": _settings(system),
    }
    if args.json:
        print(json.dumps(doc))
        return 0
    print(f"{args.model}: motion {cls.label}, separations/period {cls.separations_per_period:.3f}, "
          f"back contacts/period {cls.back_contacts_per_period:.3f}, λ_max {orbit.lyapunov[0]:+.4f}")
    return 0


def _cmd_paper_c(args: argparse.Namespace) -> int:
    from twin.paper_c import paper_c_figures

    t0 = time.perf_counter()
    paths = paper_c_figures(args.out, n_values=args.values)
    _err(f"{len(paths)} figures in {time.perf_counter() - t0:.1f} s")
    if args.json:
        print(json.dumps({"figures": [str(p) for p in paths]}))
    else:
        for p in paths:
            print(p)
    return 0


def bevel_geometry(g: Any) -> Any:
    """The twin's :class:`twin.geometry.BevelGeometry` of a config's ``[geometry]`` section."""
    from twin.geometry import BevelGeometry

    return BevelGeometry.from_values(
        pinion_teeth=g.pinion_teeth, gear_teeth=g.gear_teeth, module_mm=g.module_mm, face_width_mm=g.face_width_mm,
        normal_pressure_angle_deg=g.normal_pressure_angle_deg, mean_spiral_angle_deg=g.mean_spiral_angle_deg,
        shaft_angle_deg=g.shaft_angle_deg, pitch_cone_pinion_deg=g.pitch_cone_pinion_deg)  # fmt: skip


def eight_dof_from_config(config: Any, *, torque_nm: float | None = None) -> tuple[Any, Any]:
    """The linear 8-DOF model of a gearbox config: its geometry, its [dynamics] masses, inertias and
    bearings, and the ISO 10300 Method B mesh stiffness at `torque_nm` (default the rated torque)."""
    from twin.dynamics import EightDof
    from twin.stiffness import iso10300_stiffness

    d = config.dynamics
    geometry = bevel_geometry(config.geometry)
    torque = config.operating.rated_torque_nm if torque_nm is None else torque_nm
    stiffness = iso10300_stiffness(geometry, torque_nm=torque)
    return EightDof(
        geometry, d.pinion_mass_kg, d.gear_mass_kg, d.pinion_inertia_kg_m2, d.gear_inertia_kg_m2,
        d.bearing_stiffness_n_m, stiffness.mesh_stiffness_n_m, d.bearing_damping_ratio, d.mesh_damping_ratio,
    ), stiffness


def _cmd_modes(args: argparse.Namespace) -> int:
    from twin.dynamics import DOF_NAMES
    from twin.stiffness import iso10300_resonance_rpm

    config = load_config(resolve_config_path(args.gearbox))
    model, stiffness = eight_dof_from_config(config, torque_nm=args.torque_nm)
    md = model.modes()
    energy = model.mesh_energy_fractions(md)
    z1 = config.geometry.pinion_teeth
    lo, hi = config.operating.speed_range_rpm
    rows: list[dict[str, Any]] = []
    for i in range(len(md.frequency_hz)):
        f = float(md.frequency_hz[i])
        shape = md.shapes[:, i]
        dominant = DOF_NAMES[int(np.argmax(np.abs(shape) * np.sqrt(np.diag(model.mass_matrix()))))]
        # pinion speeds in the operating range where mesh harmonic k reaches this mode: n = 60 f / (k z1)
        critical = [{"harmonic": k, "pinion_rpm": 60.0 * f / (k * z1)} for k in range(1, config.analysis.n_harmonics + 1)
                    if f > 0 and lo <= 60.0 * f / (k * z1) <= hi]  # fmt: skip
        rows.append({"mode": i, "frequency_hz": f, "mesh_energy_fraction": float(energy[i]), "dominant_dof": dominant,
                     "critical_speeds": critical})  # fmt: skip
    mesh_mode = int(np.argmax(energy))
    report = {
        "gearbox": config.id,
        "mesh_stiffness_n_m": model.mesh_stiffness_n_m,
        "c_gamma_n_mm_um": stiffness.c_gamma_n_mm_um,
        "torsional_two_dof_hz": model.torsional_frequency_hz,
        "mesh_mode": mesh_mode,
        "mesh_mode_hz": float(md.frequency_hz[mesh_mode]),
        "iso10300_resonance_rpm": iso10300_resonance_rpm(model.geometry, density_kg_m3=config.material.density_kg_m3),
        "modes": rows,
    }
    if args.plot:
        _campbell_plot(args.plot, config, md.frequency_hz, energy)
    if args.json:
        print(json.dumps(report))
        return 0
    print(f"{config.id}: k_mesh {model.mesh_stiffness_n_m:.3g} N/m (ISO 10300 c_gamma {stiffness.c_gamma_n_mm_um:.3g}), "
          f"torsional 2-DOF {model.torsional_frequency_hz:.1f} Hz, ISO 10300 n_E1 {report['iso10300_resonance_rpm']:.0f} rpm")
    for r in rows:
        crit = ", ".join(f"{c['harmonic']}x at {c['pinion_rpm']:.0f} rpm" for c in r["critical_speeds"])
        mark = "  <- mesh mode" if r["mode"] == mesh_mode else ""
        print(f"  mode {r['mode']}: {r['frequency_hz']:9.1f} Hz  mesh energy {r['mesh_energy_fraction']:5.1%}  "
              f"({r['dominant_dof']}){'  critical: ' + crit if crit else ''}{mark}")
    return 0


def _pair_model(args: argparse.Namespace) -> tuple[Any, Any]:
    """The config's 8-DOF model under the gear load `--torque-nm` (pinion side: z1/z2 of it for the
    ISO load factor), with the contact-line stiffness series (profile contact extended by the load),
    the STE and the backlash."""
    from twin.response import GearPairModel

    config = load_config(resolve_config_path(args.gearbox))
    ratio = config.geometry.pinion_teeth / config.geometry.gear_teeth
    linear, stiffness = eight_dof_from_config(config, torque_nm=args.torque_nm * ratio)
    model = GearPairModel.loaded(linear, load_torque_nm=args.torque_nm, single_stiffness_n_m=stiffness.single_stiffness_n_m,
                                 te_amplitude_m=args.te_um * 1e-6, backlash_m=args.backlash_um * 1e-6)  # fmt: skip
    return config, model


def _response_plot(path: str, title: str, r: Any, housing: np.ndarray, mesh_hz: float | None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(9, 8))
    t_ms = (r.time_s - r.time_s[0]) * 1e3
    axes[0].plot(t_ms, r.mesh_force_n, color="C0", linewidth=0.8)
    axes[0].set_ylabel("mesh force (N)")
    axes[1].plot(t_ms, r.dte_m * 1e6, color="C1", linewidth=0.8)
    axes[1].set_ylabel("DTE (µm)")
    axes[1].set_xlabel("time (ms)")
    dt = float(r.time_s[1] - r.time_s[0])
    f = np.fft.rfftfreq(len(housing), dt)
    amp = 2 * np.abs(np.fft.rfft(housing * np.hanning(len(housing)))) / np.sum(np.hanning(len(housing)))
    axes[2].semilogy(f, amp + 1e-12, color="C2", linewidth=0.8)
    if mesh_hz:
        for k in range(1, 6):
            axes[2].axvline(k * mesh_hz, color="C3", alpha=0.4, linestyle=":")
    axes[2].set_xlim(0, min(f[-1], 6.5 * mesh_hz) if mesh_hz else f[-1])
    axes[2].set_xlabel("frequency (Hz)")
    axes[2].set_ylabel("housing accel. (m/s²)")
    axes[0].set_title(title)
    for ax in axes:
        ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _cmd_response(args: argparse.Namespace) -> int:
    from twin.response import steady_state

    config, model = _pair_model(args)
    r = steady_state(model, speed_rpm=args.speed_rpm, record_periods=args.periods, steps_per_mesh=args.steps_per_mesh)
    a = r.housing_acceleration(model)
    mesh_hz = float(r.mesh_hz[0])
    period = len(r.mesh_force_n) - 1
    f = r.mesh_force_n[:-1] - np.mean(r.mesh_force_n[:-1])
    spec = np.abs(np.fft.rfft(f)) * 2 / period
    lines = [float(spec[k * args.periods]) for k in range(1, 6) if k * args.periods < len(spec)]
    report = {
        "gearbox": config.id, "speed_rpm": args.speed_rpm, "gear_torque_nm": args.torque_nm, "mesh_hz": mesh_hz,
        "converged": r.converged, "transient_mesh_periods": r.transient_periods,
        "static_mesh_force_n": model.static_mesh_force_n, "mesh_force_min_n": float(np.min(r.mesh_force_n)),
        "mesh_force_max_n": float(np.max(r.mesh_force_n)), "kv": float(np.max(r.mesh_force_n)) / model.static_mesh_force_n,
        "tooth_separation": bool(r.separated_steps), "dte_pp_um": float(np.ptp(r.dte_m)) * 1e6,
        "mesh_force_harmonics_n": lines, "housing_accel_rms_m_s2": float(np.sqrt(np.mean(a * a))),
    }  # fmt: skip
    if args.plot:
        _response_plot(args.plot, f"{config.id}: {args.speed_rpm:g} rpm, {args.torque_nm:g} N·m on the gear", r, a, mesh_hz)
    if args.json:
        print(json.dumps(report))
        return 0
    print(f"{config.id} at {args.speed_rpm:g} rpm, {args.torque_nm:g} N·m: mesh {mesh_hz:.1f} Hz, steady after "
          f"{r.transient_periods} mesh periods{'' if r.converged else ' (NOT converged)'}")
    print(f"  mesh force {report['mesh_force_min_n']:.0f} .. {report['mesh_force_max_n']:.0f} N (static "
          f"{model.static_mesh_force_n:.0f} N), Kv {report['kv']:.3f}, tooth separation: {'yes' if r.separated_steps else 'no'}")
    print("  mesh-force harmonics (N): " + ", ".join(f"{k + 1}x {v:.1f}" for k, v in enumerate(lines)))
    rms = report["housing_accel_rms_m_s2"]
    print(f"  DTE {report['dte_pp_um']:.3f} um peak to peak; housing acceleration {rms:.3f} m/s² RMS")
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    from twin.response import kv_sweep

    config, model = _pair_model(args)
    lo, hi, n = args.range
    speeds = np.linspace(max(lo, 1.0), hi, n)
    t0 = time.perf_counter()
    kv, periods = kv_sweep(model, speeds, steps_per_mesh=args.steps_per_mesh)
    elapsed = time.perf_counter() - t0
    md = model.linear.modes()
    energy = model.linear.mesh_energy_fractions(md)
    z1 = config.geometry.pinion_teeth
    f_mode = float(md.frequency_hz[int(np.argmax(energy))])
    report = {"gearbox": config.id, "speeds_rpm": speeds.tolist(), "kv": kv.tolist(), "transient_periods": periods.tolist(),
              "mesh_mode_hz": f_mode, "critical_rpm": {k: 60 * f_mode / (k * z1) for k in range(1, 6)},
              "seconds": elapsed}  # fmt: skip
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(9, 4))
        ax.plot(speeds, kv, color="C0", marker=".", linewidth=1)
        for k, rpm in report["critical_rpm"].items():
            if speeds[0] <= rpm <= speeds[-1]:
                ax.axvline(rpm, color="C3", alpha=0.5, linestyle=":")
                ax.text(rpm, ax.get_ylim()[1], f"{k}×", color="C3", ha="center", va="bottom", fontsize=8)
        ax.set_xlabel("pinion speed (rpm)")
        ax.set_ylabel("Kv = max dynamic / static mesh force")
        ax.set_title(f"{config.id}: dynamic load factor; dotted: k × mesh = mesh mode {f_mode:.0f} Hz", pad=14)
        ax.grid(alpha=0.3)
        fig.savefig(args.plot, dpi=110, bbox_inches="tight")
        plt.close(fig)
    if args.json:
        print(json.dumps(report))
        return 0
    i = int(np.argmax(kv))
    print(f"{config.id}: {n} speeds in {elapsed:.1f} s; Kv max {kv[i]:.3f} at {speeds[i]:.0f} rpm; mesh mode {f_mode:.0f} Hz "
          "(critical: " + ", ".join(f"{k}x {rpm:.0f} rpm" for k, rpm in report["critical_rpm"].items()) + ")")
    return 0


def _cmd_runup(args: argparse.Namespace) -> int:
    from twin.response import run_up

    config, model = _pair_model(args)
    r = run_up(
        model, start_rpm=args.from_rpm, end_rpm=args.to_rpm, duration_s=args.duration_s, steps_per_mesh=args.steps_per_mesh
    )
    a = r.housing_acceleration(model)
    report = {"gearbox": config.id, "from_rpm": args.from_rpm, "to_rpm": args.to_rpm, "duration_s": args.duration_s,
              "mesh_force_max_n": float(np.max(r.mesh_force_n)), "mesh_force_min_n": float(np.min(r.mesh_force_n)),
              "tooth_separation": bool(r.separated_steps), "samples": len(r.time_s)}  # fmt: skip
    if args.plot:
        title = f"{config.id}: run-up {args.from_rpm:g} -> {args.to_rpm:g} rpm in {args.duration_s:g} s"
        _response_plot(args.plot, title, r, a, None)
    if args.json:
        print(json.dumps(report))
        return 0
    print(f"{config.id}: run-up {args.from_rpm:g} -> {args.to_rpm:g} rpm in {args.duration_s:g} s: mesh force "
          f"{report['mesh_force_min_n']:.0f} .. {report['mesh_force_max_n']:.0f} N, tooth separation: "
          f"{'yes' if r.separated_steps else 'no'}")
    return 0


def _pair_args(p: Any, *, speed: bool = True) -> None:
    p.add_argument("--gearbox", required=True, metavar="CFG", help="gearbox config (path or shipped name)")
    if speed:
        p.add_argument("--speed-rpm", type=float, required=True, help="pinion speed (rpm)")
    p.add_argument("--torque-nm", type=float, required=True, help="load torque on the gear (N·m)")
    p.add_argument("--te-um", type=float, default=2.0, help="static transmission error amplitude (µm, default %(default)s)")
    p.add_argument("--backlash-um", type=float, default=100.0, help="backlash along the line of action (µm, default %(default)s)")
    p.add_argument("--steps-per-mesh", type=int, default=64, help="RK4 steps per mesh period (default %(default)s)")
    p.add_argument("--plot", metavar="FILE", help="write a PNG")
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")


def _cmd_thermal(args: argparse.Namespace) -> int:
    from twin.rig import PAPER_B_RMS_RISE, PAPER_B_SD_RISE
    from twin.thermal import E_T_DEFAULT, thermal_vibration_table

    config = load_config(resolve_config_path(args.gearbox))
    torques = tuple(args.torques) if args.torques else tuple(config.operating.test_torques_nm)
    temps = (args.oil_temp_c[0] + 2.0, args.oil_temp_c[1] + 2.0)  # the rig's body runs 2 K above the spray
    rows: list[dict[str, Any]] = []
    for tq in torques:
        linear_t, _ = eight_dof_from_config(config, torque_nm=tq)
        rows += thermal_vibration_table(linear_t, speed_rpm=args.speed_rpm, torques_nm=(tq,), body_temps_c=temps)
    for r in rows:
        key = (float(args.speed_rpm), r["torque_nm"])
        r["paper_b_rms_rise"] = PAPER_B_RMS_RISE.get(key)
        r["paper_b_sd_rise"] = PAPER_B_SD_RISE.get(key)
    report = {"gearbox": config.id, "speed_rpm": args.speed_rpm, "oil_temp_c": list(args.oil_temp_c), "e_t": E_T_DEFAULT,
              "rows": rows}  # fmt: skip
    if args.json:
        print(json.dumps(report))
        return 0
    print(f"{config.id} at {args.speed_rpm:g} rpm, oil {args.oil_temp_c[0]:g} -> {args.oil_temp_c[1]:g} degC "
          f"(E_t = {E_T_DEFAULT:g}, uncalibrated): twin beside paper b section 4")  # fmt: skip
    print("  torque   k_mesh cold -> hot (MN/m)   mesh mode (Hz)    RMS rise: twin / paper   SD rise: twin / paper")
    for r in rows:
        pr = f"{100 * r['paper_b_rms_rise']:.2f} %" if r["paper_b_rms_rise"] is not None else "-"
        ps = f"{100 * r['paper_b_sd_rise']:.2f} %" if r["paper_b_sd_rise"] is not None else "-"
        print(f"  {r['torque_nm']:5.0f}   {r['k_mesh_cold_n_m'] / 1e6:8.1f} -> {r['k_mesh_hot_n_m'] / 1e6:6.1f}"
              f"        {r['mesh_mode_cold_hz']:6.0f} -> {r['mesh_mode_hot_hz']:6.0f}   {100 * r['rms_rise']:8.2f} % / {pr:>8}"
              f"    {100 * r['sd_rise']:8.2f} % / {ps:>8}")  # fmt: skip
    return 0


def _campbell_plot(path: str, config: Any, freqs: np.ndarray, energy: np.ndarray) -> None:
    """Campbell diagram: mesh harmonics against pinion speed over the modes; crossings are critical speeds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    z1 = config.geometry.pinion_teeth
    lo, hi = config.operating.speed_range_rpm
    rpm = np.linspace(lo, hi, 200)
    fig, ax = plt.subplots(figsize=(8, 5))
    top = 0.0
    for k in range(1, config.analysis.n_harmonics + 1):
        f = k * z1 * rpm / 60.0
        top = max(top, float(f[-1]))
        ax.plot(rpm, f, color="C0", linewidth=1)
        ax.text(rpm[-1], f[-1], f" {k}x", va="center", fontsize=8, color="C0")
    labelled: list[float] = []
    for f, e in zip(freqs, energy, strict=True):
        if 0 < f < 1.3 * top:
            ax.axhline(f, color="C3" if e > 0.5 else "0.6", linewidth=2 if e > 0.5 else 0.8, alpha=0.8)
            if all(abs(f - g) > 0.04 * top for g in labelled):  # repeated (symmetric) modes labelled once
                ax.text(rpm[0], f, f"{f:.0f} Hz ({e:.0%} mesh)", va="bottom", fontsize=7)
                labelled.append(float(f))
    ax.set_xlabel("pinion speed (rpm)")
    ax.set_ylabel("frequency (Hz)")
    ax.set_ylim(0, 1.3 * top)
    ax.set_title(f"{config.id}: 8-DOF modes (red: mesh mode) and mesh harmonics")
    ax.grid(alpha=0.3)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def add_twin_parser(sub: Any) -> None:
    t = sub.add_parser("twin", help="the gear-pair twin: 8-DOF modes, nonlinear dynamics (bifurcation, lyapunov, orbit)",
                       description="Run the twin's dynamic models.")
    tsub = t.add_subparsers(dest="twin_command", metavar="SUBCOMMAND")

    b = tsub.add_parser(
        "bifurcation", help="bifurcation diagram against omega or epsilon",
        description="Sweep a parameter and record the Poincaré time section; with continuation each value "
                    "starts from the last state, and sweeping up and down shows hysteresis. Runs on every core.")
    _common(b, default_model="bevel", models=("bevel", "sdof"))
    b.add_argument("--param", default="omega",
                   help="parameter to sweep: omega or epsilon (or any numeric model parameter; default %(default)s)")
    b.add_argument("--range", type=_sweep_range, required=True, metavar="A:B:N", help="N values from A to B")
    b.add_argument("--directions", default="up", help="up, down or up,down (default: %(default)s)")
    b.add_argument("--no-continuation", action="store_true", help="start every value from the static state")
    b.add_argument("--lyapunov", action="store_true", help="also compute the largest Lyapunov exponent per value")
    b.add_argument("--plot", metavar="FILE", help="write the diagram as PNG")
    b.set_defaults(func=_cmd_bifurcation)

    ly = tsub.add_parser("lyapunov", help="Lyapunov spectrum of a model",
                         description="Tangent-space Lyapunov exponents with Gram-Schmidt renormalisation each period; "
                                     "switches are mapped through saltation matrices.")
    _common(ly, default_model="bevel")
    ly.add_argument("--exponents", type=int, default=0, help="how many (default: all)")
    ly.set_defaults(func=_cmd_lyapunov, record=1000)

    o = tsub.add_parser("orbit", help="one steady motion: N-P-Q class, Poincaré maps and phase portrait",
                        description="Simulate one steady motion, classify it N-P-Q (paper c) and plot its "
                                    "phase portrait and Poincaré sections.")
    _common(o, default_model="bevel", models=("bevel", "sdof"))
    o.add_argument("--plot", metavar="FILE", help="write phase portrait and Poincaré maps as PNG")
    o.set_defaults(func=_cmd_orbit)

    m = tsub.add_parser("modes", help="modes of the linear 8-DOF model of a gearbox (Campbell diagram)",
                        description="Undamped modes of the 8-DOF lumped model at the ISO 10300 mean mesh stiffness: "
                                    "frequencies, the mesh's share of each mode's strain energy, and the pinion "
                                    "speeds where a mesh harmonic meets a mode.")
    m.add_argument("--gearbox", required=True, metavar="CFG", help="gearbox config (path or shipped name)")
    m.add_argument("--torque-nm", type=float, default=None, help="pinion torque for the ISO load factor (default: rated)")
    m.add_argument("--plot", metavar="FILE", help="write the Campbell diagram as PNG")
    m.add_argument("--json", action="store_true", help="print the modes as JSON on stdout")
    m.set_defaults(func=_cmd_modes)

    rs = tsub.add_parser("response", help="steady-state response of the 8-DOF twin at one speed and load",
                         description="Integrate the 8-DOF model (compiled RK4) until the motion repeats every mesh "
                                     "period (detected), then report mesh force, Kv, DTE, tooth separation and the "
                                     "housing acceleration; --plot draws force, DTE and the housing spectrum.")
    _pair_args(rs)
    rs.add_argument("--periods", type=int, default=32, help="mesh periods recorded (default %(default)s)")
    rs.set_defaults(func=_cmd_response)
    sw = tsub.add_parser("sweep", help="dynamic load factor Kv over a speed range",
                         description="Kv = max dynamic / static mesh force at each speed (steady state), against the "
                                     "mesh mode's critical speeds.")
    _pair_args(sw, speed=False)
    sw.add_argument("--range", type=_sweep_range, default=(50.0, 5000.0, 100), metavar="A:B:N",
                    help="N pinion speeds from A to B rpm (default 50:5000:100)")
    sw.set_defaults(func=_cmd_sweep, steps_per_mesh=32)
    ru = tsub.add_parser("runup", help="a linear run-up of the pinion (paper a section 4.3)",
                         description="The pinion speed rises linearly; mesh force, DTE and housing acceleration.")
    _pair_args(ru, speed=False)
    ru.add_argument("--from-rpm", type=float, default=0.0, help="start speed (default %(default)s)")
    ru.add_argument("--to-rpm", type=float, default=5000.0, help="end speed (default %(default)s)")
    ru.add_argument("--duration-s", type=float, default=0.5, help="run-up time (default %(default)s)")
    ru.set_defaults(func=_cmd_runup, steps_per_mesh=32)

    th = tsub.add_parser("thermal", help="vibration rise with body temperature, the twin beside paper b",
                         description="Thermal mesh stiffness (paper b section 3) in the 8-DOF twin: housing "
                                     "acceleration RMS and SD at two oil temperatures per torque, beside paper b's "
                                     "measured rises.")
    th.add_argument("--gearbox", default="scuffing-rig", metavar="CFG", help="gearbox config (default: %(default)s)")
    th.add_argument("--speed-rpm", type=float, default=1200.0, help="pinion speed (default: %(default)s)")
    th.add_argument("--torques", type=float, nargs="+", default=None, help="pinion torques (default: the test torques)")
    th.add_argument("--oil-temp-c", type=float, nargs=2, default=(40.0, 80.0), metavar=("COLD", "HOT"),
                    help="oil spray temperatures (default: 40 80)")
    th.add_argument("--json", action="store_true", help="print the table as JSON on stdout")
    th.set_defaults(func=_cmd_thermal)

    pc = tsub.add_parser("paper-c", help="reproduce paper c's findings as PNG figures",
                         description="Bifurcation diagrams against omega and epsilon and the Poincaré maps of "
                                     "1-0-0, 2-2-0 and chaotic motion of paper c's 10/16 differential pair.")
    pc.add_argument("--out", default="paper-c-figures", metavar="DIR", help="output folder (default: %(default)s)")
    pc.add_argument("--values", type=int, default=200, help="values per sweep (default: %(default)s)")
    pc.add_argument("--json", action="store_true", help="print the figure paths as JSON on stdout")
    pc.set_defaults(func=_cmd_paper_c)
