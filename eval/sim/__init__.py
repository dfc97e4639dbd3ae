"""Simulator: rooms, the four VL53L5CX sensors, the Crazyflie's flight
response and people who chase (issue 3; docs/simulator.md)."""
from eval.sim.behaviours import BEHAVIOURS, register_behaviour
from eval.sim.flight import FlightParams, FlightState
from eval.sim.people import Person, PersonParams
from eval.sim.replay import Replay  # noqa: F401  (registers the replay behaviour)
from eval.sim.lead import LeadChaser  # noqa: F401  (registers lead-chase)
from eval.sim.runner import Trajectory, run_episode
from eval.sim.scenario import Scenario, ScenarioError, behaviour_sources, load, parse
from eval.sim.sensor import SensorParams, ToFDeck
from eval.sim.world import World

load_scenario = load

__all__ = ["BEHAVIOURS", "FlightParams", "FlightState", "Person", "PersonParams", "Scenario",
           "ScenarioError", "SensorParams", "ToFDeck", "Trajectory", "World", "behaviour_sources",
           "load", "load_scenario", "parse", "register_behaviour", "run_episode"]
