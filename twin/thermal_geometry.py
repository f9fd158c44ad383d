"""The bodies' thermal growth as geometry in the loaded tooth contact: the mechanism paper b names,
built as geometry instead of paper b's secant stiffness (issue 33 item 1), for comparison.

Paper b's k_T = F / (F / k_e + E_t Delta t) (:mod:`twin.thermal`) is a secant stiffness: a constant
thermal deformation does not change a linear spring's dynamic stiffness, yet the twin uses the
secant as the dynamic mesh stiffness. What the thermal deformation does to the mesh as geometry:

* each body grows by alpha r_mi (T_i - T_0) from the set-up temperature T_0 (alpha the material's
  expansion, r_mi the mean pitch radius); on the tooth normal at the pitch point that is
  Delta t_i = alpha r_mi (T_i - T_0) sin alpha_t cos beta_m (paper b's projection, :mod:`twin.thermal`),
  which takes up backlash -- the mesh stiffness changes only once the backlash closes (double-flank
  contact), so the backlash left is reported;
* the transverse base pitch grows with its body's temperature, p_b,i = p_b (1 + alpha (T_i - T_0)):
  bodies at different temperatures give a base-pitch mismatch Delta = p_b alpha (T_1 - T_2) (the
  pinion's pitch longer when it runs hotter), which
  :class:`twin.contact.ToothContact` takes (``pitch_mismatch_m``): each incoming pair engages a little
  late, and the loaded contact gives the stiffness, transmission error and their harmonics at each
  temperature. Its effect against the tooth deflection (F / k) is largest at light load by itself;
* Young's modulus falls with temperature (E(T), as in :mod:`twin.thermal`): the contact's
  single-pair stiffness scales by E(T_mean) / E(T_ref);
* the profile's own change (each involute scaled about its axis) is left out: it is second order
  in alpha (T_1 - T_2) beside the pitch mismatch.

The rig measures one body temperature (the pinion's, an infrared pyrometer); the gear's is modelled
here: both bodies sit at the oil spray's temperature plus their frictional heating, and a gear tooth
meshes z1 / z2 as often as a pinion tooth, so the gear's excess over the oil is z1 / z2 of the
pinion's (``gear_excess_share``; an assumption, not a measurement -- say another share to see its
effect).
"""

from __future__ import annotations

import dataclasses
from typing import Any

from .dynamics import DynamicsSpec
from .errors import TwinError
from .geometry import GearDrawing

__all__ = ["geometric_thermal_study"]


def geometric_thermal_study(
    drawing: GearDrawing,
    dynamics: DynamicsSpec,
    *,
    speed_rpm: float,
    torques_nm: tuple[float, ...],
    oil_temps_c: tuple[float, float],
    path: Any = None,
    chain: Any = None,
    expansion_per_k: float = 11.6e-6,
    body_over_oil_k: float = 2.0,
    gear_excess_share: float | None = None,
    backlash_um: float = 100.0,
    record_periods: int = 32,
) -> list[dict[str, Any]]:
    """Housing RMS and SD of the twin's loaded tooth contact at the cold and hot oil temperature per
    pinion torque with the bodies' growth as geometry (module docstring): the rows of
    :func:`twin.studies.thermal_study` with ``pitch_mismatch_*_um`` and ``backlash_*_um`` (cold,
    hot) and the bodies' temperatures, beside paper b's rises where it has them. The pinion body
    runs `body_over_oil_k` above the oil (the rig simulator's), the gear `gear_excess_share` of that
    (default z1 / z2); the mesh damping at the oil's temperature (`path`'s film share)."""
    from features.time_domain import rms, standard_deviation

    from .response import GearPairModel, steady_state
    from .rig import PAPER_B_RMS_RISE, PAPER_B_SD_RISE
    from .studies import loaded_pair
    from .thermal import ThermalPath, thermal_mesh_stiffness

    if not speed_rpm > 0 or any(not t > 0 for t in torques_nm):
        raise TwinError("the pinion speed and every torque must be > 0")
    p = path or ThermalPath()
    share = drawing.pinion_teeth / drawing.gear_teeth if gear_excess_share is None else float(gear_excess_share)
    if not 0.0 <= share <= 2.0:
        raise TwinError(f"the gear's share of the pinion's frictional excess must be in [0, 2] (got {share:g})")
    rows = []
    for torque in torques_nm:
        base = loaded_pair(drawing, dynamics, gear_torque_nm=torque * drawing.ratio, te_um=0.0, backlash_um=backlash_um)
        assert base.contact is not None
        g = base.linear.geometry
        stats = []
        for oil in oil_temps_c:
            t1, t2 = oil + body_over_oil_k, oil + share * body_over_oil_k
            # E(T) and the growth on the tooth normal (Delta t_1 + Delta t_2) as twin.thermal has them
            th = thermal_mesh_stiffness(g, elastic_stiffness_ref_n_m=1.0, pinion_torque_nm=float(torque), pinion_temp_c=t1,
                                        gear_temp_c=t2, expansion_per_k=expansion_per_k, path=p)  # fmt: skip
            e_factor, growth = th.elastic_n_m, th.normal_expansion_m
            mismatch = base.contact.base_pitch_m * expansion_per_k * (t1 - t2)
            backlash = base.backlash_m - growth
            if not backlash > 0:
                raise TwinError(f"the bodies' growth ({growth * 1e6:.1f} um) closes the {base.backlash_m * 1e6:g} um backlash")
            contact = dataclasses.replace(base.contact, pitch_mismatch_m=mismatch,
                                          single_stiffness_n_m=base.contact.single_stiffness_n_m * e_factor)  # fmt: skip
            linear = dataclasses.replace(
                base.linear, mesh_damping_ratio=base.linear.mesh_damping_ratio * p.mesh_damping_factor(oil)
            )
            pair = GearPairModel.with_contact(linear, contact, load_torque_nm=torque * drawing.ratio, backlash_m=backlash,
                                              te_amplitude_m=0.0).linearized()  # fmt: skip
            r = steady_state(pair, speed_rpm=speed_rpm, record_periods=record_periods)
            a = r.housing_acceleration(pair)
            if chain is not None:
                a = chain.measure(a, oil)
            stats.append((t1, t2, mismatch, backlash, pair.linear.mesh_stiffness_n_m, pair.linear.mesh_mode_hz(),
                          pair.linear.mesh_damping_ratio, float(rms(a)), float(standard_deviation(a))))  # fmt: skip
        (t1c, t2c, mc, jc, kc, fc, zc, rms0, sd0), (t1h, t2h, mh, jh, kh, fh, zh, rms1, sd1) = stats
        key = (float(speed_rpm), float(torque))
        rows.append({
            "pinion_torque_nm": float(torque), "gear_torque_nm": float(torque) * drawing.ratio,
            "pinion_body_c": (t1c, t1h), "gear_body_c": (t2c, t2h),
            "pitch_mismatch_cold_um": mc * 1e6, "pitch_mismatch_hot_um": mh * 1e6,
            "backlash_cold_um": jc * 1e6, "backlash_hot_um": jh * 1e6,
            "k_mesh_cold_n_m": kc, "k_mesh_hot_n_m": kh, "mesh_mode_cold_hz": fc, "mesh_mode_hot_hz": fh,
            "mesh_damping_cold": zc, "mesh_damping_hot": zh,
            "rms_cold_m_s2": rms0, "rms_hot_m_s2": rms1, "sd_cold_m_s2": sd0, "sd_hot_m_s2": sd1,
            "rms_rise": rms1 / rms0 - 1.0, "sd_rise": sd1 / sd0 - 1.0,
            "paper_b_rms_rise": PAPER_B_RMS_RISE.get(key), "paper_b_sd_rise": PAPER_B_SD_RISE.get(key),
        })  # fmt: skip
    return rows
