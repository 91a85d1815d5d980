"""How curriculum difficulty d in [0, 1] sets each terrain's critical dimension (linear in d).

The one table of terrain ranges. At d = 0 every terrain is easy or almost flat; at d = 1 the
parkour terrains go past the LEEPS paper's Table I (LEEPS A1 column), so the curriculum has room
above the reported skill. Anchors: anchor_facts.md section 5.

=================  ======================  ======  ======  ==========  ==========================
kind               critical dimension      d = 0   d = 1   Table I     anchor / note
=================  ======================  ======  ======  ==========  ==========================
flat               none                    0       0       --          plain ground
rough              block height [m]        0.02    0.15    --          EP 0.03+0.15d, LG 0.05+0.2d
slope              slope angle [rad]       0.0     0.45    (0.4 Fig6)  LG/EP 0.4d (rise/run)
stairs             step height [m]         0.05    0.20    --          LG 0.05+0.18d, tread 0.30
rock_jumbles       max rock height [m]     0.05    0.30    yes         no anchor; tilted boxes
stepping_stones    stone size [m]          0.60    0.18    0.20        LG 1.5(1.05-d); 20x20 cm
(stepping_stones)  stone spacing [m]       0.05    0.25    0.20        LG 0.05..0.1; Fig6 0.2
tunnel             clearance [m]           0.40    0.16    0.17        RPL crawl 0.5 -> 0.25
barrier            barrier height [m]      0.10    0.80    0.75        EP hurdle 0.1+; RPL 0.2->0.6
gap                gap width [m]           0.10    1.10    1.00        EP 0.1+0.7d, RPL 0.2->1.0
log_bridge         log width [m]           0.90    0.18    0.20        no anchor; 0.6 at d=0 failed
=================  ======================  ======  ======  ==========  ==========================

The gap lies over a pit whose depth also follows d (``PIT_DEPTH``: 0.1 m at d = 0, 1.0 m at
d = 1); the pits of the stepping stones and the log bridge are always the floor, 1 m down.

Tunnel clearance is the ceiling's underside above the ground: the A1 trunk is 0.114 m tall and
stands at ~0.3 m, a crawling A1 needs ~0.15 m. A combined course (``course.py``) uses one d for all
its obstacles.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Range:
    """A dimension that moves linearly from ``easy`` (d = 0) to ``hard`` (d = 1)."""

    name: str  # what is measured, with its unit
    easy: float  # value at d = 0
    hard: float  # value at d = 1

    def at(self, difficulty: float) -> float:
        # (1 - d) * easy + d * hard: exact at both ends (easy + (hard - easy) * 1 is not).
        return (1.0 - difficulty) * self.easy + difficulty * self.hard


RANGES: dict[str, Range] = {
    "flat": Range("none (flat)", 0.0, 0.0),
    "rough": Range("block height [m]", 0.02, 0.15),
    "slope": Range("slope angle [rad]", 0.0, 0.45),
    "stairs": Range("step height [m]", 0.05, 0.20),
    "rock_jumbles": Range("max rock height [m]", 0.05, 0.30),
    "stepping_stones": Range("stone size [m]", 0.60, 0.18),
    "tunnel": Range("clearance [m]", 0.40, 0.16),
    # 0.10 m at d = 0 from runs/teacher2 iteration 29361 (0.20 before, RPL's start; EP's hurdles
    # start at U(0.10, 0.15)). At 0.2 m the mean barrier level sat at 0.1-0.3 for 5000
    # iterations (24500-29360), and 16 episodes at d = 0 (iteration 28209) ended 7 by trunk
    # contact and 5 by tilt, the robots running into the wall at 1.5-2.0 m/s: level 0 gave the
    # curriculum no foothold.
    "barrier": Range("barrier height [m]", 0.10, 0.80),
    "gap": Range("gap width [m]", 0.10, 1.10),
    # 0.6 m at d = 0 (the proposal) held no teacher episode in 2.3M samples: a robot started
    # up to 0.2 m and 0.3 rad off the centre line walked off its sides.
    "log_bridge": Range("log width [m]", 0.90, 0.18),
}
STONE_SPACING = Range("stone spacing [m]", 0.05, 0.25)  # the stepping stones' second dimension
# How far the pit under a gap drops below the ground (EP: U(0.2, 1.0) m; RPL leap 0.4-0.8 m). At
# full depth the pit bottom is the tile's floor (heightmap.FLOOR_Z). With a 1 m pit at every
# level the mean gap level had stayed near 1 (gaps of 0.10-0.21 m): a foot that slipped into the
# gap could not be lifted out (iteration 18100, 16 episodes at d = 0.2, a 0.3 m gap: 62% ended
# by trunk contact). With this depth the mean gap level rose from 0.42 to 1.22 over iterations
# 18267-19600. The stepping stones keep the 1 m pit: over a 0.2 m one their 5 cm slots became
# traps (training success on stones 0.23-0.27 before, 0.00-0.03 after; the robots wedged with
# a leg in a slot, base 0.16-0.2 m up).
# From runs/teacher2 iteration 29361 0.1 m at d = 0 (0.2 before): with 0.2 the mean gap level
# fell from 0.8 to 0.4 over iterations 24500-29360, and at d = 0 (16 episodes, iteration 28209)
# 6 of the 16 ended 0.55-0.62 of the way along with the base down at 0.15-0.19 m (0.29 when
# standing): a foot in the 0.1 m gap, 0.2 m down, that the robot could not lift out.
PIT_DEPTH = Range("pit depth [m]", 0.1, 1.0)


def check_difficulty(difficulty: float) -> float:
    """Returns difficulty as a float; ValueError outside [0, 1] (or NaN)."""
    d = float(difficulty)
    if not 0.0 <= d <= 1.0:
        raise ValueError(f"difficulty must lie in [0, 1], got {difficulty!r}")
    return d
