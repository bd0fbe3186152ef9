"""The paper's scenarios (Sec. 4.2, docs/game.md#scenarios) and a generic random one.

A :class:`Scenario` is data: how many hunters, where every vehicle starts, and
each side's speed limit. :func:`get_scenario` builds one by name.
"""

from __future__ import annotations

from dataclasses import dataclass, field

EVADER_START = (350.0, 55.0, 65.0)

_HUNTER_STARTS = {
    "A": [(200.0, 100.0, 80.0)],
    "B": [(200.0, 100.0, 80.0), (50.0, 200.0, 80.0), (100.0, 450.0, 60.0), (450.0, 450.0, 40.0)],
    "C": [
        (200.0, 100.0, 80.0),
        (50.0, 200.0, 80.0),
        (450.0, 450.0, 40.0),
        (100.0, 450.0, 60.0),
        (100.0, 100.0, 100.0),
        (300.0, 450.0, 140.0),
    ],
}
_HUNTER_V_MAX = {"A": 2.7, "B": 2.6, "C": 2.6}


@dataclass
class Scenario:
    """Who plays and where they start.

    Attributes:
        name: ``"A"``, ``"B"``, ``"C"`` or ``"random"``.
        n_hunters: number of hunters.
        hunter_starts: ``n_hunters`` start positions (m); ``None`` for random starts.
        evader_start: the evader's start position (m).
        hunter_v_max: hunters' top speed (m/s).
        evader_v_max: the evader's top speed (m/s).
        start_jitter: half-width (m) of a uniform jitter added to every start position.
        start_scale: the hunters' start offsets from the evader's start are scaled by this
            (1: the scenario's starts; 0.3: every hunter starts at 30% of its distance; a
            start-distance curriculum, docs/training.md#curriculum, moves it to 1).
        random_margin: with random starts, hunters are placed at least this far (m)
            from every wall and from the evader's start.
    """

    name: str = "A"
    n_hunters: int = 1
    hunter_starts: list[list[float]] | None = field(
        default_factory=lambda: [list(p) for p in _HUNTER_STARTS["A"]]
    )
    evader_start: list[float] = field(default_factory=lambda: list(EVADER_START))
    hunter_v_max: float = 2.7
    evader_v_max: float = 2.5
    start_jitter: float = 0.0
    random_margin: float = 20.0
    start_scale: float = 1.0

    def __post_init__(self) -> None:
        if self.n_hunters < 1:
            raise ValueError(
                f"scenario {self.name!r}: n_hunters={self.n_hunters}, needs at least 1 hunter"
            )
        if self.hunter_starts is not None and len(self.hunter_starts) != self.n_hunters:
            raise ValueError(
                f"scenario {self.name!r}: {len(self.hunter_starts)} hunter_starts given for "
                f"n_hunters={self.n_hunters}; give one start per hunter or None for random starts"
            )
        if self.hunter_v_max <= 0 or self.evader_v_max <= 0:
            raise ValueError(
                f"scenario {self.name!r}: speeds must be > 0, got hunter_v_max="
                f"{self.hunter_v_max}, evader_v_max={self.evader_v_max}"
            )
        if self.start_jitter < 0:
            raise ValueError(f"scenario {self.name!r}: start_jitter must be >= 0")
        if not 0 < self.start_scale <= 1:
            raise ValueError(f"scenario {self.name!r}: start_scale={self.start_scale} must be "
                             "in (0, 1] (the share of each hunter's start distance kept)")
        if self.hunter_starts is not None and any(len(p) != 3 for p in self.hunter_starts):
            raise ValueError(f"scenario {self.name!r}: every hunter start needs (x, y, z)")
        if len(self.evader_start) != 3:
            raise ValueError(f"scenario {self.name!r}: evader_start needs (x, y, z)")


SCENARIOS = ("A", "B", "C", "random")


def get_scenario(name: str, n_hunters: int | None = None, **overrides) -> Scenario:
    """Build a scenario by name (case-insensitive).

    ``random`` takes ``n_hunters`` (default 4) and places them at random. Any
    :class:`Scenario` field can be overridden by keyword.
    """
    key = str(name).upper() if str(name).lower() != "random" else "random"
    if key in _HUNTER_STARTS:
        if n_hunters is not None and n_hunters != len(_HUNTER_STARTS[key]):
            raise ValueError(
                f"scenario {key} has {len(_HUNTER_STARTS[key])} hunters; n_hunters={n_hunters} "
                f"is only for scenario 'random'"
            )
        base = dict(
            name=key,
            n_hunters=len(_HUNTER_STARTS[key]),
            hunter_starts=[list(p) for p in _HUNTER_STARTS[key]],
            hunter_v_max=_HUNTER_V_MAX[key],
        )
    elif key == "random":
        base = dict(name="random", n_hunters=4 if n_hunters is None else n_hunters,
                    hunter_starts=None, hunter_v_max=2.6)
    else:
        raise ValueError(f"unknown scenario {name!r}; choose one of {', '.join(SCENARIOS)}")
    base.update(overrides)
    return Scenario(**base)
