"""Valve-controlled hydraulic motor and winch (paper section III).

The drive is ``n_motors`` identical valve-controlled hydraulic motors in parallel
on one winch drum (through a gearbox), hauling a load of ``load_mass`` on a rope
reeved with ``n_falls`` falls. Each motor obeys the paper's three equations:

- eq. (1), linearised valve flow:   Q_L = K_q x_v - K_c p_L
- eq. (2), continuity:              Q_L = D_M dtheta/dt + C_tM p_L + V_t/(4 beta_e) dp_L/dt
- eq. (3), torque balance:          D_M p_L = J d2theta/dt2 + B_M dtheta/dt + G theta + T_L

with G = 0 (no elastic load), and a first-order servo valve
``T_v dx_v/dt = u - x_v`` in front (the spool position x_v is normalised: |x_v| <= 1).

Eq. (1) is the linearisation of the real valve, the critically centred 4-way
orifice valve of :mod:`heavecomp.valve` (Q_L = C_d w x_v sqrt((p_s - sgn(x_v)
p_L) / rho)), at the load-holding point; :class:`HydraulicWinch` sizes that valve
and derives K_q and K_c from it. The orifice valve is the true plant of every
run (:mod:`heavecomp.plant`); the linear model of this module is the
controllers' internal model (Smith predictor, tuning, margins) and the
``linear`` plant that reproduces the paper's own model.

Sign convention: theta > 0 pays rope out, so the hook moves *down* relative to the
crane tip by ``y = r_eff * theta`` (the compensation displacement of the paper's
section V). Gravity pulls rope out, so the load torque on each motor is
``T_L = -m r_eff (g + a_P) / n_motors`` (a_P: vertical acceleration of the crane tip
P, which adds to the rope tension) and the holding pressure is negative.

The linear model is linear in its two inputs ``(u, g + a_P)``; :func:`state_space`
gives ``dx/dt = A x + B [u, g + a_P]`` with x = (x_v [-], p_L [Pa], theta [rad],
omega [rad/s]); :func:`rhs` is the same right-hand side as a pure function.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from heavecomp._validation import HeavecompInputError, require_positive, require_range

__all__ = [
    "WinchSpec",
    "HydraulicWinch",
    "DriveArithmetic",
    "LIMIT_MARGIN",
    "hydraulic_natural_frequency",
    "hydraulic_damping_ratio",
    "motor_transfer_function",
    "state_space",
    "rhs",
    "discretize",
    "GRAVITY",
]

GRAVITY = 9.81  # [m/s^2]
_RPM = 2.0 * math.pi / 60.0  # [rad/s per rpm]
#: How far a run's peak pressure may rise above the relief setting, and its peak speed
#: above the drive's top speed, before the run is said to exceed them [-]: a relief valve's
#: pressure override at its rated flow is a few per cent of its setting, and the speed
#: guard lets the hook overshoot the top speed by about as much.
LIMIT_MARGIN = 0.05


@dataclass(frozen=True)
class WinchSpec:
    """The paper's specification of the AHC winch (section III, list (1)-(5)).

    Parameters
    ----------
    stroke : float
        Maximum vertical compensation displacement, either way [m] (paper: 3 m).
    rated_load : float
        Rated working load [kg] (paper: 200 t).
    max_speed : float
        Maximum compensation speed [m/s] (paper: 62.5 m/min).
    motor_displacement : float
        Displacement of one hydraulic motor [m^3/rad] (paper: 355 ml/rev).
    max_motor_speed : float
        Maximum motor shaft speed [rad/s] (paper: 2000 rpm).
    accuracy : float
        Required compensation accuracy, a fraction (paper: 0.90).
    """

    stroke: float = 3.0
    rated_load: float = 200.0e3
    max_speed: float = 62.5 / 60.0
    motor_displacement: float = 355.0e-6 / (2.0 * math.pi)
    max_motor_speed: float = 2000.0 * _RPM
    accuracy: float = 0.90

    def __post_init__(self) -> None:
        require_positive("stroke [m]", self.stroke)
        require_positive("rated_load [kg]", self.rated_load)
        require_positive("max_speed [m/s]", self.max_speed)
        require_positive("motor_displacement [m^3/rad]", self.motor_displacement)
        require_positive("max_motor_speed [rad/s]", self.max_motor_speed)
        require_range("accuracy", self.accuracy, 0.0, 1.0, lo_open=True)


@dataclass(frozen=True)
class HydraulicWinch:
    """Parameters of the valve-controlled motors, servo valve, gearbox, drum and reeving.

    All values in SI units. The default set is the project's design for the
    paper's specification (:class:`WinchSpec`); :meth:`arithmetic` shows how the
    numbers follow from it.

    The true valve is the critically centred 4-way orifice valve of
    :mod:`heavecomp.valve` (turbulent flow through the metering edges, Merritt
    eq. 2-33). Its linearisation at the load-holding point, in deviation
    variables, is the paper's eq. (1): the controllers' internal model and the
    ``linear`` plant (see :attr:`flow_gain` and :attr:`valve_pressure_coefficient`).

    Parameters
    ----------
    spec : WinchSpec
        The specification (limits) the drive is designed for.
    n_motors : int
        Number of identical motors on the drum [-]: 8, so that holding the rated load
        takes at most 2/3 of the supply pressure (the valve's maximum-power point).
    drum_radius : float
        Effective drum radius at the rope centre line [m].
    n_falls : int
        Number of rope falls between crane tip and hook [-].
    load_mass : float
        Mass of the load hanging on the hook [kg].
    supply_pressure : float
        System (supply) pressure p_s [Pa].
    relief_pressure : float
        Cracking pressure of the cross-port relief valves [Pa]; above it they pass
        :attr:`relief_coefficient` (|p_L| - p_relief).
    bulk_modulus : float
        Effective bulk modulus beta_e of oil, hoses and motor [Pa].
    chamber_volume : float
        Total volume V_t of both motor chambers and lines, per motor [m^3].
    motor_inertia : float
        Inertia of one motor shaft [kg m^2].
    drum_inertia : float
        Inertia of drum, rope on it and gearbox output, at the drum [kg m^2].
    viscous_damping : float
        Viscous damping B_M per motor, at the motor shaft [N m s/rad].
    motor_leakage : float
        Cross-port leakage coefficient C_tM of one motor (laminar) [m^3/(s Pa)].
    valve_leakage : float
        Laminar leakage across the valve's lands at null, per motor [m^3/(s Pa)].
    valve_time_constant : float
        Time constant T_v of the servo valve spool [s].
    oil_density : float
        Density of the oil rho [kg/m^3].
    operating_speed : float
        Hook speed at which the valve's flow-pressure coefficient K_c is taken
        for the linear model [m/s] (see :attr:`valve_pressure_coefficient`).
    flow_gain_scale : float
        Factor on the valve's size (and so on its flow gain K_q) [-]: 1 for the
        design; other values model a valve whose gain is off (tolerance, wear) or a
        controller model that gets it wrong.
    flow_pressure_coefficient : float or None
        K_ce = K_c + valve leakage + C_tM of the linear model [m^3/(s Pa)]; None
        (default) derives it from the orifice valve (:attr:`kce`).
    """

    spec: WinchSpec = field(default_factory=WinchSpec)
    n_motors: int = 8
    drum_radius: float = 0.6
    n_falls: int = 4
    load_mass: float = 200.0e3
    supply_pressure: float = 350.0e5
    relief_pressure: float = 380.0e5
    bulk_modulus: float = 1.0e9
    chamber_volume: float = 4.0e-3
    motor_inertia: float = 0.06
    drum_inertia: float = 2700.0
    viscous_damping: float = 0.4
    motor_leakage: float = 1.0e-11
    valve_leakage: float = 1.0e-12
    valve_time_constant: float = 0.016
    oil_density: float = 870.0
    operating_speed: float = 0.1
    flow_gain_scale: float = 1.0
    flow_pressure_coefficient: float | None = None

    def __post_init__(self) -> None:
        for name in ("n_motors", "n_falls"):
            value = getattr(self, name)
            if not isinstance(value, int | np.integer) or value < 1:
                raise HeavecompInputError(f"{name} must be a whole number >= 1, got {value!r}")
        require_positive("drum_radius [m]", self.drum_radius)
        require_range("load_mass [kg]", self.load_mass, 0.0, 10.0 * self.spec.rated_load)
        require_positive("supply_pressure [Pa]", self.supply_pressure)
        require_range("relief_pressure [Pa]", self.relief_pressure, self.supply_pressure,
                      3.0 * self.supply_pressure)
        require_positive("bulk_modulus [Pa]", self.bulk_modulus)
        require_positive("chamber_volume [m^3]", self.chamber_volume)
        require_positive("motor_inertia [kg m^2]", self.motor_inertia)
        require_range("drum_inertia [kg m^2]", self.drum_inertia, 0.0, 1e9)
        require_range("viscous_damping [N m s/rad]", self.viscous_damping, 0.0, 1e9)
        require_range("motor_leakage [m^3/(s Pa)]", self.motor_leakage, 0.0, 1e-8)
        require_range("valve_leakage [m^3/(s Pa)]", self.valve_leakage, 0.0, 1e-8)
        require_positive("valve_time_constant [s]", self.valve_time_constant)
        require_range("oil_density [kg/m^3]", self.oil_density, 500.0, 1500.0)
        require_range("operating_speed [m/s]", self.operating_speed, 0.0, self.spec.max_speed,
                      lo_open=True)
        require_range("flow_gain_scale", self.flow_gain_scale, 0.1, 10.0)
        if self.flow_pressure_coefficient is not None:
            require_positive("flow_pressure_coefficient [m^3/(s Pa)]",
                             self.flow_pressure_coefficient)
        if self.hoisting_pressure >= self.supply_pressure:
            raise HeavecompInputError(
                f"load_mass {self.load_mass:g} kg needs {self.hoisting_pressure / 1e5:.0f} bar"
                f" to hoist at top speed, not below the supply pressure"
                f" {self.supply_pressure / 1e5:.0f} bar; add motors or lower the load"
            )

    def exceeded(self, max_pressure: float, max_speed: float) -> tuple[str, ...]:
        """What a run's peaks exceed of this drive's limits, one line each (empty: none).

        Parameters
        ----------
        max_pressure : float
            Largest |load pressure| of the run [Pa].
        max_speed : float
            Largest |hook speed| of the run [m/s].

        Notes
        -----
        A relief valve passes :attr:`relief_coefficient` (|p_L| - p_relief), so the
        pressure rises above its cracking pressure while it passes flow, as a real
        valve's pressure override does; beyond :data:`LIMIT_MARGIN` above it (and above
        the top speed) the run left the range the drive is built for, and a figure
        there is not a real drive's.
        """
        out = []
        bar = 1e5
        over = max_pressure / self.relief_pressure - 1.0
        if over > LIMIT_MARGIN:
            out.append(f"max_pressure_bar {max_pressure / bar:.0f} bar exceeds the relief"
                       f" valves' setting, {self.relief_pressure / bar:.0f} bar"
                       f" (winch.relief_pressure), by {100 * over:.0f} %:"
                       " the drive cannot hold that pressure; the run's figures are not a"
                       " real drive's")
        top = self.spec.max_speed
        if max_speed > (1.0 + LIMIT_MARGIN) * top:
            out.append(f"max_speed_m_per_min {60 * max_speed:.1f} m/min exceeds the drive's"
                       f" top speed, {60 * top:.1f} m/min (winch.max_speed), by"
                       f" {100 * (max_speed / top - 1):.0f} %: the motors cannot turn that"
                       " fast; the run's figures are not a real drive's")
        return tuple(out)

    # --- derived quantities ------------------------------------------------
    @property
    def motor_displacement(self) -> float:
        """D_M of one motor [m^3/rad]."""
        return self.spec.motor_displacement

    @property
    def effective_radius(self) -> float:
        """Hook travel per radian of motor shaft, r_eff = v_max / omega_max [m/rad].

        The gear ratio is chosen so that the motors' top speed gives the
        specified top hook speed.
        """
        return self.spec.max_speed / self.spec.max_motor_speed

    @property
    def gear_ratio(self) -> float:
        """Gearbox ratio motor:drum, i = r_drum / (n_falls r_eff) [-]."""
        return self.drum_radius / (self.n_falls * self.effective_radius)

    @property
    def inertia(self) -> float:
        """J: inertia of motor, drum and load per motor, at the motor shaft [kg m^2]."""
        reflected_drum = self.drum_inertia / self.gear_ratio**2
        reflected_load = self.load_mass * self.effective_radius**2
        return self.motor_inertia + (reflected_drum + reflected_load) / self.n_motors

    @property
    def holding_pressure(self) -> float:
        """Load pressure p_L that holds the static load, T_L / D_M [Pa] (negative)."""
        torque = -self.load_mass * GRAVITY * self.effective_radius / self.n_motors
        return torque / self.motor_displacement

    @property
    def hoisting_pressure(self) -> float:
        """|p_L| hoisting the load at top speed: holding plus viscous friction [Pa]."""
        friction = self.viscous_damping * self.spec.max_motor_speed / self.motor_displacement
        return abs(self.holding_pressure) + friction

    @property
    def relief_coefficient(self) -> float:
        """K_r of a relief valve above its cracking pressure, per motor [m^3/(s Pa)].

        Sized as relief valves are: they pass the drive's full flow (one motor's at top
        speed) at 10 % over their setting, K_r = D_M omega_max / (0.1 p_relief).
        """
        return self.motor_displacement * self.spec.max_motor_speed / (0.1 * self.relief_pressure)

    @property
    def leakage(self) -> float:
        """Laminar leakage of valve and motor together, C_v + C_tM [m^3/(s Pa)]."""
        return self.valve_leakage + self.motor_leakage

    @property
    def valve_coefficient(self) -> float:
        """K_v = C_d w sqrt(1/rho) of the orifice valve, per motor [m^3/s per sqrt(Pa)].

        Sized so that the fully open valve hoists the rated load at the motors' top
        speed: K_v sqrt(p_s - p_hoist) = D_M omega_max + (C_v + C_tM) p_hoist.
        """
        w_max = self.spec.max_motor_speed
        p_hoist = self.hoisting_pressure
        need = self.motor_displacement * w_max + self.leakage * p_hoist
        return self.flow_gain_scale * need / math.sqrt(self.supply_pressure - p_hoist)

    @property
    def payout_gain(self) -> float:
        """Gain of the valve amplifier for paying out, relative to hoisting [-].

        With the load on the motors, paying out meters against p_s + |p_hold| and
        hoisting against p_s - |p_hold|; a symmetric spool would have twice the
        flow gain one way. The amplifier's direction gains (gain A / gain B, a
        standard setting of proportional-valve cards) make the flow per unit
        command equal both ways at the holding pressure:
        sqrt((p_s - |p_hold|) / (p_s + |p_hold|)).
        """
        ph = abs(self.holding_pressure)
        return math.sqrt((self.supply_pressure - ph) / (self.supply_pressure + ph))

    @property
    def flow_gain(self) -> float:
        """K_q per motor [m^3/s per unit command]: the orifice's slope at the holding point.

        K_q = K_v sqrt(p_s - |p_hold|), the same both ways (:attr:`payout_gain`).
        """
        return self.valve_coefficient * math.sqrt(
            self.supply_pressure - abs(self.holding_pressure))

    @property
    def valve_pressure_coefficient(self) -> float:
        """K_c of the linear model: the orifice's flow-pressure slope at the operating point.

        An orifice's K_c = Q / (2 dp) grows with the opening (it is 0 at null). The
        linear model takes it at the holding pressure and the flow of
        :attr:`operating_speed` (a typical compensation speed), averaged over the
        hoisting (dp = p_s - |p_hold|) and paying-out (dp = p_s + |p_hold|) sides.
        """
        q = self.motor_displacement * self.operating_speed / self.effective_radius
        ph, ps = abs(self.holding_pressure), self.supply_pressure
        return 0.5 * (q / (2.0 * (ps - ph)) + q / (2.0 * (ps + ph)))

    @property
    def kce(self) -> float:
        """K_ce = K_c + C_v + C_tM of the linear model [m^3/(s Pa)]."""
        if self.flow_pressure_coefficient is not None:
            return self.flow_pressure_coefficient
        return self.valve_pressure_coefficient + self.leakage

    @property
    def velocity_gain(self) -> float:
        """Steady hook speed per unit command, ignoring leakage, K_q r_eff / D_M [m/s]."""
        return self.flow_gain * self.effective_radius / self.motor_displacement

    @property
    def hold_spool(self) -> float:
        """Command that holds the static load still: it feeds the leakage [-].

        K_q u = (C_v + C_tM) p_hold, the same for the orifice valve and its
        linearisation (the linear model is written in deviations about this point).
        """
        return self.leakage * self.holding_pressure / self.flow_gain

    def command_limits(self) -> tuple[float, float]:
        """Command range (u_min, u_max) whose steady hook speed at rated load is v_max.

        Around the holding command, a change of ``v_max / velocity_gain`` times
        ``1 + B_M K_ce / D_M^2`` gives the specified top speed in the linear model,
        hoisting or paying out.

        Returns
        -------
        tuple of float
            (u_min, u_max) [-], both within [-1, 1].
        """
        span = self.spec.max_speed / self.velocity_gain * self._friction_factor
        return max(self.hold_spool - span, -1.0), min(self.hold_spool + span, 1.0)

    @property
    def _friction_factor(self) -> float:
        """1 + B_M K_ce / D_M^2: steady speed per unit spool is velocity_gain / this."""
        return 1.0 + self.viscous_damping * self.kce / (self.motor_displacement**2)

    @property
    def natural_frequency(self) -> float:
        """omega_h of eq. (7) [rad/s]."""
        return hydraulic_natural_frequency(
            self.bulk_modulus, self.motor_displacement, self.chamber_volume, self.inertia
        )

    @property
    def damping_ratio(self) -> float:
        """zeta_h of eq. (8) [-]."""
        return hydraulic_damping_ratio(
            self.kce,
            self.motor_displacement,
            self.bulk_modulus,
            self.inertia,
            self.chamber_volume,
            self.viscous_damping,
        )

    def arithmetic(self) -> DriveArithmetic:
        """Return the sizing arithmetic of this drive (see :class:`DriveArithmetic`)."""
        return DriveArithmetic.of(self)


@dataclass(frozen=True)
class DriveArithmetic:
    """How the drive's numbers follow from the specification (all SI).

    Attributes
    ----------
    n_motors : int
        Motors on the drum [-].
    effective_radius : float
        Hook travel per motor radian [m/rad].
    gear_ratio : float
        Motor-to-drum gear ratio [-].
    drum_speed_max : float
        Drum speed at the top motor speed [rad/s].
    rope_tension : float
        Tension in each fall at rated load [N].
    drum_torque : float
        Drum torque at rated load [N m].
    motor_torque : float
        Torque per motor at rated load [N m].
    holding_pressure : float
        |p_L| at rated load [Pa].
    hoisting_pressure : float
        |p_L| hoisting the rated load at top speed [Pa].
    supply_pressure, relief_pressure : float
        p_s and the relief valves' setting [Pa].
    flow_per_motor_max : float
        Flow of one motor at the top speed [m^3/s].
    flow_total_max : float
        Flow of all motors at the top speed [m^3/s].
    power_max : float
        Mechanical power at rated load and top speed [W].
    valve_coefficient : float
        K_v = C_d w / sqrt(rho) per motor [m^3/s per sqrt(Pa)].
    valve_rated_flow : float
        Flow of one motor's valve share, fully open, at 70 bar across it [m^3/s].
    payout_gain : float
        Valve amplifier's paying-out gain relative to hoisting [-].
    flow_gain : float
        K_q of the linear model per motor [m^3/s].
    valve_pressure_coefficient, leakage, kce : float
        K_c, C_v + C_tM and K_ce of the linear model [m^3/(s Pa)].
    natural_frequency : float
        omega_h [rad/s].
    damping_ratio : float
        zeta_h [-].
    command_limits : tuple of float
        (u_min, u_max) for the top speed [-].
    """

    n_motors: int
    effective_radius: float
    gear_ratio: float
    drum_speed_max: float
    rope_tension: float
    drum_torque: float
    motor_torque: float
    holding_pressure: float
    hoisting_pressure: float
    supply_pressure: float
    relief_pressure: float
    flow_per_motor_max: float
    flow_total_max: float
    power_max: float
    valve_coefficient: float
    valve_rated_flow: float
    payout_gain: float
    flow_gain: float
    valve_pressure_coefficient: float
    leakage: float
    kce: float
    operating_speed: float
    natural_frequency: float
    damping_ratio: float
    command_limits: tuple[float, float]

    @classmethod
    def of(cls, w: HydraulicWinch) -> DriveArithmetic:
        """Compute the arithmetic for drive ``w``."""
        tension = w.load_mass * GRAVITY / w.n_falls
        drum_torque = tension * w.drum_radius
        q_motor = w.motor_displacement * w.spec.max_motor_speed
        return cls(
            n_motors=w.n_motors,
            effective_radius=w.effective_radius,
            gear_ratio=w.gear_ratio,
            drum_speed_max=w.spec.max_motor_speed / w.gear_ratio,
            rope_tension=tension,
            drum_torque=drum_torque,
            motor_torque=drum_torque / w.gear_ratio / w.n_motors,
            holding_pressure=abs(w.holding_pressure),
            hoisting_pressure=w.hoisting_pressure,
            supply_pressure=w.supply_pressure,
            relief_pressure=w.relief_pressure,
            flow_per_motor_max=q_motor,
            flow_total_max=q_motor * w.n_motors,
            power_max=w.load_mass * GRAVITY * w.spec.max_speed,
            valve_coefficient=w.valve_coefficient,
            valve_rated_flow=w.valve_coefficient * math.sqrt(70e5),
            payout_gain=w.payout_gain,
            flow_gain=w.flow_gain,
            valve_pressure_coefficient=w.valve_pressure_coefficient,
            leakage=w.leakage,
            kce=w.kce,
            operating_speed=w.operating_speed,
            natural_frequency=w.natural_frequency,
            damping_ratio=w.damping_ratio,
            command_limits=w.command_limits(),
        )

    def rows(self) -> list[tuple[str, str, str]]:
        """(quantity, value, how) in engineering units (bar, L/min, rpm, kN), for tables."""
        bar, lpm = 1e5, 6e4
        ps = self.supply_pressure
        return [
            ("hook travel per motor radian r_eff", f"{self.effective_radius:.4e} m/rad",
             "v_max / omega_max = (62.5 m/min) / (2000 rpm)"),
            ("rope tension per fall", f"{self.rope_tension / 1e3:.0f} kN",
             "200 t x g / n_falls"),
            ("gear ratio i", f"{self.gear_ratio:.2f}", "r_drum / (n_falls r_eff)"),
            ("drum speed at 2000 rpm", f"{self.drum_speed_max / _RPM:.1f} rpm", "2000 rpm / i"),
            ("drum torque at rated load", f"{self.drum_torque / 1e3:.0f} kN m",
             "tension x r_drum"),
            ("motors", f"{self.n_motors} x 355 ml/rev",
             "the fewest for which holding takes <= 2/3 p_s"),
            ("torque per motor", f"{self.motor_torque:.0f} N m", "drum torque / (i n_motors)"),
            ("holding pressure |p_hold|", f"{self.holding_pressure / bar:.1f} bar"
             f" = {self.holding_pressure / ps:.3f} p_s", "torque / D_M; <= 2/3 p_s"),
            ("hoisting pressure at top speed", f"{self.hoisting_pressure / bar:.1f} bar"
             f" = {self.hoisting_pressure / ps:.3f} p_s", "|p_hold| + B_M omega_max / D_M"),
            ("supply pressure p_s", f"{ps / bar:.0f} bar", "motor rating"),
            ("relief valves", f"{self.relief_pressure / bar:.0f} bar",
             "cross-port reliefs, 30 bar above p_s"),
            ("flow at top speed", f"{self.flow_per_motor_max * lpm:.0f} L/min per motor,"
             f" {self.flow_total_max * lpm:.0f} L/min", "355 ml x 2000 rpm"),
            ("power at rated load and top speed", f"{self.power_max / 1e6:.2f} MW",
             "200 t x g x 62.5 m/min"),
            ("valve K_v = C_d w / sqrt(rho)", f"{self.valve_coefficient:.4g} m^3/s/sqrt(Pa)"
             " per motor", "full opening hoists 200 t at 62.5 m/min: K_v sqrt(p_s - p_hoist)"
             " = D_M omega_max + leakage"),
            ("valve rated flow (70 bar drop)", f"{self.valve_rated_flow * lpm:.0f} L/min per"
             " motor", "K_v sqrt(70 bar)"),
            ("valve amplifier paying-out gain", f"{self.payout_gain:.3f}",
             "sqrt((p_s - |p_hold|) / (p_s + |p_hold|)): equal flow gain both ways"),
            ("flow gain K_q (eq. 1)", f"{self.flow_gain * lpm:.0f} L/min per motor",
             "K_v sqrt(p_s - |p_hold|): the orifice's slope at the holding point"),
            ("flow-pressure coefficient K_c (eq. 1)",
             f"{self.valve_pressure_coefficient:.3g} m^3/(s Pa)",
             f"orifice Q/(2 dp) at {self.operating_speed * 60:.0f} m/min, mean of both"
             " directions"),
            ("leakage C_v + C_tM", f"{self.leakage:.3g} m^3/(s Pa)",
             "valve null leakage + motor cross-port leakage"),
            ("K_ce = K_c + C_v + C_tM", f"{self.kce:.3g} m^3/(s Pa)", "eq. (5), (8)"),
            ("hydraulic natural frequency (eq. 7)", f"{self.natural_frequency:.1f} rad/s"
             f" ({self.natural_frequency / (2 * math.pi):.1f} Hz)", "beta_e 1.0 GPa, V_t 4 L"),
            ("hydraulic damping ratio (eq. 8)", f"{self.damping_ratio:.3f}", "with K_ce"),
            ("command range for 62.5 m/min", f"{self.command_limits[0]:.3f} ..."
             f" {self.command_limits[1]:.3f}", "linear model, rated load"),
        ]

    def lines(self) -> list[str]:
        """Human-readable lines in engineering units (bar, L/min, rpm, kN)."""
        return [f"{q} = {v}  ({how})" for q, v, how in self.rows()]

    def markdown(self) -> str:
        """The arithmetic as a Markdown table (README)."""
        out = ["| quantity | value | how |", "|---|---|---|"]
        out += [f"| {q} | {v} | {how} |" for q, v, how in self.rows()]
        return "\n".join(out)


def hydraulic_natural_frequency(
    bulk_modulus: float, displacement: float, volume: float, inertia: float
) -> float:
    """Hydraulic natural frequency, eq. (7): omega_h = sqrt(4 beta_e D_M^2 / (V_t J)).

    Parameters
    ----------
    bulk_modulus : float
        beta_e [Pa].
    displacement : float
        D_M [m^3/rad].
    volume : float
        V_t [m^3].
    inertia : float
        J [kg m^2].

    Returns
    -------
    float
        omega_h [rad/s].
    """
    return math.sqrt(4.0 * bulk_modulus * displacement**2 / (volume * inertia))


def hydraulic_damping_ratio(
    kce: float,
    displacement: float,
    bulk_modulus: float,
    inertia: float,
    volume: float,
    viscous_damping: float,
) -> float:
    """Hydraulic damping ratio, eq. (8).

    zeta_h = K_ce/D_M sqrt(beta_e J / V_t) + B_M/(4 D_M) sqrt(V_t / (beta_e J)).

    Parameters
    ----------
    kce : float
        K_ce [m^3/(s Pa)].
    displacement : float
        D_M [m^3/rad].
    bulk_modulus : float
        beta_e [Pa].
    inertia : float
        J [kg m^2].
    volume : float
        V_t [m^3].
    viscous_damping : float
        B_M [N m s/rad].

    Returns
    -------
    float
        zeta_h [-].
    """
    term_leak = kce / displacement * math.sqrt(bulk_modulus * inertia / volume)
    term_visc = (
        viscous_damping / (4.0 * displacement) * math.sqrt(volume / (bulk_modulus * inertia))
    )
    return term_leak + term_visc


def motor_transfer_function(
    w: HydraulicWinch, simplified: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Transfer functions of eq. (5) (or the simplified eq. (6)) for one motor.

    theta_M(s) = [N_x(s) X_v(s) - N_T(s) T_L(s)] / D(s)

    The paper prints the spool gain as ``K_q / M_M``; it is ``K_q / D_M`` (the
    units and the derivation from eq. (4) say so), which is what this returns.
    Here ``X_v`` is in flow units: the flow gain K_q multiplies the spool
    position, so ``N_x = K_q / D_M`` per unit spool.

    Parameters
    ----------
    w : HydraulicWinch
        Drive parameters.
    simplified : bool
        If True, eq. (6): G = 0 and B_M K_ce / D_M^2 << 1 dropped, the
        denominator written as s (s^2/omega_h^2 + 2 zeta_h s/omega_h + 1).

    Returns
    -------
    num_x, num_t, den : np.ndarray
        Polynomial coefficients (highest power first) of N_x, N_T and D.
    """
    dm, kce, vt, be = w.motor_displacement, w.kce, w.chamber_volume, w.bulk_modulus
    j, bm, g = w.inertia, w.viscous_damping, 0.0
    num_x = np.array([w.flow_gain / dm])
    # the load enters through the leakage only: eq. (1) is written in deviations about
    # the static load's pressure (see state_space), so that K_c acts on p_L - p_load
    leak = kce - _valve_kc(w)
    num_t = np.array([vt / (4 * be * dm**2), leak / dm**2])
    if simplified:
        wh, zh = w.natural_frequency, w.damping_ratio
        den = np.array([1.0 / wh**2, 2.0 * zh / wh, 1.0, 0.0])
    else:
        den = np.array(
            [
                vt * j / (4 * be * dm**2),
                j * kce / dm**2 + bm * vt / (4 * be * dm**2),
                1.0 + bm * kce / dm**2 + g * vt / (4 * be * dm**2),
                g * kce / dm**2,
            ]
        )
    return num_x, num_t, den


def _valve_kc(w: HydraulicWinch) -> float:
    """The valve's share K_c of K_ce (K_ce less the laminar leakage) [m^3/(s Pa)]."""
    return w.kce - w.leakage


def state_space(w: HydraulicWinch) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time linear model of valve, motors, drum and load (eq. 1-4).

    x = (x_v [-], p_L [Pa], theta [rad], omega [rad/s]); inputs (u [-], g + a_P [m/s^2]).

    - valve:        dx_v/dt = (u - x_v) / T_v
    - eq. (1)+(2):  dp_L/dt = 4 beta_e / V_t (K_q x_v - K_c (p_L - p_load)
                    - (C_v + C_tM) p_L - D_M omega)
    - eq. (3):      domega/dt = (D_M p_L - B_M omega - T_L) / J,
                    T_L = -m r_eff (g + a_P) / n_motors

    Eq. (1) is the orifice valve linearised at the holding point, so it is written in
    deviations about it (Merritt's variables): K_c acts on p_L less the static
    load's pressure p_load = p_hold (g + a_P) / g. The holding command
    :attr:`HydraulicWinch.hold_spool` then only feeds the leakage, as on the real
    valve, and the model's equilibrium is the orifice valve's. With the load at
    rest this is the paper's Q_L = K_q x_v - K_c p_L with the operating point's
    flow offset; the controllers' models are always fed g + a_P = g.

    Returns
    -------
    a : np.ndarray
        (4, 4) system matrix.
    b : np.ndarray
        (4, 2) input matrix for (u, g + a_P).
    """
    dm, kce, vt, be = w.motor_displacement, w.kce, w.chamber_volume, w.bulk_modulus
    j, bm, tv = w.inertia, w.viscous_damping, w.valve_time_constant
    c = 4.0 * be / vt
    a = np.array(
        [
            [-1.0 / tv, 0.0, 0.0, 0.0],
            [c * w.flow_gain, -c * kce, 0.0, -c * dm],
            [0.0, 0.0, 0.0, 1.0],
            [0.0, dm / j, 0.0, -bm / j],
        ]
    )
    load_per_accel = w.load_mass * w.effective_radius / w.n_motors  # [N m per m/s^2]
    p_load_per_accel = w.holding_pressure / GRAVITY  # [Pa per m/s^2]
    b = np.array([[1.0 / tv, 0.0], [0.0, c * _valve_kc(w) * p_load_per_accel], [0.0, 0.0],
                  [0.0, load_per_accel / j]])
    return a, b


def rhs(t: float, x: np.ndarray, u: float, accel: float, w: HydraulicWinch) -> np.ndarray:
    """Right-hand side dx/dt = f(t, x, u) of :func:`state_space` as a pure function.

    Parameters
    ----------
    t : float
        Time [s] (unused: the drive is time-invariant).
    x : np.ndarray
        State (x_v, p_L, theta, omega).
    u : float
        Spool command [-].
    accel : float
        g + a_P, gravity plus crane-tip vertical acceleration [m/s^2].
    w : HydraulicWinch
        Drive parameters.
    """
    a, b = state_space(w)
    return a @ np.asarray(x, dtype=float) + b @ np.array([u, accel])


def discretize(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation: x[k+1] = Phi x[k] + Gamma u[k].

    Uses the matrix exponential of the augmented matrix [[A, B], [0, 0]] dt.

    Parameters
    ----------
    a, b : np.ndarray
        Continuous-time matrices.
    dt : float
        Step [s]; dt = 0 gives the identity and zero.
    """
    from scipy.linalg import expm

    n, m = b.shape
    if dt <= 0.0:
        return np.eye(n), np.zeros((n, m))
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = a
    aug[:n, n:] = b
    e = expm(aug * dt)
    return e[:n, :n].copy(), e[:n, n:].copy()
