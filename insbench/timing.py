"""Timing of a run, built once: IMU interval, output decimation, alignment blocks, phases.

Phases on one time axis from t = 0: coarse window [0, coarse_s], fine alignment
(coarse_s, align_s] in updates of ``block`` IMU samples, free (or aided) navigation
(align_s, align_s + navigate_s].  Everything is counted in whole IMU samples; a duration
that is not a whole multiple of its unit is refused by :func:`whole` (the one check, one
tolerance: a relative 1e-9 of the count).
"""

from dataclasses import dataclass

#: relative tolerance of a whole multiple (of the count, at least 1e-9 absolute)
WHOLE_TOL = 1e-9


def whole(x, unit, label, unit_text=None, zero=False):
    """x / unit as a positive int (or zero, if ``zero``); ValueError "<label> = <x> s must be a
    whole number of <unit_text>" unless x is such a multiple of unit (within ``WHOLE_TOL``)."""
    k = x / unit
    n = int(round(k))
    if n < (0 if zero else 1) or abs(k - n) > WHOLE_TOL * max(1.0, abs(k)):
        raise ValueError(f"{label} = {x:g} s must be a whole number of "
                         f"{unit_text or f'{unit:g} s'}")
    return n


@dataclass(frozen=True)
class Timing:
    """A run's timing, from :meth:`from_seconds`: the durations as given [s] and their counts.

    Counts in IMU samples (dt [s] each): out_every per navigation record, coarse (the
    coarse window), block (per fine-alignment update), navigate; n_updates fine-alignment
    updates; decimate navigation records per stored epoch.
    """
    dt: float
    output_s: float
    coarse_s: float
    update_s: float
    align_s: float
    navigate_s: float
    out_every: int
    coarse: int
    block: int
    n_updates: int
    navigate: int
    decimate: int = 1

    @classmethod
    def from_seconds(cls, dt, output_s, coarse_s, update_s, align_s, navigate_s, decimation_s=None):
        """Check every duration is a whole multiple of its unit and count the samples.

        dt: IMU interval; output_s: navigation output interval; coarse_s, update_s, align_s:
        the coarse window, the fine-alignment update interval and the whole alignment
        (coarse included), from t = 0; navigate_s; decimation_s: the stored histories'
        interval (default: every output).  All [s]."""
        block = whole(update_s, dt, "alignment interval", "IMU samples")
        out_every = whole(output_s, dt, "output interval", "IMU samples")
        coarse = whole(coarse_s, update_s, "coarse window", "alignment intervals") * block
        n_align = whole(align_s, update_s, "alignment duration", "alignment intervals") * block
        if n_align % out_every:
            raise ValueError(f"alignment duration = {align_s:g} s must be a whole number of output "
                             f"intervals ({output_s:g} s)")
        decimate = 1 if decimation_s is None else whole(decimation_s, output_s, "decimation",
                                                        "output intervals")
        return cls(dt=float(dt), output_s=float(output_s), coarse_s=float(coarse_s),
                   update_s=float(update_s), align_s=float(align_s), navigate_s=float(navigate_s),
                   out_every=out_every, coarse=coarse, block=block, n_updates=(n_align - coarse) // block,
                   navigate=whole(navigate_s, dt, "navigation duration", "IMU samples", zero=True),
                   decimate=decimate)

    @classmethod
    def for_alignment(cls, config, dt, output_s, navigate_s, decimation_s=None):
        """From an ``estimation.alignment.AlignmentConfig`` (coarse, interval, duration [s])."""
        return cls.from_seconds(dt, output_s, config.coarse, config.interval, config.duration,
                                navigate_s, decimation_s)

    @property
    def align_samples(self):
        return self.coarse + self.n_updates * self.block
