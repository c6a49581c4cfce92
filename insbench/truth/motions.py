"""Named ship motions: the post-alignment manoeuvres of the paper's Table 4.

Readings of the paper's wording (until the scenario files of a later issue say
more): row 3 turns 90 deg at 13 deg/s every 2 h (clockwise, after 2 h of
holding); rows 5 and 6 swing +-30 deg about the base course with a triangle
wave of 30 deg per 2 h (period 8 h); row 6 adds a steady 360 deg/48 h turn;
rows 4 and 6 turn counter-clockwise (to port; the paper gives no sense, and
the sense matters, see scenarios/table4/row4_*.yaml); row 7 turns 180 deg at a
constant rate during the first hour; row 2 ("navigate at
180 deg") turns 180 deg at 13 deg/s, like row 3, as soon as navigation starts.  The sea-state
case (roll 5 deg/10 s, pitch 2 deg/7 s, heave 1 m/8 s) is not in the paper.
"""

import dataclasses
import math

from insbench import units as u
from insbench.truth import trajectory


def table4_motions(lat=36.0 * u.DEG, lon=0.0):
    """Dict name -> MotionProfile for the Table 4 manoeuvres and a sea-state case."""
    kn10 = 10 * u.KNOT
    day = 86400.0
    swing = trajectory.Swing(30 * u.DEG, 8 * 3600.0, day)
    return {
        "stationary": trajectory.MotionProfile(lat=lat, lon=lon),
        "heading180": trajectory.MotionProfile(lat=lat, lon=lon, heading_segments=(
            trajectory.TurnBy(math.pi, 13 * u.DEG),)),
        "turn90_every_2h": trajectory.MotionProfile(lat=lat, lon=lon, heading_segments=(
            trajectory.Repeat((trajectory.Hold(7200.0), trajectory.TurnBy(90 * u.DEG, 13 * u.DEG)), 12),)),
        "10kn_360deg_per_24h": trajectory.MotionProfile(lat=lat, lon=lon, speed=kn10, heading_segments=(
            trajectory.Turn(-2 * math.pi / day, day),)),
        "10kn_swing_30deg": trajectory.MotionProfile(lat=lat, lon=lon, speed=kn10, heading_segments=(swing,)),
        "10kn_360deg_per_48h_with_swing": trajectory.MotionProfile(
            lat=lat, lon=lon, speed=kn10,
            heading_segments=(trajectory.Swing(30 * u.DEG, 8 * 3600.0, day, drift_rate=-math.pi / day),)),
        "10kn_180deg_in_1h": trajectory.MotionProfile(lat=lat, lon=lon, speed=kn10, heading_segments=(
            trajectory.TurnBy(math.pi, math.pi / 3600.0),)),
        "10kn_sea_state": trajectory.MotionProfile(
            lat=lat, lon=lon, speed=kn10, heading=40 * u.DEG,
            sea=trajectory.SeaState(roll=(trajectory.Sinusoid(5 * u.DEG, 10.0),),
                            pitch=(trajectory.Sinusoid(2 * u.DEG, 7.0, 0.3),),
                            heave=(trajectory.Sinusoid(1.0, 8.0),))),
    }


def after_alignment(profile: trajectory.MotionProfile, align_s):
    """The profile with an alignment phase of ``align_s`` [s] in front: the heading (and
    the speed) of the profile's start are held while aligning, then its segments run."""
    if align_s <= 0:
        return profile
    return dataclasses.replace(
        profile,
        heading_segments=(trajectory.Hold(align_s),) + tuple(profile.heading_segments),
        speed_segments=((trajectory.Hold(align_s),) + tuple(profile.speed_segments)
                        if profile.speed_segments else ()))
