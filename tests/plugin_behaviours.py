"""Person behaviours a user might write, named from scenarios as
``"plugin_behaviours:Walker"`` (tests/ is on sys.path, as for killresume)."""
import math

from catchme.eval.sim.people import Person


class Standing(Person):
    """Stands still where it starts."""

    OPTIONS = {"start": "vec2"}

    @classmethod
    def build(cls, options, params, scenario, rng, shared):
        return cls(options["start"], 0.0, params, scenario.world)

    def desired(self, t, drone_xy):
        return self.heading, 0.0


class Walker(Person):
    """Walks a straight line at a set speed from a start time drawn per run."""

    OPTIONS = {"start": "vec2", "heading_deg": "real", "speed": "num", "t_start": "range"}
    DEFAULTS = {"heading_deg": 0.0, "speed": 1.0, "t_start": (0.0, 0.0)}

    @classmethod
    def build(cls, options, params, scenario, rng, shared):
        shared["walkers"] = shared.get("walkers", 0) + 1  # shared lives for one run's build
        w = cls(options["start"], math.radians(options["heading_deg"]), params, scenario.world)
        w.v, w.t_start = options["speed"], float(rng.uniform(*options["t_start"]))
        w.index = shared["walkers"]
        return w

    def desired(self, t, drone_xy):
        return self.heading, (self.v if t >= self.t_start else 0.0)


class NoOptions:
    """Not a behaviour: lacks OPTIONS and build."""
