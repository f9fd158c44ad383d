"""The gearbox config's sections: each key declared once, and the types the sections parse into.

Sections parse into the spec types of the packages that use them: ``[geometry]`` into
:class:`twin.geometry.GearDrawing`, ``[material]`` into :class:`twin.material.GearMaterial`,
``[dynamics]`` into :class:`twin.dynamics.DynamicsSpec`, ``[analysis]`` into
:class:`features.settings.AnalysisSettings`, ``[bearings.NAME]`` into
:class:`features.settings.BearingSpec`. What only the composition layer needs (sensors and which
log topic is which, the operating envelope, alarm limits) is typed here. :class:`Gearbox` holds them
all.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from features.settings import ALL_GROUPS, DEFAULT_GROUPS, AnalysisSettings, BearingSpec, FeatureSettings
from ingest.snapshots import SnapshotLayout
from twin.dynamics import DynamicsSpec, EightDof, eight_dof
from twin.filter_settings import FilterSettings
from twin.geometry import GearDrawing
from twin.housing import HOUSING_DEFAULT_DAMPING_RATIO, HOUSING_DEFAULT_GAIN, HOUSING_RANGES, HousingMode
from twin.material import GearMaterial
from twin.scuffing import CONTACT_PATTERNS, MOUNTINGS, LoadFactors, Lubricant
from twin.sensor import AccelerometerChain
from twin.stiffness import IsoStiffness
from twin.thermal import DE_DT_REL, THERMAL_RANGES, YOUNGS_SLOPE_RANGE_PER_K, ThermalPath

from ..alarms.life import LIFE_INPUTS, LifeSettings
from ..alarms.measures import MEASURES
from ..alarms.rules import MAX_DURATION_S, QUALITY_INPUTS, TWIN_INPUTS, AlarmRule
from .validation import ConfigError, ConfigProblem, Key

__all__ = [
    "ALARM_CLASS_KEYS",
    "ALARM_KEYS",
    "ANALYSIS_KEYS",
    "BEARING_KEYS",
    "DYNAMICS_KEYS",
    "GEARBOX_KEYS",
    "GEOMETRY_KEYS",
    "LIFE_KEYS",
    "MATERIAL_KEYS",
    "OPERATING_KEYS",
    "RETENTION_KEYS",
    "SECTIONS",
    "SENSOR_KEYS",
    "SENSOR_KINDS",
    "SNAPSHOT_KEYS",
    "Gearbox",
    "OperatingConfig",
    "Retention",
    "SensorConfig",
]

TWIN = "twin and simulate"  # the commands that need the whole pair: masses, material, load range
SENSOR_KINDS = ("accelerometer", "temperature", "speed", "torque", "tach")
HANDS = ("left", "right", "straight")
SHAFTS = ("pinion", "gear")

GEARBOX_KEYS = (
    Key("id", "string"),
    Key("description", "string", default=""),
    Key("dbc", "string", default=None),
)
GEOMETRY_KEYS = (
    Key("pinion_teeth", "integer", ge=5),
    Key("gear_teeth", "integer", ge=5),
    Key("module_mm", gt=0, le=50, unit="mm", needed_by=TWIN),
    Key("face_width_mm", gt=0, unit="mm", needed_by=TWIN),
    Key("normal_pressure_angle_deg", ge=10, le=30, unit="deg", needed_by=TWIN),
    Key("mean_spiral_angle_deg", ge=0, lt=60, unit="deg", needed_by=TWIN),
    Key("shaft_angle_deg", default=90.0, gt=0, lt=180, unit="deg"),
    Key("pinion_hand", "string", default="left", choices=HANDS),
    Key("gear_hand", "string", default="right", choices=HANDS),
    Key("pitch_cone_pinion_deg", default=None, gt=0, lt=90, unit="deg"),  # None: from the teeth
    Key("pitch_cone_gear_deg", default=None, gt=0, lt=180, unit="deg"),
    Key("contact_ratio", default=None, ge=1.0, le=4.0),
    # flank modifications (the twin's loaded tooth contact, twin.contact): 0 = unmodified flanks
    Key("tip_relief_um", default=0.0, ge=0, le=200, unit="um"),
    Key("relief_fraction", default=0.25, ge=0, le=0.5),  # of the path of contact, from each end
    Key("lead_crowning_um", default=0.0, ge=0, le=200, unit="um"),
    # ISO 10300-1 Annex A: the contact pattern's face width (None: 0.85 b, the standard's usual value
    # when no pattern is known), the pinion's mean addendum modification x_hm1 (the gear's is -x_hm1),
    # and the wheel's single pitch deviation f_pt for the standard's dynamic factor K_v (Method B)
    Key("effective_face_width_mm", default=None, gt=0, unit="mm"),
    Key("addendum_modification", default=0.0, ge=-0.8, le=0.8),
    Key("single_pitch_deviation_um", default=10.0, ge=0, le=200, unit="um"),
)
MATERIAL_KEYS = (
    Key("name", "string", default="steel"),
    Key("density_kg_m3", ge=1000, le=25000, unit="kg/m^3", needed_by=TWIN),
    Key("youngs_modulus_pa", ge=1e9, le=1e12, unit="Pa", needed_by=TWIN),
    Key("poisson_ratio", gt=0, lt=0.5, needed_by=TWIN),
    Key("thermal_expansion_per_k", gt=0, lt=1e-4, unit="1/K", needed_by=TWIN),
    Key("thermal_conductivity_w_m_k", gt=0, unit="W/(m*K)", needed_by=TWIN),
    Key("specific_heat_j_kg_k", gt=0, unit="J/(kg*K)", needed_by=TWIN),
)
# kind-dependent keys: rate_hz is required for accelerometers and tachs, shaft applies to speed,
# torque and tach sensors, pulses_per_rev and threshold to tachs only (the loader applies this)
SENSOR_KEYS = (
    Key("kind", "string", choices=SENSOR_KINDS),
    Key("topic", "string"),
    Key("unit", "string"),
    Key("rate_hz", default=None, gt=0, le=1e6, unit="Hz"),
    Key("shaft", "string", default=None, choices=SHAFTS),
    Key("location", "string", default=""),
    Key("sensitivity_mv_per_g", default=None, gt=0, unit="mV/g"),
    Key("pulses_per_rev", "integer", default=1, ge=1, le=100000),
    Key("threshold", default=None),
    Key("can_signal", "string", default=None),
    Key("full_scale", default=None, gt=0),
    # an accelerometer's measurement chain (twin.sensor; the rig simulator and the twin's thermal study)
    Key("coupling", "string", default="ac", choices=("ac", "dc")),
    Key("bias_m_s2", default=0.0, ge=-1e3, le=1e3, unit="m/s^2"),  # dc: static acceleration + zero-g offset
    Key("bias_drift_m_s2_per_k", default=0.0, ge=-1.0, le=1.0, unit="m/s^2/K"),
    Key("sensitivity_drift_per_k", default=0.0, ge=-0.01, le=0.01, unit="1/K"),
    # the housing's mode between the bearings and the sensor (twin.housing, its ranges and defaults),
    # its frequency at 20 degC; none: a rigid housing
    Key("housing_mode_hz", default=None, ge=HOUSING_RANGES["frequency_hz"][0], le=HOUSING_RANGES["frequency_hz"][1], unit="Hz"),
    Key(
        "housing_damping_ratio",
        default=HOUSING_DEFAULT_DAMPING_RATIO,
        ge=HOUSING_RANGES["damping_ratio"][0],
        le=HOUSING_RANGES["damping_ratio"][1],
    ),
    Key("housing_mode_gain", default=HOUSING_DEFAULT_GAIN, ge=HOUSING_RANGES["gain"][0], le=HOUSING_RANGES["gain"][1]),
)
ACCELEROMETER_ONLY = (
    "coupling", "bias_m_s2", "bias_drift_m_s2_per_k", "sensitivity_drift_per_k",
    "housing_mode_hz", "housing_damping_ratio", "housing_mode_gain",
)  # fmt: skip
OPERATING_KEYS = (
    Key("rated_speed_rpm", gt=0, unit="rpm", needed_by=TWIN),
    Key("rated_torque_nm", gt=0, unit="N*m", needed_by=TWIN),
    Key("speed_range_rpm", "numbers", length=2, ge=0, increasing=True, needed_by=TWIN),
    Key("torque_range_nm", "numbers", length=2, increasing=True, needed_by=TWIN),
    Key("oil_temp_range_c", "numbers", length=2, ge=-60, increasing=True, needed_by=TWIN),
    Key("test_speeds_rpm", "numbers", default=(), ge=0),
    Key("test_torques_nm", "numbers", default=()),
    Key("test_oil_temps_c", "numbers", default=()),
    # the shaft the rated, range and test torques are on (every twin command takes the gear's torque)
    Key("torque_shaft", "string", default="pinion", choices=SHAFTS),
)
ANALYSIS_KEYS = (
    Key("window_s", default=1.0, gt=0, le=60, unit="s"),
    Key("overlap", default=0.5, ge=0, lt=1),
    Key("n_harmonics", "integer", default=5, ge=1, le=20),
    Key("features", "string", default=DEFAULT_GROUPS, choices=ALL_GROUPS),  # a list of these (the loader)
    Key("bands_hz", "bands", default=((800.0, 1200.0),)),
    Key("sideband_orders", "integer", default=3, ge=1, le=10),
    Key("resonance_band_hz", "numbers", default=None, length=2, ge=0, increasing=True),
    Key("severity_band_hz", "numbers", default=(10.0, 1000.0), length=2, ge=0, increasing=True),
    Key("iso_machine_group", "integer", default=2, ge=1, le=2),
    Key("iso_support", "string", default="rigid", choices=("rigid", "flexible")),
    Key("kurtogram_levels", "integer", default=7, ge=1, le=10),
    # the bearings' envelope band instead of the kurtogram's (e.g. about a known resonance)
    Key("envelope_band_hz", "numbers", default=None, length=2, ge=0, increasing=True, unit="Hz"),
    Key("baseline_records", "integer", default=10, ge=1),
    # the bearings' verdicts from the envelope spectra of the last N windows at one speed, averaged
    Key("envelope_average", "integer", default=1, ge=1, le=10000),
    Key("speed_source", "string", default="channel", choices=("channel", "vibration", "tach")),
    Key("tacholess_range_rpm", "numbers", default=None, length=2, ge=0, increasing=True),
)
# the calibration parameters of the twin's thermal path (twin.thermal.THERMAL_RANGES), then what is
# not calibrated: the modulus slope (a material constant) and the oil's datasheet viscosities
SLOPE_LO, SLOPE_HI = YOUNGS_SLOPE_RANGE_PER_K
THERMAL_KEYS = (
    *(
        Key(name, default=getattr(ThermalPath(), name), ge=lo, le=hi, unit=unit)
        for (name, (lo, hi, _)), unit in zip(THERMAL_RANGES.items(), ("", "", "degC"), strict=True)
    ),
    Key("youngs_modulus_slope_per_k", default=DE_DT_REL, ge=SLOPE_LO, le=SLOPE_HI, unit="1/K"),
    Key("oil_viscosity_40c_mm2_s", default=ThermalPath().oil_viscosity_40c_mm2_s, gt=0, unit="mm^2/s"),
    Key("oil_viscosity_100c_mm2_s", default=ThermalPath().oil_viscosity_100c_mm2_s, gt=0, unit="mm^2/s"),
)
# the gear oil for the scuffing rating (twin.scuffing.Lubricant); optional: without it no rating
OIL_KEYS = (
    Key("fzg_load_stage", "integer", ge=1, le=14),
    Key("lubricant_factor", default=1.0, gt=0, le=2),  # X_L: 1.0 mineral (ISO/TR 13989-1)
    Key("structure_factor", default=1.0, gt=0, le=2),  # X_W of the gear material
    Key("spray", "boolean", default=True),
    Key("temperature_sensor", "string", default=None),  # default: the temperature sensor named "oil..."
)
# the Kalman twin's measurement model (twin.kalman.FilterSettings), as `twin calibrate` writes it:
# each indicator's log offset from the response surface and its noise (the calibration's residuals)
TWIN_KEYS = (
    Key("noise_rel", default=FilterSettings().noise_rel, gt=0, le=1),  # every indicator's, without indicator_noise
    Key("indicator_noise", "numbers", default=(), gt=0, le=1),  # rms, mesh_h1_amp .. mesh_h4_amp
    Key("indicator_offsets", "numbers", default=(), ge=-5, le=5),  # log, the same order
)
# the load factors of the scuffing rating's unit load (twin.scuffing.LoadFactors); every key has its
# default, the standard's when nothing is known
RATING_KEYS = (
    Key("application_factor", default=LoadFactors().application, ge=1, le=3),  # K_A (ISO 10300-1 Annex B)
    Key("mounting", "string", default=LoadFactors().mounting, choices=MOUNTINGS),  # members straddle-mounted
    Key("contact_pattern", "string", default=LoadFactors().contact_pattern, choices=CONTACT_PATTERNS),
)
# a snapshot series (ingest.snapshots.SnapshotLayout): many short files at intervals as one recording
SNAPSHOT_KEYS = (
    Key("files", "string", default="*.csv"),  # a glob in the folder
    Key("time", "string", default="index", choices=("index", "clock", "manifest")),
    Key("interval_s", default=None, gt=0, le=MAX_DURATION_S, unit="s"),  # time = "index"
    Key("first_index", "integer", default=1, ge=0),
    Key("columns", "strings", default=()),  # names in order; clock parts and "" are not channels
    Key("manifest", "string", default=None),  # time = "manifest": a CSV of file and time
    Key("start_utc", "string", default=None),  # ISO 8601 time of the first snapshot (or the clock's date)
    Key("rate_hz", default=None, gt=0, le=1e6, unit="Hz"),
    Key("window", "string", default="snapshot", choices=("snapshot", "config")),
)
# the remaining useful life (monitor.core.life.LifeSettings): the health indicator, its failure
# threshold and how its trend after the onset is projected
LIFE_KEYS = (
    Key("indicator", "string"),  # of `channel` (choices: the indicators the config computes)
    Key("channel", "string", default=None),  # an accelerometer; default: the first
    Key("threshold", default=None, gt=0),  # in the indicator's unit (SI: m/s^2 for RMS and peak) ...
    # ... or an ISO 20816-3 zone's lower boundary (velocity_rms_mm_s; the [analysis] machine group and support)
    Key("threshold_zone", "string", default=None, choices=("B", "C", "D")),
    Key("model", "string", default="exponential", choices=("exponential", "linear")),
    Key("baseline_windows", "integer", default=30, ge=2),
    Key("onset_k", default=4.0, gt=0),
    Key("onset_windows", "integer", default=3, ge=1, le=1000),
    Key("smooth_windows", "integer", default=5, ge=1, le=1000),
    Key("interval", default=0.9, gt=0, lt=1),
    Key("min_points", "integer", default=5, ge=2),
    Key("forget", default=0.95, gt=0, le=1),
    Key("offset", default=None),  # the models' phi: default the healthy baseline's median; 0: S = theta exp(beta t)
    Key("prior_life_h", "numbers", default=(), ge=0, unit="h"),
)
# how long the alarm store keeps a gearbox's rows (Retention); in data time, so a replay or a
# backfill prunes as a live stream would
RETENTION_KEYS = (
    Key("frames_s", default=None, gt=0, le=MAX_DURATION_S, unit="s"),  # the feature frames (default: all)
    Key("events_s", default=None, gt=0, le=MAX_DURATION_S, unit="s"),  # the alarm events, the audit trail (default: all)
)
BEARING_KEYS = (
    Key("shaft", "string", choices=SHAFTS),
    Key("rolling_elements", "integer", ge=3),
    Key("ball_diameter_mm", gt=0, unit="mm"),
    Key("pitch_diameter_mm", gt=0, unit="mm"),
    Key("contact_angle_deg", default=0.0, ge=0, lt=90, unit="deg"),
)
DYNAMICS_KEYS = (
    Key("pinion_mass_kg", gt=0, unit="kg", needed_by=TWIN),
    Key("gear_mass_kg", gt=0, unit="kg", needed_by=TWIN),
    Key("pinion_inertia_kg_m2", gt=0, unit="kg*m^2", needed_by=TWIN),
    Key("gear_inertia_kg_m2", gt=0, unit="kg*m^2", needed_by=TWIN),
    Key("bearing_stiffness_n_m", gt=0, unit="N/m", needed_by=TWIN),
    Key("bearing_damping_ratio", ge=0, lt=1, needed_by=TWIN),
    Key("mesh_damping_ratio", ge=0, lt=1, needed_by=TWIN),
    # which flank carries the load: with the hands, they set the line of action's sign
    Key("pinion_rotation", "string", default="cw", choices=("cw", "ccw")),  # seen from the pinion's back
    Key("loaded_flank", "string", default="drive", choices=("drive", "coast")),
)
ALARM_KEYS = (
    # the input: exactly one of indicator (of `channel`), signal, quality, twin
    Key("indicator", "string", default=None),  # choices: the indicators the config computes (the loader)
    Key("channel", "string", default=None),  # an accelerometer (indicator), any sensor (quality "silent")
    Key("signal", "string", default=None),  # a slow sensor: its value (speed in rpm)
    Key("quality", "string", default=None, choices=QUALITY_INPUTS),
    Key("twin", "string", default=None, choices=TWIN_INPUTS),
    Key("life", "string", default=None, choices=LIFE_INPUTS),  # the [life] section's outputs (RUL in hours)
    Key("alert_high", default=None),
    Key("danger_high", default=None),
    Key("alert_low", default=None),
    Key("danger_low", default=None),
    Key("deadband", default=0.0, ge=0),
    Key("on_delay_s", default=0.0, ge=0, le=MAX_DURATION_S, unit="s"),
    Key("off_delay_s", default=0.0, ge=0, le=MAX_DURATION_S, unit="s"),
    Key("vote", "numbers", default=(1, 1), length=2, ge=1),
    Key("measure", "string", default="value", choices=tuple(MEASURES)),  # the rule kinds (alarms.measures)
    Key("rate_window_s", default=60.0, gt=0, le=MAX_DURATION_S, unit="s"),
    Key("smooth_windows", "integer", default=5, ge=1, le=1000),  # measure = "median" or "ewma"
    Key("sustained_windows", "integer", default=None, ge=1, le=100),  # vote [N, N]: N windows in a row
    Key("baseline_windows", "integer", default=0, ge=0),
    Key("baseline_s", default=None, gt=0, le=MAX_DURATION_S, unit="s"),  # learn over a time span instead
    Key("baseline_share", default=None, gt=0, lt=1),  # learn over a share of the life (analyze only)
    Key("alert_k", default=None, gt=0),
    Key("danger_k", default=None, gt=0),
    Key("baseline_side", "string", default="high", choices=("high", "low", "both")),
    Key("startup_s", default=0.0, ge=0, le=MAX_DURATION_S, unit="s"),
    Key("running_above_rpm", default=10.0, ge=0, unit="rpm"),
    Key("steady_pct", default=None, gt=0, unit="%"),
    Key("latch", "boolean", default=False),
    Key("class_temperature", "string", default=None),  # the temperature sensor of the classes' bands
    Key("description", "string", default=""),
)
ALARM_CLASS_KEYS = (
    Key("name", "string"),
    Key("speed_rpm", "numbers", default=None, length=2, ge=0, increasing=True),
    Key("torque_nm", "numbers", default=None, length=2, increasing=True),
    Key("temperature_c", "numbers", default=None, length=2, increasing=True),
    Key("alert_high", default=None),
    Key("danger_high", default=None),
    Key("alert_low", default=None),
    Key("danger_low", default=None),
)
# top-level tables: name -> required by every command (analysis needs the gearbox id and its
# sensors; a rig without a gear mesh has no [geometry]; the twin's sections are asked for by the
# twin's commands and simulate)
SECTIONS = {
    "gearbox": True,
    "geometry": False,
    "material": False,
    "sensors": True,
    "operating": False,
    "analysis": False,
    "dynamics": False,
    "alarms": False,
    "bearings": False,
    "thermal": False,
    "oil": False,
    "rating": False,
    "twin": False,
    "snapshots": False,
    "life": False,
    "retention": False,
}
TWIN_SECTIONS = ("geometry", "material", "operating", "dynamics")


@dataclass(frozen=True, slots=True)
class Retention:
    """How long the alarm store keeps a gearbox's feature frames and alarm events, in data time
    before the newest frame (None: for ever). ``serve`` and ``analyze --db`` prune as they write;
    the engine's and the alarms' states are never pruned."""

    frames_s: float | None = None
    events_s: float | None = None

    def cutoffs_ns(self, newest_ns: int) -> tuple[int | None, int | None]:
        """The times before which frames and events go, for a store whose newest frame ends at
        `newest_ns`.

        >>> Retention(frames_s=3600).cutoffs_ns(7_200_000_000_000)
        (3600000000000, None)
        """
        return tuple(None if s is None else newest_ns - round(s * 1e9) for s in (self.frames_s, self.events_s))  # type: ignore[return-value]

    @property
    def prunes(self) -> bool:
        return self.frames_s is not None or self.events_s is not None


@dataclass(frozen=True, slots=True)
class SensorConfig:
    """One sensor: which log topic or CAN signal it is, what it measures, in which unit."""

    name: str
    kind: str
    topic: str
    unit: str
    rate_hz: float | None = None
    shaft: str | None = None
    location: str = ""
    sensitivity_mv_per_g: float | None = None
    pulses_per_rev: int = 1  # a tach's pulses per revolution of its shaft
    threshold: float | None = None  # a tach's pulse threshold, in its unit
    can_signal: str | None = None  # in a CAN log: "Message.Signal", or "Message" for a sample run
    full_scale: float | None = None  # an accelerometer's range (its unit): readings there are clipped
    coupling: str = "ac"  # an accelerometer's measurement chain (twin.sensor.AccelerometerChain)
    bias_m_s2: float = 0.0
    bias_drift_m_s2_per_k: float = 0.0
    sensitivity_drift_per_k: float = 0.0
    housing_mode_hz: float | None = None  # the housing's mode (twin.housing.HousingMode), at 20 degC
    housing_damping_ratio: float = HOUSING_DEFAULT_DAMPING_RATIO
    housing_mode_gain: float = HOUSING_DEFAULT_GAIN

    def chain(self) -> AccelerometerChain:
        """This accelerometer's measurement chain, its housing mode included."""
        housing = None
        if self.housing_mode_hz is not None:
            housing = HousingMode(self.housing_mode_hz, self.housing_damping_ratio, self.housing_mode_gain)
        return AccelerometerChain(self.coupling, self.bias_m_s2, self.bias_drift_m_s2_per_k, self.sensitivity_drift_per_k,
                                  housing=housing)  # fmt: skip


@dataclass(frozen=True, slots=True)
class OperatingConfig:
    """Operating envelope and the rig's test points."""

    rated_speed_rpm: float
    rated_torque_nm: float
    speed_range_rpm: tuple[float, float]
    torque_range_nm: tuple[float, float]
    oil_temp_range_c: tuple[float, float]
    test_speeds_rpm: tuple[float, ...] = ()
    test_torques_nm: tuple[float, ...] = ()
    test_oil_temps_c: tuple[float, ...] = ()
    torque_shaft: str = "pinion"

    def gear_torque_nm(self, torque_nm: float, ratio: float) -> float:
        """A torque of this section (on ``torque_shaft``) as the gear's, for a pair of ratio z2/z1."""
        return torque_nm * ratio if self.torque_shaft == "pinion" else torque_nm

    def pinion_torque_nm(self, torque_nm: float, ratio: float) -> float:
        """A torque of this section (on ``torque_shaft``) as the pinion's, for a pair of ratio z2/z1."""
        return torque_nm * (1.0 / ratio) if self.torque_shaft == "gear" else torque_nm


@dataclass(frozen=True, slots=True)
class Gearbox:
    """A whole gearbox config, validated: each section as its package's own type."""

    path: str
    id: str
    description: str
    geometry: GearDrawing | None  # None: a rig without a gear mesh (bearings only)
    material: GearMaterial | None  # the twin's sections: None where the file leaves them out
    sensors: dict[str, SensorConfig]
    operating: OperatingConfig | None
    analysis: AnalysisSettings
    dynamics: DynamicsSpec | None
    alarms: dict[str, AlarmRule] = field(default_factory=dict)
    bearings: dict[str, BearingSpec] = field(default_factory=dict)
    dbc: str | None = None  # the CAN database of the rig's CAN logs (resolved path)
    thermal: ThermalPath = field(default_factory=ThermalPath)  # [thermal]: the twin's thermal path
    oil: Lubricant | None = None  # [oil]: the scuffing rating's lubricant (None: no rating)
    oil_temperature_sensor: str | None = None  # the temperature sensor the rating takes as theta_oil
    rating: LoadFactors = field(default_factory=LoadFactors)  # [rating]: the scuffing rating's load factors
    filter: FilterSettings = field(default_factory=FilterSettings)  # [twin]: the Kalman twin's measurement model
    twin_missing: tuple[ConfigProblem, ...] = ()  # what the twin's commands would miss
    snapshots: SnapshotLayout | None = None  # [snapshots]: a folder of the rig's logs is a snapshot series
    life: LifeSettings | None = None  # [life]: the remaining useful life of a health indicator
    retention: Retention = field(default_factory=lambda: Retention())  # [retention]: what the store keeps

    def twin_geometry(self) -> GearDrawing:
        """The pair's whole drawing (what paper c's model and the ISO stiffness need).

        Raises
        ------
        ConfigError
            Naming the missing ``[geometry]`` keys.
        """
        missing = [p for p in self.twin_missing if p.key.startswith("[geometry]")]
        if self.geometry is None or missing:
            raise ConfigError(missing)
        return self.geometry

    def twin_parts(self) -> tuple[GearDrawing, GearMaterial, OperatingConfig, DynamicsSpec]:
        """The sections the twin and the rig simulator need.

        Raises
        ------
        ConfigError
            Naming every missing section and key (file, ``[section] key``, what is expected).
        """
        g, m, op, d = self.geometry, self.material, self.operating, self.dynamics
        if self.twin_missing or g is None or m is None or op is None or d is None:
            raise ConfigError(list(self.twin_missing))
        return g, m, op, d

    def sensors_of(self, kind: str) -> list[SensorConfig]:
        """Sensors of one kind, in file order."""
        return [s for s in self.sensors.values() if s.kind == kind]

    @property
    def speed_sensor(self) -> SensorConfig | None:
        found = self.sensors_of("speed")
        return found[0] if found else None

    @property
    def tach_sensor(self) -> SensorConfig | None:
        found = self.sensors_of("tach")
        return found[0] if found else None

    @property
    def measured_shaft(self) -> str:
        """The shaft whose speed the analysis uses: the tach's with ``speed_source = "tach"``, else
        the speed sensor's; the pinion without one."""
        kind = "tach" if self.analysis.speed_source == "tach" else "speed"
        speed = next((s for s in self.sensors.values() if s.kind == kind), None)
        return speed.shaft if speed is not None and speed.shaft else "pinion"

    @property
    def feature_settings(self) -> FeatureSettings:
        """What each analysis window computes for this gearbox."""
        shaft = self.measured_shaft
        mate = "gear" if shaft == "pinion" else "pinion"
        return self.analysis.window_settings(
            measured_teeth=self.teeth_on(shaft),
            mate_teeth=self.teeth_on(mate),
            measured_shaft=shaft,
            bearings=tuple(self.bearings.values()),
        )

    def teeth_on(self, shaft: str) -> int | None:
        """Tooth count of the gear on `shaft` (``"pinion"`` or ``"gear"``); None without a mesh."""
        return self.geometry.teeth_on(shaft) if self.geometry is not None else None

    def eight_dof(self, *, torque_nm: float | None = None) -> tuple[EightDof, IsoStiffness]:
        """The twin's linear 8-DOF model of this gearbox at the ISO 10300 mesh stiffness under
        `torque_nm` on the pinion (default: the rated torque), with that stiffness.

        Raises
        ------
        ConfigError
            When the config lacks what the twin needs (every missing key named).
        """
        geometry, _, operating, dynamics = self.twin_parts()
        torque = operating.rated_torque_nm if torque_nm is None else torque_nm
        return eight_dof(geometry, dynamics, torque_nm=torque)
