"""Physical parameters of the Quanser 3-DOF helicopter (SI units, radians).

One frozen dataclass holds every number of the rig; the MJCF twin, the analytic
model and the controllers all read it from here.  Two profiles:

* ``paper``: Table 1 of Zhang, Cheng & Zhu: point masses, massless arm, no
  friction, no motor lag, ideal sensors.
* ``lab``: what a real rig adds (Quanser setup files; Brentari et al. 2018):
  viscous damping, a first-order thrust lag, mechanical stops, encoders and a
  derivative filter.

Sign convention (corrected from the paper): the helicopter side is the heavier one,
so the net gravity moment ``T_g = g (m_t L_a - m_w L_w)`` is positive and the
quiescent voltage ``V_op = T_g / (2 K_f L_a)`` is positive.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from pathlib import Path

from controllers.errors import ArtifactError, InvalidInputError, unknown_name

INCH_M = 0.0254


@dataclass(frozen=True)
class HeliParams:
    """Every parameter of the rig.  Lengths in m, masses in kg, angles in rad."""

    # --- Table 1 of the paper -------------------------------------------------
    k_f: float = 0.1188  #: propeller force-thrust constant K_f [N/V]
    l_a: float = 0.660  #: travel axis to helicopter body L_a [m]
    l_w: float = 0.470  #: travel axis to counterweight L_w [m]
    l_h: float = 0.178  #: pitch axis to each motor L_h [m]
    m_f: float = 0.713  #: front propeller assembly [kg]
    m_b: float = 0.713  #: back propeller assembly [kg]
    m_w: float = 1.87  #: counterweight [kg]
    g: float = 9.81  #: gravity [m/s^2]
    # --- amplifier ---------------------------------------------------------------
    v_max: float = 24.0  #: amplifier saturation of the motor voltage [V]
    # --- lab additions (zero / None in the paper profile) -------------------------
    c_travel: float = 0.0  #: viscous damping per unit inertia, travel [1/s]
    c_elevation: float = 0.0  #: viscous damping per unit inertia, elevation [1/s]
    c_pitch: float = 0.0  #: viscous damping per unit inertia, pitch [1/s]
    motor_tau_s: float = 0.0  #: first-order thrust lag time constant [s]; 0 = none
    pitch_limit_rad: float | None = None  #: symmetric pitch stop [rad]; None = free
    elevation_min_rad: float = math.radians(-27.5)  #: table / lower stop [rad]
    elevation_max_rad: float = math.radians(90.0)  #: upper stop [rad]
    encoder_counts: tuple[int, int, int] | None = None  #: counts/rev (elev, pitch, travel)
    deriv_cutoff_hz: float = 20.0  #: derivative filter cut-off [Hz]
    deriv_zeta: float = 0.9  #: derivative filter damping ratio [-]
    sensor_noise_rad: float = 0.0  #: white noise on each measured angle, standard deviation [rad]
    noise_seed: int = 0  #: seed of the sensor noise (a run's noise comes from it alone)
    # --- timing ----------------------------------------------------------------
    physics_dt_s: float = 0.001  #: MuJoCo time step [s]
    sample_rate_hz: float = 500.0  #: sensor sampling rate (paper section 5) [Hz]
    # --- active disturbance system (lead screw carrying a mass) --------------------
    ads_installed: bool = False  #: the ADS is an add-on; uninstalled it adds nothing
    ads_mass_kg: float = 0.25  #: moving mass (no public source: an assumption)
    ads_center_m: float = 0.30  #: centre of the screw's travel from the pivot, +x side [m]
    ads_screw_length_m: float = 0.264  #: lead screw length (paper 5.1.1) [m]
    ads_lead_m_per_rev: float = INCH_M / 3.0  #: screw pitch 1/3 in/rev [m/rev]
    ads_speed_limit_mps: float = 0.08  #: peak carriage speed (Quanser) [m/s]
    # --- geometry of the scene (visual and contact only) ---------------------------
    pod_radius_m: float = 0.06  #: propeller shroud radius (collision sphere) [m]

    # ------------------------------------------------------------------------------
    def __post_init__(self) -> None:
        positive = {"k_f", "l_a", "l_w", "l_h", "m_f", "m_b", "m_w", "g", "v_max",
                    "physics_dt_s", "sample_rate_hz", "deriv_cutoff_hz", "deriv_zeta",
                    "ads_mass_kg", "ads_screw_length_m", "ads_lead_m_per_rev",
                    "ads_speed_limit_mps", "pod_radius_m"}
        nonneg = {"c_travel", "c_elevation", "c_pitch", "motor_tau_s", "sensor_noise_rad"}
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or value is None or isinstance(value, tuple):
                continue
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InvalidInputError(f"HeliParams.{f.name} must be a finite number, got {value!r}")
            if f.name in positive and value <= 0:
                raise InvalidInputError(f"HeliParams.{f.name} must be > 0, got {value!r}")
            if f.name in nonneg and value < 0:
                raise InvalidInputError(f"HeliParams.{f.name} must be >= 0, got {value!r}")
        if self.pitch_limit_rad is not None and not (0 < self.pitch_limit_rad < math.pi):
            raise InvalidInputError(
                f"HeliParams.pitch_limit_rad must be in (0, pi) or None, got {self.pitch_limit_rad!r}")
        if not self.elevation_min_rad < 0 < self.elevation_max_rad:
            raise InvalidInputError("HeliParams needs elevation_min_rad < 0 < elevation_max_rad, got "
                                    f"{self.elevation_min_rad!r}, {self.elevation_max_rad!r}")
        if self.encoder_counts is not None:
            if len(self.encoder_counts) != 3 or any(int(c) <= 0 for c in self.encoder_counts):
                raise InvalidInputError("HeliParams.encoder_counts must be three positive counts/rev "
                                        f"(elevation, pitch, travel), got {self.encoder_counts!r}")
        steps = 1.0 / (self.sample_rate_hz * self.physics_dt_s)
        if abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
            raise InvalidInputError(
                f"the sample period 1/{self.sample_rate_hz} Hz must be a whole multiple of "
                f"physics_dt_s={self.physics_dt_s}")
        half = self.ads_screw_length_m / 2
        if self.ads_center_m - half <= 0 or self.ads_center_m + half >= self.l_a:
            raise InvalidInputError(
                f"HeliParams.ads_center_m={self.ads_center_m} puts the lead screw "
                f"(length {self.ads_screw_length_m} m) outside (0, l_a={self.l_a}) on the helicopter side")
        if self.t_g <= 0:
            raise InvalidInputError(
                "the helicopter side must be the heavier one (T_g = g (m_t L_a - m_w L_w) > 0), "
                f"got T_g = {self.t_g:.4g} N m: increase m_f/m_b or l_a, or decrease m_w or l_w")

    # --- profiles ----------------------------------------------------------------
    @classmethod
    def profile(cls, name: str, **overrides) -> HeliParams:
        """The parameters of profile ``name`` (``paper`` or ``lab``), with overrides."""
        try:
            base = PROFILES[name]
        except (KeyError, TypeError):
            raise unknown_name("profile", name, PROFILES) from None
        return dataclasses.replace(base, **overrides) if overrides else base

    @classmethod
    def resolve(cls, profile: str | HeliParams) -> HeliParams:
        """The parameters a caller means by ``profile``: a profile name, or a HeliParams as it is
        (the one place a profile string becomes parameters)."""
        return profile if isinstance(profile, HeliParams) else cls.profile(profile)

    def replace(self, **changes) -> HeliParams:
        """A copy with some fields changed (validated again)."""
        unknown = set(changes) - {f.name for f in fields(self)}
        if unknown:
            raise unknown_name("HeliParams field", sorted(unknown)[0], [f.name for f in fields(self)])
        return dataclasses.replace(self, **changes)

    def with_gravity_torque(self, t_g_Nm: float, **changes) -> HeliParams:
        """A copy with ``changes`` and the pods' total mass set so that T_g is ``t_g_Nm`` [N m], their
        ratio m_f / m_b kept: the unknown that moves T_g without touching a measured length or the
        weighed counterweight (``changes`` alone may be no rig, e.g. a heavier m_w)."""
        if {"m_f", "m_b"} & set(changes):
            raise InvalidInputError("with_gravity_torque sets m_f and m_b itself: pass other changes")
        v = {n: changes.get(n, getattr(self, n))
             for n in ("g", "m_w", "l_w", "l_a", "ads_installed", "ads_mass_kg", "ads_center_m")}
        ads = v["ads_mass_kg"] if v["ads_installed"] else 0.0
        m_t = (t_g_Nm / v["g"] + v["m_w"] * v["l_w"] - ads * v["ads_center_m"]) / v["l_a"]
        share = self.m_f / self.m_t
        return self.replace(**changes, m_f=m_t * share, m_b=m_t * (1.0 - share))

    def to_dict(self) -> dict:
        """Every field as plain data (JSON-safe, exact: floats keep every bit)."""
        return {f.name: (list(v) if isinstance(v := getattr(self, f.name), tuple) else v)
                for f in fields(self)}

    @classmethod
    def from_dict(cls, data: dict) -> HeliParams:
        """The HeliParams of :meth:`to_dict` (validated; unknown fields are an error)."""
        names = {f.name for f in fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise unknown_name("HeliParams field", sorted(unknown)[0], names)
        values = dict(data)
        if values.get("encoder_counts") is not None:
            values["encoder_counts"] = tuple(int(c) for c in values["encoder_counts"])
        return cls(**values)

    # --- derived quantities (paper eq. 1-8) ----------------------------------------
    @property
    def m_t(self) -> float:
        """Total mass of the two propeller assemblies [kg]."""
        return self.m_f + self.m_b

    @property
    def ads_static_mass_kg(self) -> float:
        """ADS mass that is on the arm (0 when the ADS is not installed) [kg]."""
        return self.ads_mass_kg if self.ads_installed else 0.0

    @property
    def t_g(self) -> float:
        """Net gravity moment about the elevation axis at eps = 0 [N m] (> 0).

        Includes the ADS mass at the centre of its travel when installed.
        """
        return self.g * (self.m_t * self.l_a - self.m_w * self.l_w
                         + self.ads_static_mass_kg * self.ads_center_m)

    @property
    def v_op(self) -> float:
        """Quiescent voltage per motor that holds the arm level [V]."""
        return self.t_g / (2.0 * self.k_f * self.l_a)

    @property
    def j_elevation(self) -> float:
        """Elevation inertia J_eps [kg m^2] (point masses, massless arm)."""
        return (self.m_t * self.l_a ** 2 + self.m_w * self.l_w ** 2
                + self.ads_static_mass_kg * self.ads_center_m ** 2)

    @property
    def j_pitch(self) -> float:
        """Pitch inertia J_p = m_f L_h^2 + m_b L_h^2 [kg m^2]."""
        return self.m_t * self.l_h ** 2

    @property
    def j_travel(self) -> float:
        """Travel inertia J_lambda at eps = p = 0 [kg m^2]."""
        return self.travel_inertia(0.0, 0.0)

    def travel_inertia(self, elevation_rad: float, pitch_rad: float) -> float:
        """Inertia about the vertical travel axis with the arm at (eps, p) [kg m^2].

        Point masses: pods at (L_a, +-L_h cos p, +-L_h sin p) in the arm frame,
        counterweight at -L_w, ADS at its centre; the arm frame is tilted by eps.
        """
        ce, se = math.cos(elevation_rad), math.sin(elevation_rad)
        cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
        pods = self.m_t * ((self.l_a * ce) ** 2 + (self.l_h * sp * se) ** 2 + (self.l_h * cp) ** 2)
        # the cross term 2 L_a ce * (-+ L_h sp se) cancels between the symmetric pods when
        # m_f = m_b; keep it for unequal masses
        pods += 2 * self.l_a * ce * self.l_h * sp * se * (self.m_b - self.m_f)
        arm = (self.m_w * self.l_w ** 2 + self.ads_static_mass_kg * self.ads_center_m ** 2) * ce ** 2
        return pods + arm

    @property
    def sample_steps(self) -> int:
        """Physics steps per sensor sample [-]."""
        return round(1.0 / (self.sample_rate_hz * self.physics_dt_s))

    @property
    def sample_period_s(self) -> float:
        """The sensors' sample period [s] (the loop's tick; controllers run at whole multiples)."""
        return 1.0 / self.sample_rate_hz

    def samples_per_period(self, period_s: float, what: str = "the period") -> int:
        """Sensor samples in ``period_s`` seconds: the one rounding rule of the project.
        InvalidInputError unless the period is a whole multiple (>= 1) of the sample period."""
        try:
            ratio = float(period_s) / self.sample_period_s
        except (TypeError, ValueError):
            ratio = math.nan
        if not math.isfinite(ratio) or abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise InvalidInputError(f"{what} {period_s!r} s must be a whole multiple of the sample period "
                                    f"{self.sample_period_s:g} s")
        return int(round(ratio))

    @property
    def pivot_height_m(self) -> float:
        """Height of the pivot above the table so the pods touch it at the rest angle [m]."""
        return self.l_a * math.sin(-self.elevation_min_rad) + self.pod_radius_m

    @property
    def damping(self) -> dict[str, float]:
        """Joint damping coefficients [N m s/rad] = damping per unit inertia x inertia."""
        return {"travel": self.c_travel * self.j_travel,
                "elevation": self.c_elevation * self.j_elevation,
                "pitch": self.c_pitch * self.j_pitch}


PAPER = HeliParams()
LAB = HeliParams(
    c_travel=0.274, c_elevation=0.053, c_pitch=0.048, motor_tau_s=0.1,
    pitch_limit_rad=math.radians(32.0), elevation_max_rad=math.radians(30.0),
    encoder_counts=(4096, 4096, 8192),
)
PROFILES: dict[str, HeliParams] = {"paper": PAPER, "lab": LAB}


# --- rig files (``--params rig.json``) -----------------------------------------------------
RIG_FORMAT = "heli-twin.rig/1"


def _digest(data: dict) -> str:
    import hashlib
    import json

    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


def save_rig(params: HeliParams, path, report: dict | None = None) -> Path:
    """Write ``params`` as a rig file: the format, every field (exact), their digest and, from
    ``identify``, its report (estimates and intervals; not read back)."""
    import json

    path = Path(path)
    data = params.to_dict()
    doc = {"format": RIG_FORMAT, "params": data, "sha256": _digest(data)}
    if report is not None:
        doc["identification"] = report
    path.write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    return path


def rig_of(profile: str, path=None) -> HeliParams:
    """The rig a command means: the rig file ``path`` over profile ``profile`` (``--params`` over
    ``--profile``), or the profile itself."""
    base = HeliParams.profile(profile)
    return load_rig(path, base) if path else base


def load_rig(path, base: HeliParams | None = None) -> HeliParams:
    """The rig of a file written by :func:`save_rig` (format and digest verified), or of a plain
    JSON object of HeliParams fields over ``base`` (default the ``lab`` profile), for a hand-written
    rig.  One clear error for anything else: a missing or unreadable file, an unknown key, a value
    that is no rig (a negative mass, T_g <= 0)."""
    import json

    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except OSError as exc:
        raise ArtifactError(f"cannot read the rig file {path}: {exc.strerror or exc}") from None
    except ValueError as exc:
        raise ArtifactError(f"the rig file {path} is not JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise ArtifactError(f"the rig file {path} must hold a JSON object of HeliParams fields")
    try:
        if "format" in doc:
            if doc["format"] != RIG_FORMAT:
                raise ArtifactError(f"the rig file {path} has format {doc['format']!r}; this version reads "
                                    f"{RIG_FORMAT!r}")
            data = doc.get("params")
            if not isinstance(data, dict) or doc.get("sha256") != _digest(data):
                raise ArtifactError(f"the rig file {path} does not match its digest (edited by hand?): "
                                    "write a plain JSON object of the fields you change instead")
            return HeliParams.from_dict(data)
        return HeliParams.from_dict({**(base or LAB).to_dict(), **doc})
    except (InvalidInputError, TypeError) as exc:
        raise InvalidInputError(f"{path} is no valid rig: {exc}") from None
