"""lineloc.sim: the plant and sensor emulators (worlds, robot, LMS 221, camera, people). See
docs/sim.md.

    from lineloc.sim import SimConfig, simulate, get_world, WORLDS, raycast
    log = simulate("paper_room", SimConfig(seed=1))       # -> lineloc.logs.model.RunLog
"""

from lineloc.sim.people import People
from lineloc.sim.scenario import SOURCES, SimConfig, SimResult, simulate, simulate_detailed
from lineloc.sim.worlds import WORLDS, World, get_world, ray_circle_distance, raycast

__all__ = ["SOURCES", "WORLDS", "People", "SimConfig", "SimResult", "World", "get_world",
           "ray_circle_distance", "raycast", "simulate", "simulate_detailed"]
