r"""The measurement model between plant and controller: encoders, noise, velocity estimate, delay.

What a controller, its ESO and the diagnoser would read of the plant (issue 35, item 1): the
model, its per-step functions (:func:`measure`, :func:`delayed`: scalar loops, so the compiled
step skeleton can call them) and its presets. The simulator does not apply it yet: every run
still reads the plant exactly (the ``ideal`` preset). Per joint j and control step k
(t_k = k·dt), from the plant's true q_k, v_k:

1. **Sensor faults** on the reading (:class:`SensorFault`): ``offset`` adds a constant b from
   its onset (an encoder that slipped), ``drift`` adds r·(t − onset) (a drifting reading),
   ``stuck`` freezes the reading at its onset value (a frozen encoder), ``dropout`` holds the
   last reading over [onset, end) (a lost packet stream), ``spike`` adds b at one sample every
   ``period`` seconds from its onset (a corrupted word). A fault ends at ``end`` (∞: never).
2. **Additive position noise** n_k ~ N(0, σ²), drawn once per run from ``seed`` (so a run is
   reproducible and the two engines see the same numbers).
3. **Quantisation** to the encoder's step Δ: q̃ = Δ·round(q / Δ), Δ = 2π / 2^bits on a
   revolute joint (``encoder_bits`` counts per revolution), ``linear_resolution`` [m] on a
   prismatic one; the error is uniform in [−Δ/2, Δ/2] (variance Δ²/12) for a moving joint.
4. **Velocity** (``velocity = "difference"``): the backward difference of the measured
   positions through a first-order low-pass,

       v̂_k = α v̂_{k−1} + (1 − α)(q̃_k − q̃_{k−1}) / dt,   α = exp(−2π f_c dt),

   the exact discretisation of 1/(1 + s/(2π f_c)) for a held input (Franklin, Powell &
   Workman, *Digital Control of Dynamic Systems*, 1998, §6.3); its transfer function from q to
   v̂ is H(z) = (1 − α)(1 − z⁻¹) / (dt (1 − α z⁻¹)), so on a sinusoid of ω the estimate lags by
   arg H(e^{jω dt}) and has the gain |H|, both closed forms (``tests/test_sensors.py``). At
   k = 0 it starts at the plant's initial velocity. ``"exact"`` passes v through.
5. **Control delay**: the command computed from sample k is applied for step k + d
   (``delay`` = d periods; zero torque before the first command arrives).

The end-effector force sensor reads F (1 + ``force_bias``) + ``force_noise`` · ‖F‖ · N(0, I);
the controller's and the diagnoser's friction model is the plant's scaled by
(1 + ``friction_error``). Presets (:data:`SENSOR_PRESETS`): ``ideal`` (every reading exact,
no delay: the paper, and every reproduction) and ``realistic``:

* 17-bit output encoders (131 072 counts/rev, Δ = 4.8e-5 rad): harmonic-drive joint modules
  carry 16-bit motor encoders behind their gear and 17–19-bit output encoders (e.g. an 18-bit
  output encoder of a dual-encoder module, 262 144 counts/rev); 17 bits is the coarse end;
  a prismatic joint's linear scale reads 1 µm;
* velocity from the difference, low-passed at 100 Hz: the cutoff of libfranka's default
  low-pass filter (``franka::kDefaultCutoffFrequency``, 100 Hz) on its 1 kHz loop;
* 1 kHz control with one period of delay: libfranka's real-time interface runs a 1 kHz
  callback whose returned torque takes effect on the next cycle;
* a force sensor with 1 % RMS noise (of the force's magnitude) and no bias;
* a friction model 20 % off: joint friction changes with temperature and load by tens of
  percent (Bittencourt et al., "An extended friction model to capture load and temperature
  effects in robot joints", IROS 2010; Simoni et al., *Robotica* 35, 2017), which a model
  identified once cannot follow.

Measurement acts on arms without continuous joints (nq = nv): a continuous joint's
(cos θ, sin θ) pair has no encoder count here, and such an arm with any sensor effect is
refused in one line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ftc_pin._validation import number
from ftc_pin.exceptions import InvalidParameter

#: Sensor fault kinds (module docstring, step 1) and their codes in a :class:`MeasurementPack`.
SENSOR_FAULT_KINDS = ("offset", "drift", "stuck", "dropout", "spike")
_OFFSET, _DRIFT, _STUCK, _DROPOUT, _SPIKE = range(5)
VELOCITY_ESTIMATES = ("exact", "difference")


@dataclass(frozen=True)
class SensorFault:
    """A fault of one joint's position sensor (module docstring, step 1).

    Attributes:
        kind: one of :data:`SENSOR_FAULT_KINDS`.
        joint: the joint's name; None: every joint.
        onset: t at which it starts [s].
        end: t at which it ends [s] (inf: never; a ``dropout`` needs a finite end).
        value: b of an offset or a spike [rad or m], r of a drift [rad/s or m/s]; unused by
            stuck and dropout.
        period: the time between two spikes [s] (``spike`` only).
    """

    kind: str
    joint: str | None = None
    onset: float = 0.0
    end: float = math.inf
    value: float = 0.0
    period: float = 0.1

    def __post_init__(self):
        if self.kind not in SENSOR_FAULT_KINDS:
            raise InvalidParameter(f"sensor fault kind must be one of "
                                   f"{', '.join(SENSOR_FAULT_KINDS)}, got {self.kind!r}.")
        if self.joint is not None and not isinstance(self.joint, str):
            raise InvalidParameter(f"sensor fault joint must be a joint name or None, got "
                                   f"{self.joint!r}.")
        onset = number("sensor fault onset", self.onset, low=0.0, unit="s")
        end = number("sensor fault end", self.end, low=0.0, allow_inf=True, unit="s")
        if end <= onset:
            raise InvalidParameter(f"sensor fault end ({end:g} s) must be after its onset "
                                   f"({onset:g} s).")
        if self.kind == "dropout" and not math.isfinite(end):
            raise InvalidParameter("a dropout holds the last reading for a window: give its "
                                   "end (a reading frozen for good is kind = \"stuck\").")
        object.__setattr__(self, "onset", onset)
        object.__setattr__(self, "end", end)
        object.__setattr__(self, "value", number("sensor fault value", self.value))
        object.__setattr__(self, "period", number("spike period", self.period, low=0.0,
                                                  low_open=True, unit="s"))


@dataclass(frozen=True)
class SensorModel:
    """What the controller reads of the plant (module docstring); the default reads it exactly.

    Attributes:
        encoder_bits: counts per revolution 2^bits of every revolute joint's encoder; None:
            not quantised.
        linear_resolution: a prismatic joint's encoder step [m]; None: not quantised.
        position_noise: σ of the additive position noise [rad or m].
        velocity: ``"exact"`` or ``"difference"`` (the low-passed backward difference).
        velocity_cutoff: f_c of the difference's low-pass [Hz].
        delay: control periods between a sample and the command computed from it being applied.
        force_noise: RMS of the force sensor's noise, a fraction of the force's magnitude.
        force_bias: the force sensor's relative bias.
        friction_error: the relative error of the controller's friction coefficients.
        faults: the position-sensor faults.
        seed: the noise's seed.
    """

    encoder_bits: int | None = None
    linear_resolution: float | None = None
    position_noise: float = 0.0
    velocity: str = "exact"
    velocity_cutoff: float = 100.0
    delay: int = 0
    force_noise: float = 0.0
    force_bias: float = 0.0
    friction_error: float = 0.0
    faults: tuple[SensorFault, ...] = field(default_factory=tuple)
    seed: int = 0

    def __post_init__(self):
        if self.encoder_bits is not None:
            number("encoder_bits", self.encoder_bits, low=1, high=52, integer=True)
        if self.linear_resolution is not None:
            object.__setattr__(self, "linear_resolution",
                               number("linear_resolution", self.linear_resolution, low=0.0,
                                      low_open=True, unit="m"))
        if self.velocity not in VELOCITY_ESTIMATES:
            raise InvalidParameter(f"velocity must be one of {', '.join(VELOCITY_ESTIMATES)}, "
                                   f"got {self.velocity!r}.")
        for name in ("position_noise", "force_noise"):
            object.__setattr__(self, name, number(name, getattr(self, name), low=0.0))
        object.__setattr__(self, "velocity_cutoff",
                           number("velocity_cutoff", self.velocity_cutoff, low=0.0,
                                  low_open=True, unit="Hz"))
        for name in ("force_bias", "friction_error"):
            object.__setattr__(self, name, number(name, getattr(self, name), low=-1.0,
                                                  low_open=True))
        number("delay", self.delay, low=0, integer=True, unit="periods")
        faults = tuple(self.faults)
        if not all(isinstance(f, SensorFault) for f in faults):
            raise InvalidParameter("faults must be SensorFault entries.")
        object.__setattr__(self, "faults", faults)
        number("seed", self.seed, low=0, integer=True)

    @property
    def is_ideal(self) -> bool:
        """Every reading exact and no delay (the paper's setting)."""
        return self == SensorModel(seed=self.seed)

    @classmethod
    def realistic(cls, **changes) -> "SensorModel":
        """The ``realistic`` preset (module docstring), with ``changes`` applied."""
        base: dict = dict(encoder_bits=17, linear_resolution=1e-6, velocity="difference",
                          velocity_cutoff=100.0, delay=1, force_noise=0.01, friction_error=0.2)
        base.update(changes)
        return cls(**base)

    def velocity_alpha(self, dt: float) -> float:
        """α = exp(−2π f_c dt) of the velocity low-pass for the period dt [s]."""
        return math.exp(-2.0 * math.pi * self.velocity_cutoff * dt)

    def pack(self, model, dt: float, n_steps: int) -> "MeasurementPack":
        """The arrays the per-step :func:`measure` reads, for one run of ``model``.

        Args:
            model: the arm (its joint names and units, :func:`~ftc_pin.model.units.units_of`).
            dt: the control period [s].
            n_steps: the run's steps (noise is drawn for n_steps + 1 samples).

        Raises:
            InvalidParameter: a fault on a joint the arm does not control, or any sensor
                effect on an arm with a continuous joint.
        """
        from ftc_pin.model.units import units_of

        names = list(model.joint_names)
        nv = len(names)
        if not model.is_euclidean and not self.is_ideal:
            raise InvalidParameter(f"the measurement model needs joints with a position range; "
                                   f"{model.name} has a continuous joint (cos θ, sin θ): use "
                                   "sensors 'ideal' on this arm.")
        step = np.zeros(nv)
        for j, unit in enumerate(units_of(model)):
            if unit.kind == "prismatic":
                step[j] = self.linear_resolution or 0.0
            elif self.encoder_bits is not None:
                step[j] = 2.0 * math.pi / 2.0 ** self.encoder_bits
        rng = np.random.default_rng([self.seed, 35])
        noise = (self.position_noise * rng.standard_normal((n_steps + 1, nv))
                 if self.position_noise > 0 else np.zeros((n_steps + 1, nv)))
        rows = np.zeros((len(self.faults), 6))
        for i, f in enumerate(self.faults):
            if f.joint is not None and f.joint not in names:
                raise InvalidParameter(f"sensor fault on {f.joint!r}, which the arm does not "
                                       f"control ({', '.join(names)}).")
            rows[i] = (SENSOR_FAULT_KINDS.index(f.kind),
                       -1 if f.joint is None else names.index(f.joint),
                       f.onset, f.end, f.value, f.period)
        return MeasurementPack(step, noise, self.velocity_alpha(dt),
                               self.velocity == "difference", int(self.delay), rows)


class MeasurementPack(NamedTuple):
    """One run's measurement arrays (:meth:`SensorModel.pack`), numba-ready.

    Attributes:
        step: the quantisation step Δ per joint, (nv,) [rad or m]; 0: not quantised.
        noise: the position noise per step and joint, (n + 1, nv) [rad or m].
        alpha: the velocity low-pass's α; difference: estimate v (else exact).
        delay: the control delay [periods].
        faults: (m, 6) rows (kind code, joint index or −1, onset, end, value, period).
    """

    step: np.ndarray
    noise: np.ndarray
    alpha: float
    difference: bool
    delay: int
    faults: np.ndarray


class MeasurementState(NamedTuple):
    """What the measurement remembers between steps (arrays, changed in place).

    Attributes:
        last_q: the last measured position (nv,); v_hat: the velocity estimate (nv,);
        held: the reading a stuck or dropped-out sensor holds (nv,), nan when none;
        commands: the commands in flight, (delay + 1, nv), oldest first.
    """

    last_q: np.ndarray
    v_hat: np.ndarray
    held: np.ndarray
    commands: np.ndarray


def initial_state(pack: MeasurementPack, nv: int) -> MeasurementState:
    """A fresh :class:`MeasurementState` (filled at the run's first :func:`measure`)."""
    return MeasurementState(np.zeros(nv), np.zeros(nv), np.full(nv, np.nan),
                            np.zeros((pack.delay + 1, nv)))


def _faulted(pack: MeasurementPack, j: int, t: float, dt: float, q: float,
             state: MeasurementState) -> tuple[float, bool]:
    """The joint's reading after its sensor faults, and whether it is a held reading.

    A held reading (stuck, dropout) is the last measured value, repeated exactly: no new
    noise or quantisation (module docstring, step 1).
    """
    held = False
    for i in range(pack.faults.shape[0]):
        kind, joint, onset, end, value, period = pack.faults[i]
        if (joint >= 0 and int(joint) != j) or t < onset - 1e-12 or t >= end - 1e-12:
            continue
        code = int(kind)
        if code == _OFFSET:
            q += value
        elif code == _DRIFT:
            q += value * (t - onset)
        elif code == _SPIKE:
            phase = (t - onset) / period
            if abs(phase - round(phase)) * period < 0.5 * dt:
                q += value
        else:                      # stuck or dropout: the reading held from the onset
            held = True
    if held:
        if math.isnan(state.held[j]):
            state.held[j] = state.last_q[j] if t > 1e-12 else math.nan
        if not math.isnan(state.held[j]):
            return state.held[j], True
    else:
        state.held[j] = math.nan
    return q, False


def measure(pack: MeasurementPack, state: MeasurementState, k: int, dt: float,
            q: np.ndarray, v: np.ndarray, out_q: np.ndarray, out_v: np.ndarray) -> None:
    """The controller's reading of step k: out_q (nv,), out_v (nv,) from the true q, v.

    Steps 1–4 of the module docstring, in order; ``state`` advances (call once per step,
    k = 0, 1, 2, …).
    """
    t = k * dt
    for j in range(q.shape[0]):
        x, held = _faulted(pack, j, t, dt, q[j], state)
        if not held:
            x += pack.noise[k, j]
            if pack.step[j] > 0.0:
                x = pack.step[j] * round(x / pack.step[j])
        if not pack.difference:
            out_v[j] = v[j]
        elif k == 0:
            out_v[j] = v[j]          # the estimator starts at the initial velocity
        else:
            diff = (x - state.last_q[j]) / dt
            out_v[j] = pack.alpha * state.v_hat[j] + (1.0 - pack.alpha) * diff
        out_q[j] = x
        state.last_q[j] = x
        state.v_hat[j] = out_v[j]


def delayed(state: MeasurementState, u: np.ndarray, out: np.ndarray) -> None:
    """The command applied now: the one computed ``delay`` periods ago (step 5); u queued."""
    buffer = state.commands
    last = buffer.shape[0] - 1
    buffer[last] = u
    out[:] = buffer[0]
    for i in range(last):
        buffer[i] = buffer[i + 1]


#: ``--sensors`` names.
SENSOR_PRESETS = {"ideal": SensorModel(), "realistic": SensorModel.realistic()}

__all__ = ["MeasurementPack", "MeasurementState", "SENSOR_FAULT_KINDS", "SENSOR_PRESETS",
           "SensorFault", "SensorModel", "delayed", "initial_state", "measure"]
