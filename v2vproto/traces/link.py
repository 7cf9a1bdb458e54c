"""The sidelink model: who hears a frame, and when [TRC-020]..[TRC-024].

Seen from one receiving aircraft, a frame sent at distance *d* in a traffic
density *rho* (vehicles/km²) is received with probability::

    p = (1 - loss_class) * (1 - floor_loss) * p_range(d) * p_congestion(rho)

    p_range(d)        = 1 / (1 + exp((d - range_m) / edge_width_m)),  0 beyond max_range_factor * range_m
    p_congestion(rho) = 1 / (1 + (rho / congestion_half_density) ** congestion_exponent)

and, when received, arrives after a one-way latency::

    latency = base(class mean, class jitter)                    (the impairment class)
            + Gamma(shape = queue_shape, mean = queue_ms(rho))   (channel-load queueing)
    base    = Gamma(mean, sd = jitter)           if jitter_reading == "sd"
              Uniform(mean - jitter, mean + jitter) if jitter_reading == "half-width"
    queue_ms(rho) = queue_max_ms * (1 - exp(-rho / queue_scale_density))
                    * (class mean / QUEUE_REFERENCE_LATENCY_MS) ** queue_class_exponent

Latencies are drawn independently per frame, so jitter reorders frames
naturally.  Every parameter lives in :class:`LinkModel` (one frozen dataclass)
so that a calibration can tune the model without touching the generator.

The structure parameters (``jitter_reading``, ``queue_shape``,
``queue_class_exponent``, ``floor_loss``) default to the model as it was
first specified (jitter as a standard deviation, an exponential queue that
does not depend on the class, no loss floor), so a model at its defaults
draws exactly the same numbers as before they existed, and its
:meth:`LinkModel.to_dict` omits them [TRC-024].
"""

from __future__ import annotations

import math
import random
from dataclasses import asdict, dataclass, field, replace
from typing import Any

__all__ = [
    "IMPAIRMENT_CLASSES",
    "JITTER_READINGS",
    "QUEUE_REFERENCE_LATENCY_MS",
    "STRUCTURE_DEFAULTS",
    "ImpairmentClass",
    "LinkModel",
    "impairment_class",
]

#: How a class's jitter may be read [TRC-022]: as the standard deviation of a
#: Gamma variate with the class mean, or as the half-width of a uniform
#: variate centred on it.
JITTER_READINGS = ("sd", "half-width")

#: The class mean latency at which the queueing term is ``queue_ms`` unscaled:
#: the nominal class N1's 50 ms [TRC-022].
QUEUE_REFERENCE_LATENCY_MS = 50.0


@dataclass(frozen=True)
class ImpairmentClass:
    """A neighbourhood impairment class: mean one-way latency, jitter (standard
    deviation) and packet loss, as in the paper's N0..N3 [TRC-021]."""

    name: str
    mean_latency_ms: float
    jitter_ms: float
    loss: float

    def __post_init__(self) -> None:
        if self.mean_latency_ms <= 0 or self.jitter_ms < 0 or not 0 <= self.loss < 1:
            raise ValueError(f"impairment class {self.name}: latency > 0, jitter >= 0, 0 <= loss < 1")


#: The four neighbourhood impairment classes [TRC-021].
IMPAIRMENT_CLASSES: dict[str, ImpairmentClass] = {
    "N0": ImpairmentClass("N0", 20.0, 5.0, 0.005),
    "N1": ImpairmentClass("N1", 50.0, 15.0, 0.01),
    "N2": ImpairmentClass("N2", 120.0, 30.0, 0.03),
    "N3": ImpairmentClass("N3", 250.0, 50.0, 0.06),
}


def impairment_class(name: str) -> ImpairmentClass:
    """The impairment class called ``name`` (N0..N3, case-insensitive)."""
    try:
        return IMPAIRMENT_CLASSES[name.upper()]
    except KeyError:
        raise ValueError(f"unknown impairment class {name!r}; expected one of {', '.join(IMPAIRMENT_CLASSES)}") from None


@dataclass(frozen=True)
class LinkModel:
    """Every parameter of the link model (see the module docstring)."""

    impairment: ImpairmentClass = field(default_factory=lambda: IMPAIRMENT_CLASSES["N0"])
    #: effective neighbourhood range: distance at which p_range is 1/2
    range_m: float = 1000.0
    #: width of the logistic range edge
    edge_width_m: float = 80.0
    #: nothing is received beyond max_range_factor * range_m
    max_range_factor: float = 1.5
    #: density (veh/km²) at which channel congestion halves reception
    congestion_half_density: float = 230.0
    #: steepness of the congestion term
    congestion_exponent: float = 2.5
    #: queueing delay at saturation (mean, ms)
    queue_max_ms: float = 30.0
    #: density scale (veh/km²) of the queueing term
    queue_scale_density: float = 100.0
    #: no frame arrives sooner than this after it was sent
    min_latency_ms: float = 0.5
    # -- structure parameters [TRC-024]; the defaults are the original model --
    #: how the class jitter is read: "sd" (standard deviation of a Gamma
    #: variate) or "half-width" (of a uniform variate centred on the class mean)
    jitter_reading: str = "sd"
    #: Gamma shape of the queueing delay; 1 is the exponential, larger is narrower
    queue_shape: float = 1.0
    #: the queueing delay scales with (class mean / 50 ms) ** queue_class_exponent
    queue_class_exponent: float = 0.0
    #: density-independent loss of the link itself, on top of the class loss
    floor_loss: float = 0.0

    def __post_init__(self) -> None:
        if not 100.0 <= self.range_m <= 10_000.0:
            raise ValueError("range_m must be within 100..10000 m")
        if self.edge_width_m <= 0 or self.max_range_factor < 1:
            raise ValueError("edge_width_m must be > 0 and max_range_factor >= 1")
        if self.congestion_half_density <= 0 or self.congestion_exponent <= 0:
            raise ValueError("congestion parameters must be > 0")
        if self.queue_max_ms < 0 or self.queue_scale_density <= 0 or self.min_latency_ms < 0:
            raise ValueError("queueing parameters must be >= 0 (scale > 0)")
        if self.jitter_reading not in JITTER_READINGS:
            raise ValueError(f"jitter_reading must be one of {', '.join(JITTER_READINGS)}")
        if not 0.05 <= self.queue_shape <= 1000.0:
            raise ValueError("queue_shape must be within 0.05..1000")
        if not -3.0 <= self.queue_class_exponent <= 3.0:
            raise ValueError("queue_class_exponent must be within -3..3")
        if not 0.0 <= self.floor_loss < 1.0:
            raise ValueError("floor_loss must be within 0..1 (1 excluded)")

    # -- the model ---------------------------------------------------------------

    @property
    def max_range_m(self) -> float:
        return self.range_m * self.max_range_factor

    def range_probability(self, distance_m: float) -> float:
        """p_range(d): the distance term alone."""
        if distance_m > self.max_range_m:
            return 0.0
        x = (distance_m - self.range_m) / self.edge_width_m
        if x > 50:
            return 0.0
        return 1.0 / (1.0 + math.exp(x))

    def congestion_probability(self, density: float) -> float:
        """p_congestion(rho): the channel-load term alone."""
        return 1.0 / (1.0 + (max(density, 0.0) / self.congestion_half_density) ** self.congestion_exponent)

    def reception_probability(self, distance_m: float, density: float) -> float:
        """The probability that a frame sent ``distance_m`` away is received [TRC-020]."""
        return (
            (1.0 - self.impairment.loss)
            * (1.0 - self.floor_loss)
            * self.range_probability(distance_m)
            * self.congestion_probability(density)
        )

    @property
    def class_queue_factor(self) -> float:
        """How much the impairment class scales the queueing delay:
        (class mean / 50 ms) ** queue_class_exponent, 1 at the default [TRC-022]."""
        return (self.impairment.mean_latency_ms / QUEUE_REFERENCE_LATENCY_MS) ** self.queue_class_exponent

    def queue_ms(self, density: float) -> float:
        """Mean queueing delay at ``density`` for this model's impairment class [TRC-022]."""
        q = self.queue_max_ms * (1.0 - math.exp(-max(density, 0.0) / self.queue_scale_density))
        return q * self.class_queue_factor

    def mean_latency_ms(self, density: float) -> float:
        """Expected one-way latency at ``density`` (class mean + queueing)."""
        return max(self.impairment.mean_latency_ms, self.min_latency_ms) + self.queue_ms(density)

    def latency_sd_ms(self, density: float) -> float:
        """Standard deviation of the one-way latency at ``density`` (before the
        ``min_latency_ms`` floor): the class jitter as read, and the queue's
        mean / sqrt(queue_shape)."""
        jitter = self.impairment.jitter_ms
        base_var = jitter**2 if self.jitter_reading == "sd" else jitter**2 / 3.0
        q = self.queue_ms(density)
        return math.sqrt(base_var + q * q / self.queue_shape)

    def sample_latency_ms(self, rng: random.Random, density: float, queue_factor: float = 1.0) -> float:
        """One latency draw (ms) [TRC-022]; ``queue_factor`` scales the mean
        queueing delay (a priority class's, [CNG-061]; 1 draws as before)."""
        mean, jitter = self.impairment.mean_latency_ms, self.impairment.jitter_ms
        if jitter > 0:
            if self.jitter_reading == "sd":
                shape = (mean / jitter) ** 2
                base = rng.gammavariate(shape, mean / shape)
            else:  # "half-width"
                base = mean + jitter * (2.0 * rng.random() - 1.0)
        else:
            base = mean
        q = self.queue_ms(density)
        if queue_factor != 1.0:
            q *= queue_factor
        if q > 0:
            if self.queue_shape == 1.0:
                base += rng.expovariate(1.0 / q)  # the original draw, kept exactly
            else:
                base += rng.gammavariate(self.queue_shape, q / self.queue_shape)
        return max(base, self.min_latency_ms)

    # -- (de)serialisation -------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """Every parameter, except a structure parameter at its default
        (so a default model's ``link`` metadata is what it always was) [TRC-024]."""
        data = asdict(self)
        for name, default in STRUCTURE_DEFAULTS.items():
            if data[name] == default:
                del data[name]
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LinkModel:
        values = dict(data)
        imp = values.pop("impairment", None)
        model = cls(**values)
        if imp is not None:
            model = replace(model, impairment=ImpairmentClass(**imp))
        return model


#: The structure parameters and their defaults (the model as first
#: specified); an absent one reads as its default [TRC-024].
STRUCTURE_DEFAULTS: dict[str, Any] = {
    name: LinkModel.__dataclass_fields__[name].default
    for name in ("jitter_reading", "queue_shape", "queue_class_exponent", "floor_loss")
}
