"""What an analysis window computes: the indicator groups, bearings and per-gearbox settings.

Kept free of the numerical kernels, so a gearbox config can be parsed and checked without loading
numba or scipy.
"""

from __future__ import annotations

from dataclasses import dataclass

from .errors import FeaturesError

__all__ = [
    "ALL_GROUPS",
    "BEARING_DEFECT_NAMES",
    "DEFAULT_GROUPS",
    "GEAR_INDICATORS",
    "MESH_GROUPS",
    "NO_MESH_GROUPS",
    "TIME_NAMES",
    "AnalysisSettings",
    "BearingSpec",
    "FeatureSettings",
    "band_name",
    "indicator_names",
    "indicator_unit",
]

GEAR_INDICATORS = (
    "tsa_rms", "tsa_kurtosis", "tsa_crest_factor", "fm0", "fm4", "m6a", "m8a", "na4", "na4_star", "fm4_star", "nb4", "er",
    "residual_rms_rel",
)  # fmt: skip

DEFAULT_GROUPS = ("time", "mesh", "sidebands", "bands", "resonance", "severity")
# the groups that need the gear pair's tooth counts, and the default set of a rig without a mesh
MESH_GROUPS = ("mesh", "sidebands", "tsa", "cepstrum")
NO_MESH_GROUPS = ("time", "bands", "severity")
ALL_GROUPS = (*DEFAULT_GROUPS, "tsa", "envelope", "cepstrum")
TIME_NAMES = ("rms", "sd", "peak", "crest_factor", "kurtosis")
BEARING_DEFECTS = ("bpfo", "bpfi", "bsf", "ftf")  # features.envelope.BearingFrequencies' lines
BEARING_DEFECT_NAMES = {"bpfo": "outer race (BPFO)", "bpfi": "inner race (BPFI)", "bsf": "rolling element (BSF)",
                        "ftf": "cage (FTF)"}  # fmt: skip


@dataclass(frozen=True, slots=True)
class BearingSpec:
    """A rolling-element bearing on one shaft, for its defect lines in the envelope spectrum."""

    name: str
    shaft: str  # "pinion" or "gear"
    rolling_elements: int
    ball_diameter_mm: float
    pitch_diameter_mm: float
    contact_angle_deg: float = 0.0


@dataclass(frozen=True, slots=True)
class FeatureSettings:
    """What :func:`spectrum_step` and :func:`speed_step` compute.

    ``measured_teeth`` is the tooth count on the shaft whose speed is known (None: a rig without a
    gear mesh, where only the groups outside :data:`MESH_GROUPS` apply); ``mate_teeth`` the count
    on the other (None: that shaft's sidebands and TSA are left out). ``measured_shaft`` says which
    shaft ("pinion" or "gear") is measured.
    """

    measured_teeth: int | None
    mate_teeth: int | None = None
    measured_shaft: str = "pinion"
    groups: tuple[str, ...] = DEFAULT_GROUPS
    n_harmonics: int = 5
    sideband_orders: int = 3
    bands_hz: tuple[tuple[float, float], ...] = ((800.0, 1200.0),)
    resonance_band_hz: tuple[float, float] | None = None
    severity_band_hz: tuple[float, float] = (10.0, 1000.0)
    kurtogram_levels: int = 7
    bearings: tuple[BearingSpec, ...] = ()
    envelope_band_hz: tuple[float, float] | None = None  # a configured band instead of the kurtogram's
    tsa_harmonics: int = 3
    baseline_records: int = 10

    def __post_init__(self) -> None:
        if self.measured_teeth is None:
            mesh = [g for g in self.groups if g in MESH_GROUPS]
            if mesh:
                raise FeaturesError(f"the groups {mesh} need the tooth count of the measured shaft")
        elif self.measured_teeth < 1:
            raise FeaturesError(f"measured_teeth={self.measured_teeth} must be >= 1")
        if self.n_harmonics < 1:
            raise FeaturesError(f"n_harmonics={self.n_harmonics} must be >= 1")
        unknown = [g for g in self.groups if g not in ALL_GROUPS]
        if unknown:
            raise FeaturesError(f"unknown feature group(s) {unknown}; choose from {ALL_GROUPS}")
        for lo, hi in self.bands_hz:
            if not 0 <= lo < hi:
                raise FeaturesError(f"band [{lo}, {hi}] Hz must have 0 <= low < high")
        if self.measured_shaft not in ("pinion", "gear"):
            raise FeaturesError(f"measured_shaft={self.measured_shaft!r} must be 'pinion' or 'gear'")

    @property
    def mate_shaft(self) -> str:
        return "gear" if self.measured_shaft == "pinion" else "pinion"

    def shafts(self) -> list[tuple[str, int, float]]:
        """(name, teeth, frequency ratio to the measured shaft) for each shaft known (without a mesh:
        the measured shaft alone, with 0 teeth)."""
        if self.measured_teeth is None:
            return [(self.measured_shaft, 0, 1.0)]
        out = [(self.measured_shaft, self.measured_teeth, 1.0)]
        if self.mate_teeth:
            out.append((self.mate_shaft, self.mate_teeth, self.measured_teeth / self.mate_teeth))
        return out

    def has(self, group: str) -> bool:
        return group in self.groups


def band_name(lo: float, hi: float) -> str:
    return f"band_{lo:g}_{hi:g}_rms".replace(".", "p")


def indicator_names(s: FeatureSettings) -> list[str]:
    """Every per-channel indicator name `s` produces, in output order."""
    names: list[str] = []
    if s.has("time"):
        names += TIME_NAMES
    if s.has("bands"):
        names += [band_name(lo, hi) for lo, hi in s.bands_hz]
    if s.has("severity"):
        names.append("velocity_rms_mm_s")
    if s.has("envelope"):
        names += ["kurtogram_fc_hz", "kurtogram_bw_hz", "kurtogram_sk", "envelope_rms"]
        names += [f"{b.name}_{k}_amp" for b in s.bearings for k in BEARING_DEFECTS]
        if s.bearings:  # features.bearing's diagnosis, on a band wide enough for the defect lines
            names += ["envelope_band_min_hz", "envelope_band_source"]
            for b in s.bearings:
                for k in BEARING_DEFECTS:
                    names += [
                        f"{b.name}_{k}_hz",
                        f"{b.name}_{k}_prominence_db",
                        f"{b.name}_{k}_harmonics",
                        f"{b.name}_{k}_verdict",
                    ]
                names.append(f"{b.name}_bpfi_sideband_db")
    if s.has("mesh"):
        names += ["mesh_expected_hz", "mesh_measured_hz", "mesh_shift_rel"]
        names += [f"mesh_h{h}_amp" for h in range(1, s.n_harmonics + 1)]
    if s.has("sidebands"):
        for shaft, _, _ in s.shafts():
            names += [f"sb_{shaft}_h{h}_amp" for h in range(1, s.n_harmonics + 1)]
            for n in range(1, s.sideband_orders + 1):
                names += [f"sb_{shaft}_h1_m{n}_amp", f"sb_{shaft}_h1_p{n}_amp"]
            names.append(f"ser_{shaft}")
            for h in range(1, s.n_harmonics + 1):  # features.gear_diagnosis: the sidebands as measured lines
                names += [f"sb_{shaft}_h{h}_peak_hz", f"sb_{shaft}_h{h}_peak_db", f"sb_{shaft}_h{h}_lines"]
        names.append("hunting_tooth_hz")
    if s.has("resonance") and s.resonance_band_hz is not None:
        names += ["resonance_hz", "resonance_width_hz", "resonance_prominence"]
    if s.has("tsa"):
        for shaft, _, _ in s.shafts():
            names += [f"{shaft}_{k}" for k in GEAR_INDICATORS]
            names.append(f"{shaft}_verdict")  # features.gear_diagnosis.GEAR_VERDICTS
    if s.has("cepstrum"):
        names += [f"cepstrum_{shaft}_rahmonic" for shaft, _, _ in s.shafts()]
    return names


@dataclass(frozen=True, slots=True)
class AnalysisSettings:
    """How a gearbox's logs are cut into windows and what each window computes: the ``[analysis]``
    section of a gearbox config."""

    window_s: float = 1.0
    overlap: float = 0.5
    n_harmonics: int = 5
    features: tuple[str, ...] = DEFAULT_GROUPS
    bands_hz: tuple[tuple[float, float], ...] = ((800.0, 1200.0),)
    sideband_orders: int = 3
    resonance_band_hz: tuple[float, float] | None = None
    severity_band_hz: tuple[float, float] = (10.0, 1000.0)
    iso_machine_group: int = 2
    iso_support: str = "rigid"
    kurtogram_levels: int = 7
    envelope_band_hz: tuple[float, float] | None = None
    baseline_records: int = 10
    speed_source: str = "channel"  # "channel", "tach" or "vibration" (tacholess)
    tacholess_range_rpm: tuple[float, float] | None = None

    def window_settings(
        self, *, measured_teeth: int | None, mate_teeth: int | None, measured_shaft: str, bearings: tuple[BearingSpec, ...] = ()
    ) -> FeatureSettings:
        """What each window computes, for the gear pair whose `measured_shaft` speed is known."""
        return FeatureSettings(
            measured_teeth=measured_teeth,
            mate_teeth=mate_teeth,
            measured_shaft=measured_shaft,
            groups=self.features,
            n_harmonics=self.n_harmonics,
            sideband_orders=self.sideband_orders,
            bands_hz=self.bands_hz,
            resonance_band_hz=self.resonance_band_hz,
            severity_band_hz=self.severity_band_hz,
            kurtogram_levels=self.kurtogram_levels,
            envelope_band_hz=self.envelope_band_hz,
            bearings=bearings,
            baseline_records=self.baseline_records,
        )


_DIMENSIONLESS = ("crest_factor", "kurtosis", "shift_rel", "sk", "prominence", "fm0", "fm4", "m6a", "m8a", "na4", "nb4",
                  "er", "rahmonic", "rms_rel")  # fmt: skip


def indicator_unit(name: str) -> str:
    """The SI unit of a per-channel indicator of :func:`indicator_names` (accelerations in m/s**2,
    as the pipeline converts every input; ``"1"`` for ratios and moments).

    >>> indicator_unit("rms"), indicator_unit("mesh_measured_hz"), indicator_unit("pinion_fm4")
    ('m/s^2', 'Hz', '1')
    """
    if name.endswith("_hz"):
        return "Hz"
    if name.endswith("_db"):
        return "dB"
    if name.endswith(("_verdict", "_harmonics", "_source", "_lines")):  # a verdict index, a count, a band's source code
        return "1"
    if name.endswith("_mm_s"):
        return "mm/s"
    if name.startswith("ser_") or any(name.endswith(k) or f"_{k}_" in name for k in _DIMENSIONLESS):
        return "1"
    return "m/s^2"
