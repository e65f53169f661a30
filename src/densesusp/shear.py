"""The rheometer: what the shear rate and the box strain are at each step (``[shear] mode``, docs/rheometer.md).

An engine owns one protocol and, before each step from time t to t + Δt, asks it :meth:`advance` for the rate γ̇
of the step and the box strain at t + Δt; the affine flow u∞ = γ̇ z x̂ and the Lees–Edwards offset γ Lz follow.
The protocol knows nothing of particles: it sees the clock and, under stress control, the measured σ_xz.

- :class:`RateControl` (``mode = "rate"``): γ̇ constant, γ(t + Δt) = γ(t) + γ̇ Δt (the engines' historical update,
  bit for bit).
- :class:`OscillatoryShear` (``mode = "oscillatory"``): γ(t) = γ_s + γ0 sin ω(t − t_s), γ̇(t) = γ0 ω cos ω(t − t_s),
  (t_s, γ_s) the run's start. The strain is evaluated from the time, not accumulated, so round-off does not
  drift the amplitude or the mean strain over many cycles. The rate of a step is γ̇ at its end, t + Δt (the
  forces of the step's end see that flow).
- :class:`StressControl` (``mode = "stress"``): a relaxation controller, γ̇ a dynamical variable. The engine
  measures σ_xz every ``control_every`` steps and hands it to :meth:`observe`; with Δt_u the time since the last
  update, τ_c = ``response_time`` and τ_f = τ_c/4,

      σ̄ ← σ̄ + (1 − e^{−Δt_u/τ_f}) (σ_xz − σ̄)                        (filter: the stress is noisy)
      ln γ̇ ← ln γ̇ + (Δt_u/τ_c) clip((σ* − σ̄)/σ*, −4, 4)               (controller)

  At a fixed point ⟨σ̄⟩ = σ* (the error is linear in σ̄, so noise does not bias the held stress; the clip only
  acts on far-off transients and stray samples). For a material that answers at once, σ = η γ̇, the linearised
  loop is τ_f ë + ė + e/τ_c = 0 for the error e of ln σ̄: τ_f = τ_c/4 makes it critically damped, so a step in
  the viscosity is followed by the rate as (1 + 2t/τ_c) e^{−2t/τ_c}: the rate lags the stress by about τ_c/2.
  A power-law material σ ∝ γ̇^n has loop gain n (slower for shear thinning, n < 1; underdamped but stable for
  thickening, n > 1). The loop sees the material's *instantaneous* response; the steady flow curve may bend back
  (S-shaped, dσ/dγ̇ < 0) without destabilising it as long as τ_c is short against the structural time (a strain
  of ~0.1 over γ̇, and the particles' drag time m/(3πη0 d) ≈ 0.1 τ). This is not LF_DEM's split of σ_xz into a
  part linear in γ̇ and the rest: in this inertial model the particles' velocities carry the flow, so σ_xz is not
  a function of γ̇ at fixed configuration; the controller instead lags by the documented τ_c/2.
  The run starts at ``shear.rate``. When γ̇ falls below :data:`JAM_RATE` the suspension has shear-jammed at this
  stress: :attr:`jammed` holds a one-line message and the engine ends the run there (no hang).

Each protocol carries its dynamical state in :meth:`state_dict` (floats), which checkpoints store, so that a
resumed run continues bit for bit. :func:`make_protocol` builds the protocol of a ``[shear]`` section;
the config rules of the modes that span sections are entries of ``densesusp.config_rules.RULES``.
"""

from __future__ import annotations

import math

from .errors import InputError

JAM_RATE = 1e-5  # 1/τ, Pe ≈ 2.4e-5: a thousand times below the paper's slowest rate (0.01)
ERROR_CLIP = 4.0  # largest relative stress error one update acts on
FILTER_FRACTION = 0.25  # τ_f / τ_c: critical damping of the loop for a material that answers at once


class RateControl:
    """Constant shear rate (the default mode)."""

    mode = "rate"

    def __init__(self, rate: float):
        self.rate = float(rate)
        self.jammed: str | None = None

    def begin(self, time: float, strain: float) -> None:
        """Start of a new run at (time, strain) (not called on resume)."""

    def advance(self, time: float, dt: float, strain: float) -> tuple[float, float]:
        """(γ̇, γ(t + Δt)) for the step from ``time`` (box strain ``strain``) to ``time + dt``."""
        return self.rate, strain + self.rate * dt

    def wants_stress(self, step: int) -> bool:
        """Whether the engine should measure σ_xz at ``step`` for :meth:`observe`."""
        return False

    def observe(self, time: float, sigma_xz: float) -> None:
        """A measured σ_xz at ``time`` (stress control only)."""

    def state_dict(self) -> dict[str, float]:
        return {"rate": self.rate}

    def load_state_dict(self, data: dict) -> None:
        if "rate" in data:
            self.rate = float(data["rate"])


class OscillatoryShear(RateControl):
    """γ(t) = γ_s + γ0 sin ω(t − t_s): strain amplitude γ0, angular frequency ω (rad/τ)."""

    mode = "oscillatory"

    def __init__(self, amplitude: float, frequency: float, start_time: float = 0.0, start_strain: float = 0.0):
        self.amplitude = float(amplitude)
        self.frequency = float(frequency)
        self.start_time = float(start_time)
        self.start_strain = float(start_strain)
        super().__init__(self.rate_at(start_time))

    @property
    def period(self) -> float:
        return 2.0 * math.pi / self.frequency

    def begin(self, time: float, strain: float) -> None:
        self.start_time, self.start_strain = float(time), float(strain)
        self.rate = self.rate_at(time)

    def strain_at(self, time: float) -> float:
        return self.start_strain + self.amplitude * math.sin(self.frequency * (time - self.start_time))

    def rate_at(self, time: float) -> float:
        return self.amplitude * self.frequency * math.cos(self.frequency * (time - self.start_time))

    def advance(self, time: float, dt: float, strain: float) -> tuple[float, float]:
        end = time + dt
        self.rate = self.rate_at(end)
        return self.rate, self.strain_at(end)

    def state_dict(self) -> dict[str, float]:
        return {"rate": self.rate, "start_time": self.start_time, "start_strain": self.start_strain}

    def load_state_dict(self, data: dict) -> None:
        super().load_state_dict(data)
        self.start_time = float(data.get("start_time", self.start_time))
        self.start_strain = float(data.get("start_strain", self.start_strain))


class StressControl(RateControl):
    """Hold σ_xz at ``stress`` by a relaxation controller on the rate (equations in the module docstring)."""

    mode = "stress"

    def __init__(self, stress: float, rate: float, response_time: float = 0.05, every: int = 1):
        if not stress > 0 or not rate > 0 or not response_time > 0 or every < 1:
            raise InputError(f"StressControl: stress = {stress}, rate = {rate}, response_time = {response_time}, "
                             f"every = {every} is not allowed: stress > 0, rate > 0, response_time > 0, every >= 1")
        super().__init__(rate)
        self.stress = float(stress)
        self.response_time = float(response_time)
        self.filter_time = FILTER_FRACTION * self.response_time
        self.every = int(every)
        self.sigma_filtered = math.nan  # σ̄: NaN until the first measurement
        self.last_time = math.nan  # time of the last update (NaN: the run's start is not known yet)
        self.updates = 0

    def begin(self, time: float, strain: float) -> None:
        self.last_time = float(time)

    def advance(self, time: float, dt: float, strain: float) -> tuple[float, float]:
        if math.isnan(self.last_time):
            self.last_time = float(time)
        return self.rate, strain + self.rate * dt

    def wants_stress(self, step: int) -> bool:
        return step % self.every == 0

    def observe(self, time: float, sigma_xz: float) -> None:
        if self.jammed:
            return
        sigma_xz = float(sigma_xz)
        if not math.isfinite(sigma_xz):
            return
        elapsed = time - self.last_time if math.isfinite(self.last_time) else 0.0
        self.last_time = float(time)
        if math.isnan(self.sigma_filtered):
            self.sigma_filtered = sigma_xz
        else:
            self.sigma_filtered += -math.expm1(-elapsed / self.filter_time) * (sigma_xz - self.sigma_filtered)
        error = min(ERROR_CLIP, max(-ERROR_CLIP, (self.stress - self.sigma_filtered) / self.stress))
        self.rate *= math.exp(elapsed / self.response_time * error)
        self.updates += 1
        if self.rate < JAM_RATE:
            self.jammed = (f"shear jammed: under shear.stress = {self.stress:g} the controlled rate fell below "
                           f"{JAM_RATE:g} at time {time:.6g} (filtered σ_xz {self.sigma_filtered:.4g})")

    def state_dict(self) -> dict[str, float]:
        return {"rate": self.rate, "sigma_filtered": self.sigma_filtered, "last_time": self.last_time,
                "updates": float(self.updates), "jammed": float(bool(self.jammed))}

    def load_state_dict(self, data: dict) -> None:
        super().load_state_dict(data)
        self.sigma_filtered = float(data.get("sigma_filtered", self.sigma_filtered))
        self.last_time = float(data.get("last_time", self.last_time))
        self.updates = int(data.get("updates", self.updates))
        if data.get("jammed", 0.0) and not self.jammed:
            self.jammed = (f"shear jammed: under shear.stress = {self.stress:g} the controlled rate is below "
                           f"{JAM_RATE:g}")


def make_protocol(shear, rate: float | None = None) -> RateControl:
    """The protocol of a ``[shear]`` section (:class:`densesusp.config.ShearConfig`); a given ``rate`` overrides
    the mode with that constant rate (the preparation, at rest whatever the run will do)."""
    if rate is not None:
        return RateControl(rate)
    if shear.mode == "stress":
        return StressControl(shear.stress, shear.rate, shear.response_time, shear.control_every)
    if shear.mode == "oscillatory":
        return OscillatoryShear(shear.strain_amplitude, shear.frequency)
    return RateControl(shear.rate)
