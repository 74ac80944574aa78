"""Scripted operator motions: the paper's static cases (Fig. 12, 13, 15) and its dynamic one (Fig. 17).

A scenario is the robot's move (start, goal [m]) and the operator's head and wrists as a
function of time [s] since the scenario clock started. Between key poses the hands move
with a smoothstep at human speed, so the service sees the track as the sensors would. A
key pose of ``None`` is an empty cell: the operator is out from that key's time on, and
comes back at once at the next key's pose (the tracker reports ``present: false`` meanwhile).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from service.layout import CellLayout

from .conveyor import BeltLayout
from .station import Station, operator_of
from .task import Task

Vec3 = tuple[float, float, float]
Pose = dict[str, Vec3]


def _v3(x: object) -> Vec3:
    a = np.asarray(x, dtype=float).reshape(3)
    return (float(a[0]), float(a[1]), float(a[2]))


@dataclass(frozen=True)
class Scenario:
    """Robot task and operator key poses: ``keys`` is a list of (time [s], pose), times increasing.

    The task is one move from ``start`` to ``goal`` at ``move_at``, unless ``goals`` are given:
    then they are visited in turn, dwelling ``dwell`` at each, until ``duration``.
    """

    name: str
    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    keys: tuple[tuple[float, Pose | None], ...]
    move_at: float = 0.5  # scenario time at which the move is commanded [s]
    transition: float = 0.6  # time a hand takes from one key pose to the next [s]
    duration: float = 20.0  # the scenario ends at the latest here [s]
    walk: bool = False  # constant speed between key poses (a walk) instead of a smoothstep (a reach)
    transitions: tuple[float, ...] | None = None  # per key: the time to move into it [s] (default ``transition``)
    goals: tuple[Vec3, ...] = field(default=())  # a cyclic task's goals [m]
    dwell: float = 0.0  # ... and the dwell at each [s]
    order: str = "fixed"  # ... in the order written, or "any"
    station: Station | None = None  # the operator's station it was drawn from, if any
    belt: BeltLayout | None = None  # a conveyor the PLC drives, and the slots its parts are placed in (pick and place)
    layout: CellLayout | None = None  # the cell it is laid out in (None: the shipped cell)

    @property
    def task(self) -> Task:
        """The robot's task in this scenario (its points in its layout's box)."""
        if not self.goals and self.layout is None:
            return Task.single(self.start, self.goal, self.move_at)
        goals = list(self.goals) or [self.goal]
        return Task.model_validate({"start": self.start, "goals": [{"at": g} for g in goals], "dwell": self.dwell,
                                    "repeats": None if self.goals else 1, "first_move_at": self.move_at,
                                    "move_timeout": 25.0 if self.goals else 40.0,
                                    "duration": self.duration if self.goals else None, "order": self.order},
                                   context={"layout": self.layout})

    def human_at(self, t: float) -> Pose | None:
        """Head and wrists [m] at scenario time ``t`` [s]; None while nobody is in the cell."""
        keys = self.keys
        if t <= keys[0][0]:
            return _copy(keys[0][1])
        for i, ((_t0, p0), (t1, p1)) in enumerate(zip(keys[:-1], keys[1:], strict=True)):
            if t < t1:
                if p0 is None or p1 is None:
                    return _copy(p0)  # out of the cell, or entering at the next key
                # hold p0, then move to p1 during the last ``transition`` seconds before t1
                span = self.transition if self.transitions is None else self.transitions[i + 1]
                s = float(np.clip((t - (t1 - span)) / span, 0.0, 1.0))
                if not self.walk:
                    s = s * s * (3 - 2 * s)
                return {k: _v3((1 - s) * np.array(p0[k]) + s * np.array(p1[k])) for k in p0}
        return _copy(keys[-1][1])


def _copy(pose: Pose | None) -> Pose | None:
    return None if pose is None else dict(pose)


# The operator stands at the cell's y+ side, hands resting on their own bench beside it.
_HEAD = (0.22, 0.85, 0.62)
_REST_LEFT = (0.3, 0.8, 0.2)
_REST_RIGHT = (0.05, 0.78, 0.12)

def _shifted(pose: Pose, dy: float) -> Pose:
    return {k: (v[0], v[1] + dy, v[2]) for k, v in pose.items()}


FIG17 = Scenario(
    "fig17",
    start=(0.1, 0.1, 0.5),
    goal=(0.5, 0.4, 0.3),
    keys=(
        (0.0, {"head": _HEAD, "left_wrist": _REST_LEFT, "right_wrist": _REST_RIGHT}),
        # first: the left hand reaches under the path ahead of the tool (the arm comes from above)
        (1.2, {"head": _HEAD, "left_wrist": (0.27, 0.24, 0.28), "right_wrist": _REST_RIGHT}),
        # second: the right hand comes in further along, the left one withdraws
        (3.0, {"head": _HEAD, "left_wrist": _REST_LEFT, "right_wrist": (0.35, 0.3, 0.2)}),
        # last: the task done, the operator steps back from the cell, 0.2 m; at the goal the arm's separation from
        # them is then 0.42 m, S_p(0) + 0.09 m at the T_r measured in containers (0.115 s; 0.035 s on the host)
        (6.0, _shifted({"head": _HEAD, "left_wrist": _REST_LEFT, "right_wrist": _REST_RIGHT}, 0.2)),
        (20.0, _shifted({"head": _HEAD, "left_wrist": _REST_LEFT, "right_wrist": _REST_RIGHT}, 0.2)),
    ),
)

# Static cases: the operator holds still (Fig. 12: one waypoint, Fig. 13: two hands in the way of a
# higher goal); Fig. 15: the hand withdraws during the move, so the trajectory recomputed from the
# present point no longer goes through the waypoint.
FIG12 = Scenario(
    "fig12", start=(0.1, 0.1, 0.5), goal=(0.5, 0.4, 0.3),
    keys=((0.0, {"head": _HEAD, "left_wrist": (0.27, 0.24, 0.27), "right_wrist": _REST_RIGHT}),),
)
FIG13 = Scenario(
    "fig13", start=(0.1, 0.1, 0.5), goal=(0.5, 0.4, 0.4),
    keys=((0.0, {"head": _HEAD, "left_wrist": (0.24, 0.2, 0.32), "right_wrist": (0.4, 0.3, 0.22)}),),
)
FIG15 = Scenario(
    "fig15", start=(0.1, 0.1, 0.5), goal=(0.5, 0.4, 0.3),
    keys=(
        (0.0, {"head": _HEAD, "left_wrist": (0.27, 0.24, 0.3), "right_wrist": _REST_RIGHT}),
        (1.3, {"head": _HEAD, "left_wrist": _REST_LEFT, "right_wrist": _REST_RIGHT}),
        (20.0, {"head": _HEAD, "left_wrist": _REST_LEFT, "right_wrist": _REST_RIGHT}),
    ),
)



# ISO/TS 15066 check: the operator walks straight at the moving arm at the ISO 13855 speed of
# 1.6 m/s from outside the cell, stops with the fingertips a few centimetres beside the arm's path
# (y = 0.12 m; the hands point on along the forearms, 0.205 m past the wrists), and walks away again.
APPROACH_SPEED = 1.6  # [m/s]
APPROACH_DISTANCE = 1.0  # [m]
_INSIDE: Pose = {"head": (0.25, 0.8, 0.62), "left_wrist": (0.28, 0.5, 0.42), "right_wrist": (0.2, 0.5, 0.3)}
_OUTSIDE = _shifted(_INSIDE, APPROACH_DISTANCE)
_WALK = APPROACH_DISTANCE / APPROACH_SPEED
APPROACH = Scenario(
    "approach", start=(0.05, 0.12, 0.35), goal=(0.45, 0.12, 0.35),
    keys=((0.0, _OUTSIDE), (0.9, _OUTSIDE), (0.9 + _WALK, _INSIDE), (3.5, _INSIDE), (3.5 + _WALK, _OUTSIDE),
          (20.0, _OUTSIDE)),
    transition=_WALK, walk=True, move_at=0.2,  # up to speed well before the operator sets off at 0.9 s
)



def random_operator(name: str, seed: int, duration: float) -> Scenario:
    """An operator who works at random for ``duration`` [s], repeatable by ``seed``.

    Every 1.5 to 4 s each hand rests on the bench or, one time in three, reaches to a random
    point of the operator's half of the cell (y from 0.3 m), in 0.6 s (peak hand speed under
    2 m/s). The arm shares that half and has the other to itself.
    """
    rng = np.random.default_rng(seed)
    lo, hi = np.array([0.05, 0.3, 0.1]), np.array([0.45, 0.45, 0.4])
    rest = {"left_wrist": _REST_LEFT, "right_wrist": _REST_RIGHT}
    pose: Pose = {"head": _HEAD, **rest}
    keys: list[tuple[float, Pose]] = [(0.0, pose)]
    t = 0.0
    while t < duration:
        t += float(rng.uniform(1.5, 4.0))
        pose = {"head": _v3(np.array(_HEAD) + rng.uniform(-0.03, 0.03, 3))}
        for hand in ("left_wrist", "right_wrist"):
            reach = rng.random() < 1 / 3
            pose[hand] = _v3(rng.uniform(lo, hi)) if reach else rest[hand]
        keys.append((t, pose))
    return Scenario(name, start=(0.1, 0.1, 0.5), goal=(0.4, 0.3, 0.3), keys=tuple(keys), duration=duration)


# The collaborative task (issue 9): an operator at an assembly bench on one side of the cell rests and
# reaches into the half of the cell nearest the bench; the arm visits goals in both halves in turn.
# Laid out here with the bench on the cell's y+ side; ``SIDES`` maps the layout to the other sides.
SIDES = {
    "y+": lambda p: (p[0], p[1], p[2]),  # the bench beyond y = 0.55, facing the arm's base
    "x+": lambda p: (p[1], p[0], p[2]),  # the bench beyond x = 0.55, beside the arm
    "x-": lambda p: (0.6 - p[1], p[0], p[2]),  # the bench beyond x = 0.05, on the arm's other side
}
COLLAB_SECONDS = 90.0  # the task runs this long [s]
COLLAB_DWELL = 0.5  # at each goal [s]
# Two goals in the robot's own half (y 0.12 m), two in the operator's (y 0.34 to 0.35 m), visited alternately.
# The operator's are 0.28 to 0.29 m (the whole arm) from the envelope of the operator at rest, hands on the
# bench: nearer, under the ISO 13855 speeds, the monitor does not let the arm move there even with the
# operator at rest (S_p at the creep speed, 0.03 m/s, and the update band: about 0.2 m).
_COLLAB_GOALS: tuple[Vec3, ...] = ((0.1, 0.12, 0.3), (0.45, 0.35, 0.4), (0.45, 0.12, 0.45), (0.15, 0.34, 0.4))
_SHARED_LO, _SHARED_HI = np.array([0.05, 0.3, 0.1]), np.array([0.5, 0.48, 0.4])  # where the hands work [m]
HAND_PEAK_SPEED = (1.0, 1.9)  # a reach's peak hand speed is drawn from this range [m/s]
HAND_PEAK_ACCELERATION = 10.0  # ... and its peak acceleration is at most this (the service's a_h) [m/s^2]


def bench_operator(seed: int, duration: float, side: str = "y+") -> tuple[tuple[tuple[float, Pose], ...],
                                                                            tuple[float, ...]]:
    """Key poses and transition times of an operator working at a bench, repeatable by ``seed``.

    The operator rests (1 to 4 s), then reaches with the left hand, the right or both into the
    shared half of the cell, works there (0.5 to 2.5 s, moving the hand a few centimetres once),
    and returns. Each reach is a smoothstep whose peak hand speed is drawn from
    ``HAND_PEAK_SPEED`` (under 2 m/s), its peak acceleration at most ``HAND_PEAK_ACCELERATION``;
    the head sways and leans in by a few centimetres.
    """
    rng = np.random.default_rng(seed)
    to_cell = SIDES[side]
    rest = {"left_wrist": np.array(_REST_LEFT), "right_wrist": np.array(_REST_RIGHT)}
    head = np.array(_HEAD)
    keys: list[tuple[float, Pose]] = []
    spans: list[float] = []
    pose = {"head": head, **rest}

    def add(t: float, new: dict[str, np.ndarray]) -> float:
        d = max(float(np.linalg.norm(new[k] - pose[k])) for k in new)
        # a smoothstep over ``span`` peaks at 1.5 d / span in speed and 6 d / span^2 in acceleration
        span = max(1.5 * d / float(rng.uniform(*HAND_PEAK_SPEED)), float(np.sqrt(6 * d / HAND_PEAK_ACCELERATION)),
                   0.25)
        t += span
        keys.append((t, {k: _v3(to_cell(v)) for k, v in new.items()}))
        spans.append(span)
        pose.update(new)
        return t

    keys.append((0.0, {k: _v3(to_cell(v)) for k, v in pose.items()}))
    spans.append(0.25)
    t = 0.0
    while t < duration:
        t = add(t + float(rng.uniform(1.0, 4.0)), {"head": head + rng.uniform(-0.02, 0.02, 3), **rest})
        hands = [("left_wrist",), ("right_wrist",), ("left_wrist", "right_wrist")][int(rng.choice(3, p=[.45, .35, .2]))]
        reach = {h: rng.uniform(_SHARED_LO, _SHARED_HI) for h in hands}
        lean = head + np.array([0.0, -rng.uniform(0.0, 0.08), -rng.uniform(0.0, 0.04)])
        t = add(t, {"head": lean, **rest, **reach})
        work = float(rng.uniform(0.5, 2.5))
        nudge = {h: np.clip(p + rng.uniform(-0.05, 0.05, 3), _SHARED_LO, _SHARED_HI) for h, p in reach.items()}
        t = add(t + work / 2, {"head": lean, **rest, **nudge})
        t = add(t + work / 2, {"head": head, **rest})
    return tuple(keys), tuple(spans)


def collab(seed: int = 1, side: str = "y+", duration: float = COLLAB_SECONDS, name: str | None = None) -> Scenario:
    """The collaborative task with the bench on ``side``, the operator drawn with ``seed``."""
    to_cell = SIDES[side]
    keys, spans = bench_operator(seed, duration + 10.0, side)
    return Scenario(name or f"collab-{side}-{seed}", start=_v3(to_cell((0.1, 0.1, 0.5))),
                    goal=_v3(to_cell(_COLLAB_GOALS[0])), keys=keys, transitions=spans, duration=duration,
                    goals=tuple(_v3(to_cell(g)) for g in _COLLAB_GOALS), dwell=COLLAB_DWELL, move_at=1.0)


COLLAB = collab(name="collab")


# Production (issue 34): the operator at his own bench beside the cell, a shared fixture at the cell's edge nearest
# him, the robot's own work (feeders, storage) in the rest of the cell. Laid out with the bench on the y+ side.
# The bench: the operator at rest (wrists at y 1.0 m) is 0.50 m and more from the arm at every feeder goal, beyond
# S_p at the speed cap (0.45 m at T_r 0.05 s), and 0.33 m from it at the fixture's goals (slowed to about 0.15 m/s).
PRODUCTION_SECONDS = COLLAB_SECONDS
_BENCH_HEAD = (0.3, 1.2, 0.62)
_BENCH_LEFT, _BENCH_RIGHT = (0.42, 1.0, 0.2), (0.18, 1.0, 0.2)
_FIXTURE = ((0.18, 0.47, 0.08), (0.42, 0.53, 0.16))  # the fixture's box, at the cell's y+ edge [m]
_LEAN = (0.0, -0.12, -0.05)  # the head while a hand is in the fixture [m]
# Written as a cobot program would run them: a feeder, then a slot of the fixture, and so on.
_PRODUCTION_GOALS: tuple[Vec3, ...] = (
    (0.1, 0.1, 0.15), (0.2, 0.42, 0.22), (0.5, 0.1, 0.15), (0.3, 0.44, 0.2), (0.1, 0.25, 0.4), (0.4, 0.42, 0.22),
    (0.5, 0.25, 0.4), (0.3, 0.12, 0.45), (0.3, 0.22, 0.15))
PRODUCTION_START: Vec3 = (0.3, 0.2, 0.35)


def production_station(seed: int = 1, side: str = "y+", duration: float = PRODUCTION_SECONDS + 10.0) -> Station:
    """The built-in station with the bench on ``side``, the operator's timing drawn with ``seed``."""
    to_cell = SIDES[side]
    lo, hi = (np.array(to_cell(c)) for c in _FIXTURE)
    lean = np.array(to_cell(np.array(_LEAN) + np.array([0.3, 0.3, 0.0]))) - np.array(to_cell((0.3, 0.3, 0.0)))
    return Station(seed=seed, duration=duration, head=_v3(to_cell(_BENCH_HEAD)), left_rest=_v3(to_cell(_BENCH_LEFT)),
                   right_rest=_v3(to_cell(_BENCH_RIGHT)), fixture_lower=_v3(np.minimum(lo, hi)),
                   fixture_upper=_v3(np.maximum(lo, hi)), lean=_v3(lean))


def production(seed: int = 1, side: str = "y+", duration: float = PRODUCTION_SECONDS, order: str = "any",
               name: str | None = None, station: Station | None = None) -> Scenario:
    """The production scenario with the bench on ``side``, drawn with ``seed`` (or at ``station``), in ``order``."""
    to_cell = SIDES[side]
    st = station if station is not None else production_station(seed, side, duration + 10.0)
    keys, spans = operator_of(st)
    return Scenario(name or f"production-{side}-{seed}", start=_v3(to_cell(PRODUCTION_START)),
                    goal=_v3(to_cell(_PRODUCTION_GOALS[0])), keys=keys, transitions=spans, duration=duration,
                    goals=tuple(_v3(to_cell(g)) for g in _PRODUCTION_GOALS), dwell=COLLAB_DWELL, move_at=1.0,
                    order=order, station=st)


PRODUCTION = production(name="production")

# Production in another cell (issue 37): the operator at the layout's [station], reaching into its first fixture;
# the robot's work laid out as the shipped cell's is, from the layout: three goals above the fixture, pulled
# FIXTURE_INSET into the cell and FIXTURE_RISE above its top, and six feeders and stores at the reachable cell
# centres farthest from the operator's bench (at least FEEDER_SPACING apart, FEEDER_FROM_BASE from the arm's base, at
# working heights), written feeder, fixture, feeder, ...
FIXTURE_INSET, FIXTURE_RISE = 0.07, 0.05  # [m]
FEEDER_SPACING = 0.2  # [m]
FEEDER_FROM_BASE = 0.45  # a feeder's least distance from the arm's base across the floor: no move folds it over it [m]
FEEDERS = 6
LAYOUT_LEAN = 0.12  # the head towards the fixture while a hand is in it [m]


def layout_station(layout: CellLayout, seed: int = 1, duration: float = PRODUCTION_SECONDS + 10.0) -> Station:
    """The station of ``layout`` (its [station] and first fixture), timed as the built-in one, by ``seed``."""
    if layout.station is None or not layout.fixtures:
        raise ValueError("the layout needs a [station] and a [[fixtures]] entry for a production scenario")
    f, st = layout.fixtures[0], layout.station
    centre = (np.array(f.lower) + np.array(f.upper)) / 2.0
    towards = centre - np.array(st.head)
    towards[2] = 0.0
    lean = LAYOUT_LEAN * towards / max(float(np.linalg.norm(towards)), 1e-9) + np.array([0.0, 0.0, -0.05])
    return Station.model_validate({"seed": seed, "duration": duration, "head": st.head, "left_rest": st.left_rest,
                                   "right_rest": st.right_rest, "fixture_lower": f.lower, "fixture_upper": f.upper,
                                   "lean": _v3(lean)}, context={"layout": layout})


def layout_production_goals(layout: CellLayout) -> tuple[Vec3, tuple[Vec3, ...]]:
    """The start and the nine goals of a layout's production task [m] (see ``layout_station``)."""
    from service.core.arm import reach_shortfall

    assert layout.station is not None and layout.fixtures
    f, st = layout.fixtures[0], layout.station
    lo, hi = np.array(f.lower), np.array(f.upper)
    centre, half = (lo + hi) / 2.0, (hi - lo) / 2.0
    box_centre = (layout.box_lo + layout.box_hi) / 2.0
    long_axis = 0 if half[0] >= half[1] else 1
    short_axis = 1 - long_axis
    inward = np.zeros(3)
    inward[short_axis] = np.sign(box_centre[short_axis] - centre[short_axis]) or 1.0
    fixture = []
    for t in (-0.6, 0.0, 0.6):
        g = centre + inward * (half[short_axis] + FIXTURE_INSET)
        g[long_axis] += t * half[long_axis]
        g[2] = hi[2] + FIXTURE_RISE
        fixture.append(np.clip(g, layout.box_lo, layout.box_hi))
    grid = layout.grid
    rests = (np.array(st.left_rest) + np.array(st.right_rest)) / 2.0
    base = np.array(layout.robot.base)
    free = [c for k, c in enumerate(grid.centres) if not grid.blocked_mask[k] and reach_shortfall(c) <= 0.0
            and 0.15 <= c[2] <= 0.45 and float(np.linalg.norm((c - base)[:2])) >= FEEDER_FROM_BASE
            and np.min(np.linalg.norm(np.array(fixture) - c, axis=1)) >= FEEDER_SPACING]
    free.sort(key=lambda c: -float(np.linalg.norm((c - rests)[:2])))
    feeders: list[np.ndarray] = []
    for c in free:
        if all(float(np.linalg.norm(c - q)) >= FEEDER_SPACING for q in feeders):
            feeders.append(c)
        if len(feeders) == FEEDERS:
            break
    goals = []
    for k in range(FEEDERS):
        goals.append(feeders[k])
        if k < len(fixture):
            goals.append(fixture[k])
    reachable = [c for k, c in enumerate(grid.centres) if not grid.blocked_mask[k]]
    start = min(reachable, key=lambda c: float(np.linalg.norm(c - box_centre)))
    return _v3(np.round(start, 4)), tuple(_v3(np.round(g, 4)) for g in goals)


def layout_production(layout: CellLayout, seed: int = 1, duration: float = PRODUCTION_SECONDS, order: str = "any",
                      name: str = "production") -> Scenario:
    """The production scenario of ``layout``: its operator at its station, drawn with ``seed``; in ``order``."""
    st = layout_station(layout, seed, duration + 10.0)
    keys, spans = operator_of(st)
    start, goals = layout_production_goals(layout)
    return Scenario(name, start=start, goal=goals[0], keys=keys, transitions=spans, duration=duration, goals=goals,
                    dwell=COLLAB_DWELL, move_at=1.0, order=order, station=st, layout=layout)


# Production with parts (issue 35): the same operator, station and fixture; the FMS's conveyor brings parts along the
# cell's y- edge to a pick station, faster than the arm takes them, and the arm places each in a slot of the shared
# fixture (the operator takes it from there) or in storage at the x- edge. The pick station keeps the flange's room
# from the queue behind it (0.16 m apart); a placed part stands until taken, 8 s later.
_BELT = ((0.05, 0.12, 0.08), (0.45, 0.12, 0.08))  # entry and pick station: the parts' centres [m]
_SLOTS: tuple[Vec3, ...] = ((0.22, 0.5, 0.2), (0.3, 0.5, 0.2), (0.38, 0.5, 0.2),  # on the fixture (top 0.16 m)
                            (0.08, 0.3, 0.16), (0.08, 0.4, 0.16))  # storage


def production_parts(seed: int = 1, side: str = "y+", duration: float = PRODUCTION_SECONDS,
                     name: str | None = None) -> Scenario:
    """The production operator with the conveyor and pick and place (the bench on ``side``, drawn with ``seed``)."""
    to_cell = SIDES[side]
    base = production(seed, side, duration)
    belt = BeltLayout(entry=_v3(to_cell(_BELT[0])), pick=_v3(to_cell(_BELT[1])), speed=0.1, period=4.0, spacing=0.16,
                      part_size=(0.04, 0.04, 0.04), capacity=3, placed_kept=8.0,
                      slots=tuple(_v3(to_cell(s)) for s in _SLOTS))
    return Scenario(name or f"production-parts-{side}-{seed}", start=base.start, goal=belt.slots[0], keys=base.keys,
                    transitions=base.transitions, duration=duration, goals=belt.slots, move_at=1.0, order="any",
                    station=base.station, belt=belt)


PRODUCTION_PARTS = production_parts(name="production-parts")


# Nobody in the cell: the tracker reports an empty cell (present: false) all along.
EMPTY = Scenario("empty", start=(0.1, 0.1, 0.5), goal=(0.5, 0.4, 0.3), keys=((0.0, None),))

SOAK_SECONDS = 660.0  # ten minutes of moves after a minute of warm-up [s]
SOAK = random_operator("soak", seed=7, duration=SOAK_SECONDS)

SCENARIOS = {s.name: s for s in (FIG17, FIG12, FIG13, FIG15, APPROACH, EMPTY, SOAK, COLLAB, PRODUCTION,
                                  PRODUCTION_PARTS)}
